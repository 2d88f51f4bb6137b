//! A rehab programme: `"rehab": {"weeks": [first, last], ...}` runs the same
//! kick for every week, each with its own stage limits (and the surgeon's)
//! and its stage's load (`data/load_progression.csv`), designed and
//! verified on its own, in parallel (rayon: the weeks are independent;
//! weeks with the same design inputs are designed once), and writes
//! `week_NN/` (a full rehab run each), programme.md, programme.html, the
//! load figure and programme.json.

use super::progress::Progress;
use super::rehab_task::{self, RehabRun};
use super::{write_err, AppError};
use crate::io::results::write_json;
use crate::rehab::run::RehabOutcome;
use crate::rehab::RehabError;
use crate::report::programme::{self, WeekRow};
use crate::spec::problem::Problem;
use crate::spec::rehab::{programme_weeks, week_dir};
use crate::spec::rehab::{setup, RehabSetup};
use rayon::prelude::*;
use std::path::Path;
use std::process::ExitCode;

/// Where a week's load comes from: its `step`'s fraction of the programme's
/// thrust target or, for a kick sized by its hip arc (`sized`), of the
/// programme's hip arc (`programme`: the programme's rehab section).
fn load_words(
    step: Option<&crate::clinic::progression::LoadStep>,
    programme: &crate::spec::rehab::RehabSpec,
    sized: bool,
) -> String {
    let num = crate::clinic::protocol::num;
    match (step, programme.kick.hip_arc) {
        (Some(s), Some(a)) if sized => format!(
            "{:.0}% of the programme's {} deg hip arc ({}: {})",
            100.0 * s.hip_arc_fraction,
            num(a),
            s.status,
            s.source
        ),
        (Some(s), _) => format!(
            "{:.0}% of the programme's {} N ({}: {})",
            100.0 * s.thrust_fraction,
            num(programme.target_thrust),
            s.status,
            s.source
        ),
        (None, _) => "the programme's target every week (no load steps for this protocol)".into(),
    }
}

/// The programme's row of one finished week (the operated leg's
/// prescription), `sized` its hip arc (deg) if the kick is sized by one.
fn week_row(
    week: f64,
    programme: &crate::spec::rehab::RehabSpec,
    sized: Option<f64>,
    run: &RehabRun,
) -> WeekRow {
    let (r, p) = (&run.report, &run.prescription);
    let o = &p.legs[0];
    let step = crate::clinic::progression::at(&r.protocol, week);
    WeekRow {
        week,
        folder: week_dir(week),
        stage: r.stage_note.clone().unwrap_or_else(|| r.source.clone()),
        allowed: r.legs[0].allowed,
        // a programme is four-segment: every leg has the three joints
        arcs_deg: std::array::from_fn(|j| o.arc(j).unwrap_or([f64::NAN; 2])),
        toe_excursion_cm: o.toe_excursion_cm,
        peak_torque_nm: [o.peak_torque_nm[0], o.peak_torque_nm[1]],
        mean_power_w: o.mean_power_w,
        target_thrust_n: r.inputs.target_thrust,
        hip_arc_deg: sized,
        load: load_words(step.as_ref(), programme, sized.is_some()),
        thrust_n: p.legs.iter().map(|l| l.thrust_n).sum(),
        verdict: r.verdict.headline(),
        safe: r.safe,
        reasons: r.verdict.reasons.clone(),
    }
}

/// What a week's design depends on, as text: two weeks with the same key
/// have the same design (the section without its week, the resolved
/// ranges and the strength rows), so it is designed once.
fn design_key(s: &RehabSetup) -> String {
    let mut spec = s.spec.clone();
    (spec.week, spec.day) = (None, None);
    let strength = crate::clinic::strength::at(&s.plan.protocol.id, s.plan.week);
    format!(
        "{}|{:?}|{:?}",
        serde_json::to_string(&spec).unwrap_or_default(),
        s.plan.ranges,
        strength
    )
}

/// Run every week, designing each distinct week once (in parallel), write
/// the programme, exit 0 only if every week's verdict is SAFE.
pub fn run_cli(problem: &Problem, file: &Path, out: &Path) -> Result<ExitCode, AppError> {
    problem.check_name(file)?;
    let programme = problem
        .rehab
        .as_ref()
        .expect("a programme is a rehab problem");
    let weeks = programme_weeks(problem, file)?;
    let setups = weeks
        .iter()
        .map(|(_, p)| setup(p, file))
        .collect::<Result<Vec<_>, _>>()?;
    let keys: Vec<String> = setups.iter().map(design_key).collect();
    let distinct: Vec<usize> = (0..keys.len())
        .filter(|&i| !keys[..i].contains(&keys[i]))
        .collect();
    let progress = Progress::new();
    let say = |m: String| progress.say(m);
    let designed: Vec<Result<RehabOutcome, RehabError>> = distinct
        .par_iter()
        .map(|&i| crate::rehab::run::run(&setups[i], &say))
        .collect();
    progress.finish();
    let mut outcomes = Vec::new();
    for d in designed {
        outcomes.push(d?);
    }
    let runs: Vec<Result<RehabRun, AppError>> = (0..weeks.len())
        .into_par_iter()
        .map(|i| {
            let k = distinct
                .iter()
                .position(|&d| keys[d] == keys[i])
                .expect("every key has a design");
            let (w, p) = &weeks[i];
            rehab_task::write_run(p, &setups[i], &outcomes[k], &out.join(week_dir(*w)))
        })
        .collect();
    let mut rows = Vec::new();
    for ((r, (w, _)), s) in runs.into_iter().zip(&weeks).zip(&setups) {
        rows.push(week_row(*w, programme, s.spec.sized_hip_arc(), &r?));
    }
    write_programme(problem, &rows, distinct.len(), out)?;
    Ok(if rows.iter().all(|r| r.safe) {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// Write problem.json, programme.json, programme.md, the load figure and
/// programme.html; print programme.md.
fn write_programme(
    problem: &Problem,
    rows: &[WeekRow],
    designs: usize,
    out: &Path,
) -> Result<(), AppError> {
    let p = out.join("problem.json");
    write_json(&p, problem).map_err(write_err(&p))?;
    let p = out.join("programme.json");
    write_json(&p, &rows).map_err(write_err(&p))?;
    let md = programme::markdown(&problem.name, rows, designs);
    let p = out.join("programme.md");
    crate::io::write_atomic(&p, md.as_bytes()).map_err(write_err(&p))?;
    let fig = out.join("programme_load.svg");
    programme::load_figure(&fig, &problem.name, rows)?;
    let html = programme::html(&problem.name, rows, designs, &fig)?;
    let p = out.join("programme.html");
    crate::io::write_atomic(&p, html.as_bytes()).map_err(write_err(&p))?;
    print!("{md}");
    println!("results        {}", out.display());
    Ok(())
}
