//! The clinician's outputs of a rehab run: the prescription (for summary.md
//! and solution.json), the clinical figures and report.html, built from the
//! solved legs' prescribed schedules (see `crate::report`).

use super::rehab_task::RehabReport;
use super::AppError;
use crate::rehab::protocol::{ClinicalLimits, MOTIONS};
use crate::rehab::verdict::role_name;
use crate::report::{self, prescription::Prescription, PrescribedLeg, ReportInput, VerdictView};
use crate::spec::problem::Problem;
use crate::spec::rehab::RehabSetup;
use crate::spec::water::Posture;
use crate::torque::CosineTorque;
use nalgebra::SVector;
use std::path::Path;

/// Limits as one line: "hip flexion -20 to 120 deg; knee flexion ...".
fn limits_words(l: &ClinicalLimits) -> String {
    let v: Vec<String> = (0..4)
        .filter_map(|i| {
            l.get(i)
                .map(|[a, b]| format!("{} {a:.0} to {b:.0} deg", MOTIONS[i]))
        })
        .collect();
    if v.is_empty() {
        "none".into()
    } else {
        v.join("; ")
    }
}

/// The inputs that shaped the result, for the report.
fn inputs(setup: &RehabSetup, r: &RehabReport) -> Vec<(String, String)> {
    let s = &setup.spec;
    let u = &s.uncertainty;
    let caps = &s.intensity.peak_torque;
    let mut v = vec![
        (
            "protocol and week".into(),
            format!(
                "{} ({}), {}",
                r.protocol,
                r.condition,
                crate::rehab::protocol::since_surgery(r.week)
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
        (
            "operated leg, limits applied".into(),
            limits_words(&setup.plan.ranges[0]),
        ),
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
        (
            "kick".into(),
            format!(
                "{}, {} Hz per leg, legs in antiphase",
                format!("{:?}", s.kick.style).to_lowercase(),
                s.kick.frequency
            ),
        ),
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
        "uncertainty".into(),
        format!(
            "every segment's mass and length and the water's density, C_d and C_a within +/-{:.0}%; {} samples, seed {}, {} cycles",
            100.0 * u.relative, u.samples, u.seed, u.cycles
        ),
    ));
    v
}

/// The sources the report cites.
fn sources(setup: &RehabSetup) -> Vec<String> {
    let p = &setup.plan;
    let mut s = vec![
        format!(
            "Stage limits ({}, {}): {}",
            p.protocol.id, p.stage.quality, p.stage.source
        ),
        format!("Pool entry: {}", p.protocol.pool_entry_source),
        format!(
            "Healthy leg: {}",
            crate::rehab::protocol::shipped().healthy.source
        ),
        format!(
            "Anatomical limits on every joint: {}",
            crate::rehab::anatomy::SOURCE
        ),
    ];
    for b in crate::report::prescription::bases() {
        s.push(format!(
            "Intensity basis ({}, {}): {}",
            b.protocol, b.joint, b.source
        ));
    }
    s.push("Leg model: Model W (../shared/benchmarks.md): segment data of a 75 kg adult, cylinders in still water (buoyancy, added mass, quadratic drag)".into());
    s
}

/// The report's view of the run, with each leg's prescribed schedule.
pub fn report_input(
    problem: &Problem,
    setup: &RehabSetup,
    r: &RehabReport,
    starts: &[([f64; 4], [f64; 4])],
) -> Result<ReportInput, AppError> {
    let s = &setup.spec;
    let caps: [f64; 4] =
        std::array::from_fn(|j| s.intensity.peak_torque.get(j).copied().unwrap_or(0.0));
    let mut legs = Vec::new();
    for (l, x0) in r.legs.iter().zip(starts) {
        let c = l.prescribed.cosine.as_ref().ok_or_else(|| {
            AppError::Failed(format!(
                "{} leg: the prescribed schedule has no eq. (7) law",
                role_name(l.role)
            ))
        })?;
        legs.push(PrescribedLeg {
            role: l.role,
            law: CosineTorque {
                amplitude: c.amplitude.into(),
                omega: SVector::repeat(c.omega),
                delay: c.delay.into(),
                offset: c.offset.into(),
            },
            x0: (x0.0.into(), x0.1.into()),
            allowed: l.allowed,
            margin_deg: l.prescribed.margin_deg,
            caps,
        });
    }
    Ok(ReportInput {
        name: problem.name.clone(),
        heading: format!(
            "{} kick after {}, {}",
            format!("{:?}", s.kick.style).to_lowercase(),
            r.condition,
            crate::rehab::protocol::since_surgery(r.week)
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
        inputs: inputs(setup, r),
        sources: sources(setup),
        chain: setup.chain.clone(),
        period: setup.plan.period,
        up: if setup.plan.posture == Posture::Supine {
            -1.0
        } else {
            1.0
        },
        operated_side: format!("{:?}", s.operated_side).to_lowercase(),
        uncertainty: s.uncertainty.clone(),
        legs,
    })
}

/// Compute the prescription and write the figures and report.html into
/// `out`; returns the prescription and its summary.md section.
/// `starts` holds each leg's prescribed schedule's state at `t = 0`.
pub fn write(
    problem: &Problem,
    setup: &RehabSetup,
    r: &RehabReport,
    starts: &[([f64; 4], [f64; 4])],
    out: &Path,
) -> Result<(Prescription, String), AppError> {
    let input = report_input(problem, setup, r, starts)?;
    let p = report::prescribe(&input).map_err(AppError::Failed)?;
    report::write(out, &input, &p).map_err(AppError::Failed)?;
    let md = report::markdown(&p.prescription, &input.operated_side, input.verdict.safe);
    Ok((p.prescription, md))
}
