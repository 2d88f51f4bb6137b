//! The clinician's outputs of a rehab run: the prescription (for summary.md
//! and solution.json), the clinical figures and report.html, built from the
//! solved legs' prescribed schedules.

use super::{prescription::Prescription, PrescribedLeg, ReportError, ReportInput, VerdictView};
use crate::clinic::protocol::{ClinicalLimits, MOTIONS};
use crate::model::amputee::INTACT_JOINTS;
use crate::rehab::record::RehabReport;
use crate::rehab::trace::PrescribedReplay;
use crate::rehab::verdict::LegReport;
use crate::spec::problem::Problem;
use crate::spec::rehab::RehabSetup;
use crate::spec::water::Posture;
use std::path::Path;

/// A range in words, an open end said so: "0 to 120 deg", "at least 0 deg".
fn range_words(a: f64, b: f64) -> String {
    match (a.is_finite(), b.is_finite()) {
        (true, true) => format!("{a:.0} to {b:.0} deg"),
        (true, false) => format!("at least {a:.0} deg"),
        (false, true) => format!("at most {b:.0} deg"),
        (false, false) => "not limited".into(),
    }
}

/// Limits as one line: "hip flexion -20 to 120 deg; knee flexion ...".
fn limits_words(l: &ClinicalLimits) -> String {
    let v: Vec<String> = (0..4)
        .filter_map(|i| {
            l.get(i)
                .map(|[a, b]| format!("{} {}", MOTIONS[i], range_words(a, b)))
        })
        .collect();
    if v.is_empty() {
        "none".into()
    } else {
        v.join("; ")
    }
}

/// The inputs that shaped the result, for the report; `applied` is the
/// operated leg's limits as applied.
pub fn inputs(
    setup: &RehabSetup,
    r: &RehabReport,
    applied: &ClinicalLimits,
) -> Vec<(String, String)> {
    let mut v = limit_inputs(setup, r, applied);
    v.extend(kick_inputs(setup));
    v
}

/// The protocol, the week and the limits applied to each leg.
fn limit_inputs(
    setup: &RehabSetup,
    r: &RehabReport,
    applied: &ClinicalLimits,
) -> Vec<(String, String)> {
    let s = &setup.spec;
    vec![
        (
            "protocol and week".into(),
            format!(
                "{} ({}), {}",
                r.protocol,
                r.condition,
                crate::clinic::protocol::since_surgery(r.week)
            ),
        ),
        (
            "stage limits, operated leg".into(),
            limits_words(&setup.plan.stage.limits),
        ),
        (
            "surgeon's limits".into(),
            s.extra_limits
                .as_ref()
                .map_or("none given".to_string(), |l| {
                    format!(
                        "{} (source: {})",
                        limits_words(l),
                        r.inputs
                            .extra_limits_source
                            .as_deref()
                            .unwrap_or("not stated")
                    )
                }),
        ),
        ("operated leg, limits applied".into(), limits_words(applied)),
        (
            "stage".into(),
            r.stage_note.clone().unwrap_or_else(|| r.source.clone()),
        ),
        (
            "healthy leg, limits applied".into(),
            limits_words(&setup.plan.ranges[1]),
        ),
        (
            "safety margin".into(),
            format!("{} deg inside every limit", s.margin_deg),
        ),
    ]
}

