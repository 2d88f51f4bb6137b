//! What the physiotherapist takes away from a rehab run: the prescription
//! in clinical terms (summary.md, solution.json), the clinician's figures
//! and one printable report.html; and the programme over the weeks.
//!
//! Everything here is read off the prescribed schedule (the equation-(7)
//! schedule the verdict covers), re-simulated on each leg for at least three
//! kick cycles, and its Monte Carlo envelope.

pub mod amputee_input;
pub mod dose;
pub mod figures;
pub mod handout;
pub mod html;
pub mod prescription;
pub mod programme;
pub mod rehab_input;
pub mod summary;
pub mod technique;

use crate::clinic::protocol::{AmputeeGuidance, ClinicalLimits};
use crate::clinic::{Role, Side};
use crate::rehab::trace::{shown_cycles, Envelope, PrescribedReplay, Trace};
use crate::spec::rehab::UncertaintySpec;
use prescription::Prescription;
use std::path::{Path, PathBuf};

/// Why a report could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A figure could not be drawn or written.
    #[error("cannot write {}: {error}", .path.display())]
    Figure {
        /// The figure.
        path: PathBuf,
        /// The cause.
        error: crate::plot::PlotError,
    },
    /// A file could not be written.
    #[error("cannot write {}: {error}", .path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The cause.
        error: std::io::Error,
    },
    /// A figure written a moment ago could not be read back for inlining.
    #[error("cannot read {}: {error}", .path.display())]
    Read {
        /// The figure.
        path: PathBuf,
        /// The cause.
        error: std::io::Error,
    },
    /// The shipped guidance has no entry for the amputation level.
    #[error("no {0} guidance in data/amputee_protocols.json")]
    NoGuidance(&'static str),
}

/// One leg's prescribed schedule, as the verdict covers it.
#[derive(Debug, Clone)]
pub struct PrescribedLeg {
    /// Operated or healthy.
    pub role: Role,
    /// Its name in tables and legends, e.g. "operated (right)",
    /// "amputated (right)".
    pub name: LegName,
    /// The clinical motion of each joint, hip first: "hip flexion", "knee
    /// flexion", or "residual knee flexion", "prosthetic knee (passive)".
    pub motions: Vec<String>,
    /// Each joint's name for its torque: "hip", "knee", "prosthetic knee".
    pub joints: Vec<String>,
    /// The schedule replayed on the leg's own model, and its envelope.
    pub schedule: PrescribedReplay,
    /// Clinical limits of the leg (deg).
    pub allowed: ClinicalLimits,
    /// Margin inside them the design kept (deg).
    pub margin_deg: f64,
    /// Peak torque caps per joint (N m; 0 = passive).
    pub caps: Vec<f64>,
}

/// What the cues of an amputee run draw on.
#[derive(Debug, Clone)]
pub struct AmputeeView {
    /// The amputation level.
    pub level: crate::model::amputee::Level,
    /// What the amputated leg ends in, as a cue says it: "the end of the
    /// residual limb", "the swim foot".
    pub tip: String,
    /// The level's guidance (data/amputee_protocols.json).
    pub guidance: AmputeeGuidance,
}

/// The verdict as the report states it.
#[derive(Debug, Clone)]
pub struct VerdictView {
    /// Safe, nominally and under uncertainty.
    pub safe: bool,
    /// One line, e.g. "SAFE (nominal and under uncertainty)".
    pub headline: String,
    /// Why not, per leg (empty if safe).
    pub reasons: Vec<String>,
}

