//! summary.md of a rehab run: the verdict, the inputs, the joint table of
//! both legs and both schedules, the effort, each leg's share of the thrust
//! and power, the prescribed schedules and what would make the kick
//! unsafe; for an amputee run, the amputated leg in words.

use crate::clinic::protocol::{since_surgery, MOTIONS};
use crate::clinic::Role;
use crate::model::NSEG;
use crate::rehab::record::{AmputeeRecord, RehabReport};
use crate::rehab::verdict::{role_name, ScheduleReport, PRESCRIBED, REFERENCE};
use crate::spec::amputee::AmputeeSetup;
use crate::spec::problem::Problem;
use crate::spec::rehab::RehabSetup;

/// The thrust and power split between the legs, as a table, each leg
/// named by `leg_name` ("operated" / "healthy", or "amputated" / "intact").
pub fn shares_md(r: &RehabReport, leg_name: fn(Role) -> &'static str) -> String {
    let mut m = String::from("Thrust and power per leg (prescribed schedule):\n\n| leg | segments | mean thrust (N) | share of thrust | thrust, replay (N) | mean power (W) | share of power | largest peak torque (N m) |\n|---|---|---|---|---|---|---|---|\n");
    for s in &r.shares {
        m.push_str(&format!(
            "| {} | {} | {:.2} | {:.0}% | {:.2} | {:.1} | {:.0}% | {:.1} |\n",
            leg_name(s.role),
            s.segments,
            s.mean_thrust,
            100.0 * s.thrust_share,
            s.replay_mean_thrust,
            s.mean_power,
            100.0 * s.power_share,
            s.peak_torque
        ));
    }
    m.push('\n');
    m
}

/// A range in words, or "not limited".
fn range_text(r: Option<[f64; 2]>) -> String {
    match r {
        Some([a, b]) => format!("{a:.0} to {b:.0}"),
        None => "not limited".to_string(),
    }
}

/// A range to one decimal.
fn pair(r: [f64; 2]) -> String {
    format!("{:.1} to {:.1}", r[0], r[1])
}

/// The joint table of both legs and both schedules.
fn ranges_md(r: &RehabReport) -> String {
    let mut m = String::from("| leg | schedule | joint | allowed (deg) | set by | nominal (deg) | Monte Carlo (deg) | worst vs limit (deg) |\n|---|---|---|---|---|---|---|---|\n");
    for l in &r.legs {
        for s in [&l.prescribed, &l.reference] {
            for j in &s.joints {
                let worst = match j.worst_limit_deg {
                    Some(lim) if j.crosses() => {
                        format!("**beyond {lim:.0} by {:.1}**", j.worst_excursion_deg)
                    }
                    Some(lim) => format!("{:.1} inside {lim:.0}", -j.worst_excursion_deg),
                    None => "-".into(),
                };
                m.push_str(&format!(
                    "| {} | {} | {} | {} | {} | {} | {} | {worst} |\n",
                    role_name(l.role),
                    s.label,
                    j.joint,
                    range_text(j.allowed_deg),
                    j.limit_source,
                    pair(j.nominal_deg),
                    j.monte_carlo_deg.map_or("no samples".into(), pair),
                ));
            }
        }
    }
    m
}

/// The margin and any robust back-off, in words.
fn backoff_text(s: &ScheduleReport) -> String {
    let mut parts = vec![format!("{:.1}", s.margin_deg)];
    for (i, b) in s.backoff_deg.iter().enumerate() {
        let name = MOTIONS[i];
        // knee flexion's floor is full extension
        for (k, side) in [(0, "floor"), (1, "ceiling")] {
            if b[k] > 0.0 {
                parts.push(format!("{name} {side} {:.1}", b[k]));
            }
        }
    }
    parts.join(" + ")
}

