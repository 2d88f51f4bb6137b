//! What the physiotherapist takes away from a rehab run: the prescription
//! in clinical terms (summary.md, solution.json), the clinician's figures
//! and one printable report.html; and the programme over the weeks.
//!
//! Everything here is read off the prescribed schedule (the equation-(7)
//! schedule the verdict covers), re-simulated on each leg for at least three
//! kick cycles, and its Monte Carlo envelope.

pub mod figures;
pub mod html;
pub mod prescription;
pub mod programme;
pub mod trace;

use crate::model::PlanarChain;
use crate::model::NSEG;
use crate::rehab::protocol::ClinicalLimits;
use crate::rehab::robust::UncertaintySpec;
use crate::rehab::verdict::Role;
use crate::torque::{CosineTorque, TorqueLaw};
use nalgebra::SVector;
use prescription::Prescription;
use std::path::{Path, PathBuf};
use trace::{Envelope, Trace};

/// One leg's prescribed schedule, as the verdict covers it.
#[derive(Debug, Clone)]
pub struct PrescribedLeg {
    /// Operated or healthy.
    pub role: Role,
    /// The schedule `b + A cos(omega (t - d))` per joint (joint torques, N m).
    pub law: CosineTorque<NSEG>,
    /// Its initial state `(phi, phi')` at `t = 0`.
    pub x0: (SVector<f64, NSEG>, SVector<f64, NSEG>),
    /// Clinical limits of the leg (deg).
    pub allowed: ClinicalLimits,
    /// Margin inside them the design kept (deg).
    pub margin_deg: f64,
    /// Peak torque caps per joint (N m; 0 = passive).
    pub caps: [f64; NSEG],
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
    /// The leg model (both legs share it).
    pub chain: PlanarChain<NSEG>,
    /// Kick period (s).
    pub period: f64,
    /// +1 when the model's `y` points up (prone), -1 (supine).
    pub up: f64,
    /// Operated side, "left" or "right".
    pub operated_side: String,
    /// The uncertainty of the Monte Carlo.
    pub uncertainty: UncertaintySpec,
    /// Operated leg first, then healthy.
    pub legs: Vec<PrescribedLeg>,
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

/// Kick cycles the prescription and the figures show (the Monte Carlo's,
/// at least three).
pub fn shown_cycles(u: &UncertaintySpec) -> usize {
    u.cycles.max(3)
}

/// Re-simulate each leg's prescribed schedule and its Monte Carlo, and read
/// off the prescription.
pub fn prescribe(input: &ReportInput) -> Result<Prescribed, String> {
    let cycles = shown_cycles(&input.uncertainty);
    let mut u = input.uncertainty.clone();
    u.cycles = cycles;
    let (mut traces, mut envelopes, mut legs) = (Vec::new(), Vec::new(), Vec::new());
    for leg in &input.legs {
        let law = TorqueLaw::Cosine(leg.law.clone());
        let tr = trace::replay_trace(&input.chain, &law, leg.x0, input.period, cycles)?;
        envelopes.push(trace::envelope(
            &input.chain,
            &law,
            leg.x0,
            input.period,
            &u,
        ));
        legs.push(prescription::leg_prescription(
            leg.role,
            &leg.law,
            (leg.x0.0.into(), leg.x0.1.into()),
            &tr,
            leg.allowed,
        ));
        traces.push(tr);
    }
    let kick_hz = 1.0 / input.period;
    let demand = prescription::demand(&legs[0], &legs[legs.len() - 1]);
    let passive = input.legs[0].caps.map(|c| c == 0.0);
    let prescription = Prescription {
        schedule:
            "equation (7): per joint b + A cos(omega (t - d)), the schedule the verdict covers"
                .to_string(),
        kick_hz,
        kicks_per_minute: 60.0 * kick_hz,
        cycles,
        cues: prescription::cues(kick_hz, &legs[0], passive),
        intensity: prescription::intensity_notes(&input.protocol, input.week, &demand, &legs[0]),
        operated_vs_healthy: demand,
        legs,
    };
    Ok(Prescribed {
        prescription,
        traces,
        envelopes,
    })
}

/// Leg names for tables and legends.
pub fn leg_name(role: Role, operated_side: &str) -> String {
    let other = if operated_side == "left" {
        "right"
    } else {
        "left"
    };
    match role {
        Role::Operated => format!("operated ({operated_side})"),
        Role::Healthy => format!("healthy ({other})"),
    }
}

/// Write joint_angles.svg, torques.svg, kick.svg and report.html into
/// `out`; returns the paths written.
pub fn write(out: &Path, input: &ReportInput, p: &Prescribed) -> Result<Vec<PathBuf>, String> {
    let legs: Vec<figures::FigureLeg> = input
        .legs
        .iter()
        .zip(&p.traces)
        .zip(&p.envelopes)
        .map(|((l, t), e)| figures::FigureLeg {
            name: leg_name(l.role, &input.operated_side),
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
        r.map_err(|e| format!("cannot write {}: {e}", path.display()))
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
    crate::io::write_atomic(&report, page.as_bytes())
        .map_err(|e| format!("cannot write {}: {e}", report.display()))?;
    let mut all = paths.to_vec();
    all.push(report);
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

/// The prescription table rows: (quantity, operated, healthy, operated as % of healthy).
pub fn rows(p: &Prescription) -> Vec<[String; 4]> {
    let (o, h) = (&p.legs[0], &p.legs[p.legs.len() - 1]);
    let d = &p.operated_vs_healthy;
    let mut r = vec![
        [
            "kick rate".to_string(),
            format!("{:.2} Hz = {:.0} kicks/min", p.kick_hz, p.kicks_per_minute),
            format!("{:.2} Hz = {:.0} kicks/min", p.kick_hz, p.kicks_per_minute),
            String::new(),
        ],
        [
            "hip flexion arc (deg; - = extension)".into(),
            arc(o.hip_flexion_deg),
            arc(h.hip_flexion_deg),
            String::new(),
        ],
        [
            "knee flexion arc (deg)".into(),
            arc(o.knee_flexion_deg),
            arc(h.knee_flexion_deg),
            String::new(),
        ],
        [
            "ankle dorsiflexion arc (deg; - = plantarflexion)".into(),
            arc(o.ankle_dorsiflexion_deg),
            arc(h.ankle_dorsiflexion_deg),
            String::new(),
        ],
        [
            "toe (MTP) extension arc (deg)".into(),
            arc(o.toe_extension_deg),
            arc(h.toe_extension_deg),
            String::new(),
        ],
        [
            "toe tip vertical excursion (cm)".into(),
            format!("{:.1}", o.toe_excursion_cm),
            format!("{:.1}", h.toe_excursion_cm),
            String::new(),
        ],
    ];
    for (j, n) in ["hip", "knee", "ankle", "toes"].iter().enumerate() {
        if o.peak_torque_nm[j] > 1e-9 || h.peak_torque_nm[j] > 1e-9 {
            r.push([
                format!("peak {n} torque (N m)"),
                format!("{:.1}", o.peak_torque_nm[j]),
                format!("{:.1}", h.peak_torque_nm[j]),
                pct(d.peak_torque_pct[j]),
            ]);
        }
    }
    r.push([
        "mean power per leg (W)".into(),
        format!("{:.1}", o.mean_power_w),
        format!("{:.1}", h.mean_power_w),
        pct(d.mean_power_pct),
    ]);
    r.push([
        "thrust per leg (N)".into(),
        format!("{:.2}", o.thrust_n),
        format!("{:.2}", h.thrust_n),
        String::new(),
    ]);
    r
}

/// What the prescription says above itself when the verdict is NOT SAFE.
pub const NOT_SAFE_NOTE: &str = "Not a prescription: the verdict is NOT SAFE. The schedule below is what was designed, shown so the team can see why; do not give it to the patient.";

/// The prescription section of summary.md.
/// `safe` is the verdict: a NOT SAFE schedule is shown as what was designed,
/// not as something to do.
pub fn markdown(p: &Prescription, operated_side: &str, safe: bool) -> String {
    let mut m = String::from("## Prescription\n\n");
    if !safe {
        m.push_str(&format!("**{NOT_SAFE_NOTE}**\n\n"));
    }
    m.push_str(&format!(
        "The prescribed schedule ({}), re-simulated for {} kick cycles on each leg.\n\n",
        p.schedule, p.cycles
    ));
    let names: Vec<String> = p
        .legs
        .iter()
        .map(|l| leg_name(l.role, operated_side))
        .collect();
    m.push_str(&format!(
        "| | {} | {} | operated as % of healthy |\n|---|---|---|---|\n",
        names[0],
        names[names.len() - 1]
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