/// What the report is about.
#[derive(Debug, Clone)]
pub struct ReportInput {
    /// Problem name.
    pub name: String,
    /// Heading, e.g. "freestyle kick after total knee arthroplasty, week 3".
    pub heading: String,
    /// Protocol id.
    pub protocol: String,
    /// Weeks since surgery.
    pub week: f64,
    /// Source of the stage's limits.
    pub stage_source: String,
    /// Precautions the model cannot enforce.
    pub precautions: Vec<String>,
    /// The verdict.
    pub verdict: VerdictView,
    /// Inputs that shaped the result, as (label, value) lines.
    pub inputs: Vec<(String, String)>,
    /// Sources, one per line.
    pub sources: Vec<String>,
    /// Kick period (s).
    pub period: f64,
    /// +1 when the model's `y` points up (prone), -1 (supine).
    pub up: f64,
    /// The uncertainty of the Monte Carlo.
    pub uncertainty: UncertaintySpec,
    /// Operated leg first, then healthy.
    pub legs: Vec<PrescribedLeg>,
    /// The amputated leg's view, for an amputee run (its cues).
    pub amputee: Option<AmputeeView>,
    /// Further sections after the prescription, as (HTML id, markdown in
    /// the summary's dialect).
    pub sections: Vec<(String, String)>,
    /// The dose and rules of a session at this stage.
    pub dose: crate::clinic::dose::Dose,
    /// When and after what, for the patient: "Week 3 after your
    /// operation{side} (total knee arthroplasty)", the handout putting the
    /// operated side in place of `{side}`.
    pub condition_words: String,
    /// The appendix for the biomechanist (markdown in the summary's
    /// dialect): the schedule's form and terms, the solver's own reasons.
    pub appendix: String,
    /// The stage asks for the operated knee's full extension (the
    /// `knee_extension` aim applies).
    pub knee_extension_goal: bool,
    /// The aims were constraints of the four-segment legs' design
    /// (`rehab.technique` "taught"), not only checked.
    pub technique_designed: bool,
    /// The healthy leg's hip arc (deg) of a kick at the wall sized by it
    /// with no thrust asked.
    pub sized_hip_arc: Option<f64>,
    /// The patient's body (the healthy side's strength is estimated for it).
    pub body: crate::spec::rehab::Body,
}

/// The prescription and what the figures draw.
#[derive(Debug, Clone)]
pub struct Prescribed {
    /// The prescription.
    pub prescription: Prescription,
    /// Nominal replay per leg.
    pub traces: Vec<Trace>,
    /// Monte Carlo envelope per leg.
    pub envelopes: Vec<Envelope>,
}

/// Read the prescription off each leg's replayed prescribed schedule.
pub fn prescribe(input: &ReportInput) -> Prescribed {
    let cycles = shown_cycles(&input.uncertainty);
    let (mut traces, mut envelopes, mut legs) = (Vec::new(), Vec::new(), Vec::new());
    for leg in &input.legs {
        let tr = leg.schedule.trace.clone();
        envelopes.push(leg.schedule.envelope.clone());
        legs.push(prescription::leg_prescription(leg, &tr));
        traces.push(tr);
    }
    let kick_hz = 1.0 / input.period;
    let (op, healthy) = prescription::operated_and_healthy(&legs);
    let demand = prescription::demand(op, healthy);
    let mut intensity = prescription::intensity_notes(
        &input.protocol,
        input.week,
        &input.body,
        op,
        healthy,
        input.sized_hip_arc,
    );
    let cues = match &input.amputee {
        None => prescription::cues(kick_hz, op),
        Some(a) => {
            intensity.extend(prescription::amputee_intensity_notes(&demand, op));
            prescription::amputee_cues(kick_hz, op, healthy, a)
        }
    };
    let technique = technique::checks(&legs, input.knee_extension_goal);
    let prescription = Prescription {
        schedule: "the kick the verdict covers".to_string(),
        technique,
        technique_designed: input.technique_designed,
        kick_hz,
        kicks_per_minute: 60.0 * kick_hz,
        cycles,
        cues,
        intensity,
        operated_vs_healthy: demand,
        legs,
    };
    Prescribed {
        prescription,
        traces,
        envelopes,
    }
}

/// A leg's name in tables and legends: "operated (right)", "healthy
/// (left)"; for an amputee run "amputated (right)", "intact (left)".
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LegName {
    /// The word before the side: "operated", "intact".
    pub word: &'static str,
    /// The leg's side.
    pub side: Side,
}