/// The effort table of both legs and both schedules.
fn effort_md(r: &RehabReport) -> String {
    let mut m = String::from("| leg | schedule | status | margin + robust back-off (deg) | peak torque per joint (N m) | mean power (W) | thrust, mesh / replay (N) | Monte Carlo |\n|---|---|---|---|---|---|---|---|\n");
    for l in &r.legs {
        for s in [&l.prescribed, &l.reference] {
            let mc = &s.monte_carlo;
            let mc_text = if mc.samples == 0 {
                "no samples".to_string()
            } else {
                format!(
                    "{} of {} inside, thrust {:.2}-{:.2} N",
                    mc.samples - mc.unsafe_samples,
                    mc.samples,
                    mc.thrust_range[0],
                    mc.thrust_range[1]
                )
            };
            let torques: Vec<String> = s
                .joint_names
                .iter()
                .zip(&s.peak_torque)
                .map(|(n, t)| format!("{n} {t:.1}"))
                .collect();
            m.push_str(&format!(
                "| {} | {} | {} ({}, {:.1} s) | {} | {} | {:.1} | {:.2} / {:.2} | {mc_text} |\n",
                role_name(l.role),
                s.label,
                s.status,
                s.iterations_text(),
                s.solve_seconds,
                backoff_text(s),
                torques.join(", "),
                s.mean_power,
                s.mean_thrust,
                s.nominal.mean_thrust_last_cycle
            ));
        }
    }
    m
}

/// The inputs that shaped the result, in words.
fn inputs_md(r: &RehabReport) -> String {
    let i = &r.inputs;
    let mut m = format!(
        "Inputs: target thrust {:.2} N (both legs); torque caps hip / knee / ankle / toes {} N m (0 = passive){}; margin {:.1} deg inside every limit.\n\n",
        i.target_thrust,
        i.peak_torque
            .iter()
            .map(|v| format!("{v:.0}"))
            .collect::<Vec<_>>()
            .join(" / "),
        i.max_mean_power
            .map_or(String::new(), |p| format!("; at most {p:.0} W mean power per leg")),
        i.margin_deg
    );
    if let Some(x) = &i.extra_limits {
        let given: Vec<String> = (0..NSEG)
            .filter_map(|k| {
                x.get(k)
                    .map(|v| format!("{} {}", MOTIONS[k], range_text(Some(v))))
            })
            .collect();
        m.push_str(&format!(
            "Surgeon's limits (operated leg): {} deg; source: {}.\n\n",
            given.join(", "),
            i.extra_limits_source.as_deref().unwrap_or("not stated")
        ));
    }
    m.push_str(&format!(
        "Healthy-leg ranges: {} (quality: {}). Anatomical limits on every joint of both legs: {}. Passive springs at the anatomical rest (hip {:.0}, knee {:.0}, ankle dorsiflexion {:.0}, toe extension {:.0} deg).\n\n",
        i.healthy_source, i.healthy_quality, i.anatomical_source, i.rest_deg[0], i.rest_deg[1], i.rest_deg[2], i.rest_deg[3]
    ));
    m
}

/// A number to `d` decimals as a person writes it: no "-0.0".
pub fn decimals(x: f64, d: usize) -> String {
    let t = format!("{x:.d$}");
    if t.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        t.trim_start_matches('-').to_string()
    } else {
        t
    }
}

/// `omega (t - d)` written as a person would: `10.05 (t + 0.198)` for a
/// negative delay, `10.05 t` for none.
fn phase(omega: f64, delay: f64) -> String {
    let d = decimals(delay.abs(), 3);
    if d.chars().all(|c| c == '0' || c == '.') {
        format!("{} t", decimals(omega, 2))
    } else if delay < 0.0 {
        format!("{} (t + {d})", decimals(omega, 2))
    } else {
        format!("{} (t - {d})", decimals(omega, 2))
    }
}