/// The kick, its load and the uncertainty of the Monte Carlo.
fn kick_inputs(setup: &RehabSetup) -> Vec<(String, String)> {
    let s = &setup.spec;
    let u = &s.uncertainty;
    let caps = &s.intensity.peak_torque;
    let mut v = vec![
        ("patient's body modelled".into(), setup.body.describe()),
        (
            "kick".into(),
            format!(
                "{}, {} Hz per leg, legs in antiphase",
                format!("{:?}", s.kick.style).to_lowercase(),
                s.kick.frequency
            ),
        ),
        ("support".into(), s.support.describe()),
        (
            "target thrust".into(),
            format!(
                "{} N for both legs ({} N per leg)",
                s.target_thrust,
                s.target_thrust / 2.0
            ),
        ),
        (
            "torque caps (hip, knee, ankle, toes)".into(),
            format!(
                "{} N m (0 = passive)",
                caps.iter()
                    .map(|c| format!("{c}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ),
    ];
    if let Some(p) = s.intensity.max_mean_power {
        v.push(("power cap".into(), format!("{p} W per leg")));
    }
    v.push((
        "varied legs".into(),
        format!(
            "{} legs, each segment's mass and length and the water's density, drag and added-mass coefficients varied within +/-{:.0}% (seed {}), {} kick cycles each",
            u.samples, 100.0 * u.relative, u.seed, u.cycles
        ),
    ));
    v
}

/// The four-segment leg model as the sources cite it (`{body}` and
/// `{water}` filled in).
const ADULT_LEG: &str = "Leg model: the patient's legs ({body}) scaled from body mass and height with the segment fractions of de Leva P (1996). Adjustments to Zatsiorsky-Seluyanov's segment inertia parameters. Journal of Biomechanics 29(9):1223-1230 (data/anthropometry_deleva1996.csv); passive joint stiffness and damping as the problem file gives them; cylinders in {water} (buoyancy, added mass, quadratic drag; docs/model.md)";

/// The water of the model's source line: still water at the wall, else the
/// stream the support moves the patient through.
fn water_words(setup: &RehabSetup) -> String {
    match setup.spec.support {
        crate::spec::rehab::Support::Wall => "still water".into(),
        s => format!("water meeting the leg at {:.1} m/s", s.speed()),
    }
}

/// The session's dose at the stage, its support the one the kick was designed
/// for when the patient moves through the water (the table's is the wall).
fn dose(setup: &RehabSetup, protocol: &str, week: f64) -> crate::clinic::dose::Dose {
    use crate::spec::rehab::Support;
    let mut d = crate::clinic::dose::for_stage(protocol, week);
    let speed = setup.spec.support.speed();
    let along = format!(
        "kick yourself slowly along the pool, about {speed:.1} metres a second ({:.0} metres in 10 seconds)",
        10.0 * speed
    );
    let patient = match setup.spec.support {
        Support::Wall => return d,
        Support::Kickboard { .. } => {
            format!("Hold a kickboard out in front of you with both hands and {along}.")
        }
        Support::Float { .. } => format!("Hold or wear a float (a noodle or a belt) and {along}."),
    };
    d.support = crate::clinic::dose::DoseItem {
        value: setup.spec.support.describe(),
        source: format!(
            "the kick was designed for this support: the water meets the leg at {speed:.1} m/s (docs/model.md, Water)"
        ),
        status: "model".into(),
        patient,
    };
    d
}

/// The sources the report cites, the leg model's last (its `{water}` filled in).
pub fn sources(setup: &RehabSetup, model: &str) -> Vec<String> {
    let p = &setup.plan;
    let mut s = vec![
        format!(
            "Stage limits ({}, {}): {}",
            p.protocol.id, p.stage.quality, p.stage.source
        ),
        format!("Pool entry: {}", p.protocol.pool_entry_source),
        format!(
            "Healthy leg: {}",
            crate::clinic::protocol::shipped().healthy.source
        ),
        format!(
            "Anatomical limits on every joint: {}",
            crate::clinic::anatomy::SOURCE
        ),
    ];
    let strength = crate::clinic::strength::at(&p.protocol.id, p.week);
    for r in strength.iter().flatten().flatten() {
        if r.fraction.is_some() {
            s.push(format!(
                "Strength of the operated {} ({}): {}",
                r.group(),
                r.status,
                r.source
            ));
        }
    }
    s.push(
        model
            .replace("{water}", &water_words(setup))
            .replace("{body}", &setup.body.describe()),
    );
    s.extend(super::technique::sources());
    s
}

/// The report's view of the run, with each leg's prescribed schedule as
/// replayed (`replays`, operated first).
pub fn report_input(
    problem: &Problem,
    setup: &RehabSetup,
    r: &RehabReport,
    replays: Vec<PrescribedReplay>,
) -> ReportInput {
    let legs = r
        .legs
        .iter()
        .zip(replays)
        .map(|(l, replay)| four_segment_leg(setup, l, false, replay))
        .collect();
    ReportInput {
        inputs: inputs(setup, r, &setup.plan.ranges[0]),
        sources: sources(setup, ADULT_LEG),
        legs,
        amputee: None,
        sections: vec![],
        appendix: appendix(r, crate::rehab::verdict::role_name),
        ..common_input(problem, setup, r)
    }
}

/// The report's view of a four-segment leg `l` (Model W's chain, the
/// intact joints, the problem's torque caps) replaying its prescribed eq.
/// (7) law (`replay`); `amputee` names it amputated / intact.
pub fn four_segment_leg(
    setup: &RehabSetup,
    l: &LegReport,
    amputee: bool,
    replay: PrescribedReplay,
) -> PrescribedLeg {
    PrescribedLeg {
        role: l.role,
        name: super::LegName::new(l.role, setup.spec.operated_side, amputee),
        motions: MOTIONS.iter().map(|m| m.to_string()).collect(),
        joints: INTACT_JOINTS.iter().map(|m| m.to_string()).collect(),
        schedule: replay,
        allowed: l.allowed,
        margin_deg: l.prescribed.margin_deg,
        caps: intact_caps(setup),
    }
}

/// A four-segment leg's peak torque caps per joint (N m; 0 = passive).
fn intact_caps(setup: &RehabSetup) -> Vec<f64> {
    let p = &setup.spec.intensity.peak_torque;
    (0..4).map(|j| p.get(j).copied().unwrap_or(0.0)).collect()
}

/// The report's appendix for the biomechanist: the schedule's form, each
/// leg's terms and, when not safe, the solver's own reasons.
pub fn appendix(r: &RehabReport, leg_name: fn(crate::clinic::Role) -> &'static str) -> String {
    let mut m = String::from("Each joint's torque of the prescribed kick follows b + A cos(omega (t - d)) (N m, t in s), the closed form a person or a device can follow; the clinical pages call it the prescribed kick.\n\n");
    m.push_str(&super::summary::schedule_md(r, leg_name));
    if !r.verdict.reasons.is_empty() {
        m.push_str("\nWhy not safe, in the solver's words:\n\n");
        for x in &r.verdict.reasons {
            m.push_str(&format!("- {x}\n"));
        }
    }
    m
}

/// What every rehab report says of the run, before its legs, inputs and
/// sources (empty here: the caller's).
pub fn common_input(problem: &Problem, setup: &RehabSetup, r: &RehabReport) -> ReportInput {
    let s = &setup.spec;
    ReportInput {
        name: problem.name.clone(),
        heading: format!(
            "{} kick after {}, {}",
            format!("{:?}", s.kick.style).to_lowercase(),
            r.condition,
            crate::clinic::protocol::since_surgery(r.week)
        ),
        protocol: r.protocol.clone(),
        week: r.week,
        stage_source: r.source.clone(),
        precautions: r.precautions.clone(),
        verdict: VerdictView {
            safe: r.safe,
            headline: r.verdict.headline(),
            reasons: r.verdict.reasons.clone(),
        },
        inputs: vec![],
        sources: vec![],
        period: setup.plan.period,
        up: if setup.plan.posture == Posture::Supine {
            -1.0
        } else {
            1.0
        },
        uncertainty: s.uncertainty.clone(),
        legs: vec![],
        amputee: None,
        sections: vec![],
        dose: dose(setup, &r.protocol, r.week),
        condition_words: format!(
            "{} after your operation{{side}} ({})",
            super::capitalised(&crate::clinic::protocol::since_surgery(r.week)),
            r.condition
        ),
        appendix: String::new(),
        knee_extension_goal: setup.plan.stage.knee_extension_goal,
        technique_designed: s.technique == crate::spec::rehab::Technique::Taught,
        sized_hip_arc: s.sized_hip_arc(),
        body: setup.body,
    }
}

/// Read off the prescription and write the figures and report.html into
/// `out`; returns the prescription and its summary.md section.
pub fn write_report(
    input: &ReportInput,
    out: &Path,
) -> Result<(Prescription, String), ReportError> {
    let p = super::prescribe(input);
    super::write(out, input, &p)?;
    let md = super::markdown(&p.prescription, input.verdict.safe)
        + &super::technique::markdown(&p.prescription)
        + &super::dose::markdown(&input.dose, p.prescription.kicks_per_minute);
    Ok((p.prescription, md))
}