impl LegName {
    /// The name of the leg of `role` when `operated` is the operated side.
    pub fn new(role: Role, operated: Side, amputee: bool) -> Self {
        let word = match (role, amputee) {
            (Role::Operated, false) => "operated",
            (Role::Healthy, false) => "healthy",
            (Role::Operated, true) => "amputated",
            (Role::Healthy, true) => "intact",
        };
        let side = match role {
            Role::Operated => operated,
            Role::Healthy => operated.other(),
        };
        Self { word, side }
    }
}

impl std::fmt::Display for LegName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} ({})", self.word, self.side.name())
    }
}

/// The comparison column's heading: "operated as % of healthy".
pub fn comparison(p: &Prescription) -> String {
    let (o, h) = prescription::operated_and_healthy(&p.legs);
    format!("{} as % of {}", o.name.word, h.name.word)
}

/// Write joint_angles.svg, torques.svg, kick.svg, report.html and the
/// patient's handout.html into `out`; returns the paths written.
pub fn write(out: &Path, input: &ReportInput, p: &Prescribed) -> Result<Vec<PathBuf>, ReportError> {
    let legs: Vec<figures::FigureLeg> = input
        .legs
        .iter()
        .zip(&p.traces)
        .zip(&p.envelopes)
        .map(|((l, t), e)| figures::FigureLeg {
            name: l.name.to_string(),
            motions: &l.motions,
            active: l.caps.iter().map(|&c| c != 0.0).collect(),
            trace: t,
            envelope: e,
            allowed: l.allowed,
            margin_deg: l.margin_deg,
        })
        .collect();
    let c = p.prescription.cycles;
    let paths = [
        out.join("joint_angles.svg"),
        out.join("torques.svg"),
        out.join("kick.svg"),
    ];
    let e = |r: Result<(), crate::plot::PlotError>, path: &Path| {
        r.map_err(|error| ReportError::Figure {
            path: path.to_path_buf(),
            error,
        })
    };
    e(
        figures::angles(
            &paths[0],
            &format!("Joint angles, prescribed kick, {c} cycles (clinical degrees)"),
            &legs,
        ),
        &paths[0],
    )?;
    e(
        figures::torques(
            &paths[1],
            &format!("Joint torques, prescribed kick, {c} cycles"),
            &legs,
        ),
        &paths[1],
    )?;
    e(
        figures::kick(
            &paths[2],
            "The kick over one cycle, side view in the pool",
            &legs,
            input.period,
            input.up,
        ),
        &paths[2],
    )?;
    let page = html::page(input, &p.prescription, &paths)?;
    let report = out.join("report.html");
    crate::io::write_atomic(&report, page.as_bytes()).map_err(|error| ReportError::Write {
        path: report.clone(),
        error,
    })?;
    let handout = out.join("handout.html");
    let sheet = handout::page(input, &p.prescription);
    crate::io::write_atomic(&handout, sheet.as_bytes()).map_err(|error| ReportError::Write {
        path: handout.clone(),
        error,
    })?;
    let mut all = paths.to_vec();
    all.push(report);
    all.push(handout);
    Ok(all)
}

/// A range in words: "4 to 52".
fn arc(r: [f64; 2]) -> String {
    format!("{:.0} to {:.0}", r[0], r[1])
}

/// An optional percentage.
fn pct(v: Option<f64>) -> String {
    v.map_or("-".to_string(), |p| format!("{p:.0}%"))
}

/// The four-segment leg's row names of the arcs, with their sign notes.
const ARC_ROWS: [(&str, &str); 4] = [
    ("hip flexion", "; - = extension"),
    ("knee flexion", ""),
    ("ankle dorsiflexion", "; - = plantarflexion"),
    ("toe (MTP) extension", ""),
];

/// A row's name of joint `j` from each leg's own name of it (`None`: the
/// leg has no such joint): one name when the legs agree, "amputated /
/// intact" when they differ.
fn row_name(o: Option<String>, h: Option<String>) -> Option<String> {
    match (o, h) {
        (Some(a), Some(b)) if a == b => Some(a),
        (Some(a), Some(b)) => Some(format!("{a} / {b}")),
        (a, b) => a.or(b),
    }
}