/// Each leg's prescribed schedule, one line per leg: its active joints'
/// terms `b + A cos(...)` (N m, t in s), then the joints without torque.
pub fn schedule_md(r: &RehabReport, leg_name: fn(Role) -> &'static str) -> String {
    let mut m = String::new();
    for l in &r.legs {
        let Some(c) = &l.prescribed.cosine else {
            continue;
        };
        let names = &l.prescribed.joint_names;
        let still = |k: usize| c.amplitude[k].abs() < 0.05 && c.offset[k].abs() < 0.05;
        let mut terms: Vec<String> = (0..c.amplitude.len())
            .filter(|&k| !still(k))
            .map(|k| {
                let (b, a) = (c.offset[k], c.amplitude[k]);
                let sign = if a < 0.0 { "-" } else { "+" };
                format!(
                    "{} {} {sign} {} cos({})",
                    names[k],
                    decimals(b, 1),
                    decimals(a.abs(), 1),
                    phase(c.omega, c.delay[k])
                )
            })
            .collect();
        let passive: Vec<&str> = (0..c.amplitude.len())
            .filter(|&k| still(k))
            .map(|k| names[k].as_str())
            .collect();
        if !passive.is_empty() {
            terms.push(format!("no torque at the {}", passive.join(", ")));
        }
        m.push_str(&format!(
            "- {} leg: {}\n",
            leg_name(l.role),
            terms.join("; ")
        ));
    }
    m
}

/// The leg's name in a run: operated / healthy, or amputated / intact.
fn leg_namer(setup: &RehabSetup) -> fn(Role) -> &'static str {
    match setup.spec.amputee {
        Some(_) => crate::rehab::verdict::amputee_role_name,
        None => role_name,
    }
}

/// The clinician's part of summary.md: the heading, the verdict, the
/// stage, the kick and what would make it unsafe, in clinical words.
pub fn clinical_md(problem: &Problem, setup: &RehabSetup, r: &RehabReport) -> String {
    let s = &setup.spec;
    let mut m = format!(
        "# {}: {} kick after {}, {}\n\n",
        problem.name,
        format!("{:?}", s.kick.style).to_lowercase(),
        r.condition,
        since_surgery(r.week)
    );
    m.push_str(&format!(
        "**Verdict: {}**\n\n",
        crate::report::plain_reason(&r.verdict.headline())
    ));
    m.push_str(&format!(
        "Protocol {} ({}): {}\n\n",
        r.protocol, r.condition, r.source
    ));
    if let Some(n) = &r.stage_note {
        m.push_str(&format!("Note: {n}.\n\n"));
    }
    if !r.precautions.is_empty() {
        m.push_str(&format!(
            "Precautions not modelled in the sagittal plane: {}.\n\n",
            r.precautions.join("; ")
        ));
    }
    let load = match s.sized_hip_arc() {
        Some(arc) => format!(
            "sized by the hip's arc (at least {arc:.0} deg each kick) with no thrust asked; the prescribed kick gives {} N",
            super::fixed(r.total_mean_thrust, 2)
        ),
        _ => format!(
            "target thrust {:.2} N (both legs), achieved {:.2} N with the prescribed kick",
            s.target_thrust, r.total_mean_thrust
        ),
    };
    m.push_str(&format!(
        "Kick {:.2} Hz per leg, legs in antiphase, {load}. Operated leg: {:?}. Patient's body modelled: {}.\n\n",
        s.kick.frequency,
        s.operated_side,
        setup.body.describe()
    ));
    m.push_str(&unsafe_md(r, leg_namer(setup)));
    m
}

/// What would make the kick unsafe, per leg.
fn unsafe_md(r: &RehabReport, leg_name: fn(Role) -> &'static str) -> String {
    let mut m = String::from("What would make it unsafe:\n\n");
    for l in &r.legs {
        let role = leg_name(l.role);
        if !l.safe {
            m.push_str(&format!(
                "- {role} leg: {}\n",
                crate::report::plain_reason(&l.reason)
            ));
            continue;
        }
        let closest = l
            .prescribed
            .joints
            .iter()
            .max_by(|a, b| a.worst_excursion_deg.total_cmp(&b.worst_excursion_deg));
        if let Some(j) = closest {
            m.push_str(&format!("- {role} leg: the closest approach to a limit on the varied legs leaves {} deg of {}; larger deviations of the body from the model, a higher thrust target or a stiffer joint than modelled eat into it.\n", decimals(-j.worst_excursion_deg, 1), j.joint));
        }
    }
    m.push('\n');
    m
}