/// The prescription table rows: (quantity, operated, healthy, operated as % of healthy).
pub fn rows(p: &Prescription) -> Vec<[String; 4]> {
    let (o, h) = prescription::operated_and_healthy(&p.legs);
    let d = &p.operated_vs_healthy;
    let rate = format!("{:.2} Hz = {:.0} kicks/min", p.kick_hz, p.kicks_per_minute);
    let mut r = vec![["kick rate".to_string(), rate.clone(), rate, String::new()]];
    let joints = o.motions.len().max(h.motions.len());
    let motion = |l: &prescription::LegPrescription, j: usize| {
        l.motions.get(j).map(|m| {
            if m == crate::clinic::protocol::MOTIONS[j] {
                ARC_ROWS[j].0.to_string()
            } else {
                m.clone()
            }
        })
    };
    let cell = |l: &prescription::LegPrescription, j: usize| l.arc(j).map_or("-".into(), arc);
    for (j, (_, sign)) in ARC_ROWS.iter().enumerate().take(joints) {
        if let Some(n) = row_name(motion(o, j), motion(h, j)) {
            let name = format!("{n} arc (deg{sign})");
            r.push([name, cell(o, j), cell(h, j), String::new()]);
        }
    }
    let tip = if o.motions.len() == 4 && h.motions.len() == 4 {
        "toe tip vertical excursion (cm)"
    } else {
        "tip vertical excursion (cm; toe tip, or the end of the residual limb or prosthesis)"
    };
    r.push([
        tip.into(),
        format!("{:.1}", o.toe_excursion_cm),
        format!("{:.1}", h.toe_excursion_cm),
        String::new(),
    ]);
    let torque = |l: &prescription::LegPrescription, j: usize| match l.peak_torque_nm.get(j) {
        None => "-".to_string(),
        Some(_) if !l.active[j] => "0 (passive)".to_string(),
        Some(t) => format!("{t:.1}"),
    };
    let peak = |l: &prescription::LegPrescription, j: usize| {
        l.peak_torque_nm.get(j).copied().unwrap_or(0.0)
    };
    for j in 0..joints {
        if peak(o, j) > 1e-9 || peak(h, j) > 1e-9 {
            let n = row_name(o.joints.get(j).cloned(), h.joints.get(j).cloned());
            r.push([
                format!("peak {} torque (N m)", n.unwrap_or_default()),
                torque(o, j),
                torque(h, j),
                pct(d.peak_torque_pct.get(j).copied().flatten()),
            ]);
        }
    }
    r.push([
        "mean power per leg (W)".into(),
        fixed(o.mean_power_w, 1),
        fixed(h.mean_power_w, 1),
        pct(d.mean_power_pct),
    ]);
    r.push([
        "thrust per leg (N)".into(),
        fixed(o.thrust_n, 2),
        fixed(h.thrust_n, 2),
        String::new(),
    ]);
    r
}

/// A verdict's reason (or headline) in the clinician's words: the solver's
/// own account goes to the appendix, the varied legs are called so, and a
/// crossing too small to print says so ("by less than 0.1 deg").
pub fn plain_reason(r: &str) -> String {
    // "operated leg: ..." keeps its leg and words the rest
    if let Some((leg, rest)) = r.split_once(": ") {
        if leg.ends_with(" leg") && !leg.contains(';') {
            return format!("{leg}: {}", plain_reason(rest));
        }
    }
    if let Some(parts) = split_reasons(r) {
        let plain: Vec<String> = parts.iter().map(|x| plain_reason(x)).collect();
        return plain.join("; ");
    }
    if let Some(p) = plain_infeasible(r) {
        return p;
    }
    if r.starts_with("the solver did not converge") {
        return "no kick was found that keeps every limit at this load (the design did not finish: details in the appendix)".into();
    }
    if r.starts_with("verification: ") {
        return "the kick, replayed, does not keep every limit (details in the appendix)".into();
    }
    r.replace(" by 0.0 deg", " by less than 0.1 deg")
        .replace("in the Monte Carlo (", "on varied legs (")
        .replace("perturbed legs", "varied legs")
        .replace(" Monte Carlo samples", " varied legs")
}