/// The appendix of summary.md for the biomechanist: the schedule's form,
/// the inputs, both schedules of both legs (the free optimum beside the
/// prescribed one), the solver's effort, the split per leg, the terms of
/// each leg's schedule and the uncertainty.
pub fn appendix_md(setup: &RehabSetup, r: &RehabReport) -> String {
    let s = &setup.spec;
    let mut m = String::from("## Appendix for the biomechanist\n\n");
    m.push_str(&format!(
        "The verdict is about the {} schedule, b + A cos(omega t - tau) per joint (what a person or a device can follow), re-simulated for {} cycles and checked on {} perturbed legs (SAFE needs at least {}: {}). The {} schedule is shown for comparison only.\n\n",
        PRESCRIBED, s.uncertainty.cycles, r.verdict.samples, r.verdict.min_samples, r.verdict.min_samples_reason, REFERENCE
    ));
    if !r.verdict.reasons.is_empty() {
        m.push_str("Why not safe, in the solver's words:\n\n");
        for x in &r.verdict.reasons {
            m.push_str(&format!("- {x}\n"));
        }
        m.push('\n');
    }
    m.push_str(&inputs_md(r));
    m.push_str(&ranges_md(r));
    m.push('\n');
    m.push_str(&effort_md(r));
    m.push('\n');
    m.push_str(&shares_md(r, leg_namer(setup)));
    m.push_str("\nPrescribed schedule per leg (N m, t in s):\n\n");
    m.push_str(&schedule_md(r, leg_namer(setup)));
    m.push_str(&format!("\nUncertainty: every segment's mass and length and the water's density, C_d and C_a drawn independently within +/-{:.0}% ({} samples, seed {}, {} cycles each; {} robust-design scenarios).\n\n", 100.0 * s.uncertainty.relative, s.uncertainty.samples, s.uncertainty.seed, s.uncertainty.cycles, s.scenarios));
    m
}

/// The amputated leg in words: level, segments, prosthesis, pool entry,
/// and the thrust split.
pub fn leg_md(a: &AmputeeSetup, rec: &AmputeeRecord, r: &RehabReport) -> String {
    let spec = &rec.spec;
    let mut m = format!(
        "## The amputated leg\n\n{:?} amputation, residual {:.0}% of the intact segment, {} ({} segments: {}). Pool entry: wound healed, confirmed in the problem file (rehab.amputee.wound_healed); {}.\n\n",
        spec.level,
        100.0 * spec.residual_fraction,
        if spec.prosthesis.is_empty() { "bare residual limb".to_string() } else { format!("with a swim prosthesis of {} pieces", spec.prosthesis.len()) },
        a.leg.len(),
        rec.joints.join(", "),
        a.rehab.plan.protocol.pool_entry_source
    );
    m.push_str("| joint | segment length (m) | mass (kg) | CoM (m) | inertia (kg m^2) | volume (l) | kind |\n|---|---|---|---|---|---|---|\n");
    for (i, (s, v)) in rec.segments.iter().enumerate() {
        m.push_str(&format!(
            "| {} | {:.3} | {:.3} | {:.3} | {:.4} | {:.2} | {} |\n",
            a.joint(i),
            s.length,
            s.mass,
            s.com,
            s.inertia,
            1000.0 * v,
            if rec.prosthetic[i] {
                "prosthetic, passive"
            } else {
                "anatomical"
            }
        ));
    }
    let [(ma, va), (mi, vi)] = rec.mass_and_volume;
    m.push_str(&format!(
        "\nAmputated leg {ma:.2} kg, {:.1} l; intact leg {mi:.2} kg, {:.1} l. Prosthetic joints have no clinical limit (their stops are part of the dynamics) and no active torque.\n\n",
        1000.0 * va,
        1000.0 * vi
    ));
    if let Some(h) = r.shares.iter().find(|s| s.role == Role::Healthy) {
        if h.thrust_share > 0.6 {
            m.push_str(&format!("Note: the intact leg gives {:.0}% of the thrust. Each leg is designed for half the target, so a larger share means the amputated leg falls short of its half.\n\n", 100.0 * h.thrust_share));
        }
    }
    m
}