/// A leg's reasons joined by "; " outside parentheses, split (`None` for one reason).
fn split_reasons(r: &str) -> Option<Vec<&str>> {
    let (mut depth, mut start, mut parts) = (0i32, 0usize, Vec::new());
    for (i, c) in r.char_indices() {
        match c {
            '(' => depth += 1,
            ')' => depth -= 1,
            ';' if depth == 0 && r[i..].starts_with("; ") => {
                parts.push(&r[start..i]);
                start = i + 2;
            }
            _ => {}
        }
    }
    (!parts.is_empty()).then(|| {
        parts.push(&r[start..]);
        parts
    })
}

/// "no feasible kick found at 1.16 N thrust for this leg (...): the closest
/// the solver got gives -1.22 N with no joint reached (solver's account)"
/// without the solver: what was asked and what the nearest kick gives.
fn plain_infeasible(r: &str) -> Option<String> {
    let rest = r.strip_prefix("no feasible kick found at ")?;
    let (asked, got) = rest.split_once(": the closest the solver got gives ")?;
    let asked = asked
        .split(" (from ")
        .next()?
        .replace(" N thrust for ", " N of thrust for ");
    let asked = match asked.strip_suffix(" within its strength") {
        Some(a) => format!("{a} within its strength and limits"),
        None => format!("{asked} within its limits"),
    };
    let got = got
        .split(" (")
        .next()?
        .replace(" with no joint reached", "");
    let back = if got.starts_with('-') {
        ", a pull backwards: the leg's drag is more than it can push"
    } else {
        ""
    };
    Some(format!(
        "no kick was found that gives {asked}: the nearest kick found gives {got}{back} (details in the appendix)"
    ))
}

/// `x` with `decimals` decimals as a person writes it: a value that rounds
/// to zero without a minus sign ("0.00", not "-0.00").
pub fn fixed(x: f64, decimals: usize) -> String {
    let s = format!("{x:.decimals$}");
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => s,
    }
}

/// `s` with its first letter in upper case.
pub fn capitalised(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map_or(String::new(), |f| f.to_uppercase().chain(c).collect())
}

/// What the prescription says above itself when the verdict is NOT SAFE.
pub const NOT_SAFE_NOTE: &str = "Not a prescription: the verdict is NOT SAFE. The schedule below is what was designed, shown so the team can see why; do not give it to the patient.";

/// The prescription section of summary.md.
/// `safe` is the verdict: a NOT SAFE schedule is shown as what was designed,
/// not as something to do.
pub fn markdown(p: &Prescription, safe: bool) -> String {
    let mut m = String::from("## Prescription\n\n");
    if !safe {
        m.push_str(&format!("**{NOT_SAFE_NOTE}**\n\n"));
    }
    m.push_str(&format!(
        "The kick below is {}, simulated for {} kick cycles on each leg.\n\n",
        p.schedule, p.cycles
    ));
    let (o, h) = prescription::operated_and_healthy(&p.legs);
    m.push_str(&format!(
        "| | {} | {} | {} |\n|---|---|---|---|\n",
        o.name,
        h.name,
        comparison(p)
    ));
    for r in rows(p) {
        m.push_str(&format!("| {} | {} | {} | {} |\n", r[0], r[1], r[2], r[3]));
    }
    m.push_str(if safe {
        "\nCues:\n\n"
    } else {
        "\nCues it would give (not to be followed: NOT SAFE):\n\n"
    });
    for c in &p.cues {
        m.push_str(&format!("- {c}\n"));
    }
    m.push_str("\nIntensity:\n\n");
    for n in &p.intensity {
        m.push_str(&format!("- {} Basis: {}.\n", n.text, n.basis));
    }
    m.push('\n');
    m
}

#[cfg(test)]
mod fixed_tests {
    use super::fixed;

    #[test]
    fn a_value_that_rounds_to_zero_has_no_minus_sign() {
        assert_eq!(fixed(-0.004, 2), "0.00");
        assert_eq!(fixed(-0.006, 2), "-0.01");
        assert_eq!(fixed(-0.0, 1), "0.0");
        assert_eq!(fixed(2.0, 2), "2.00");
    }
}
