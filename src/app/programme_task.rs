//! A rehab programme: `"rehab": {"weeks": [first, last], ...}` runs the same
//! kick for every week, each with its own stage limits (and the surgeon's),
//! designed and verified on its own, in parallel (rayon: the weeks are
//! independent), and writes `week_NN/` (a full rehab run each),
//! programme.md, programme.html and programme.json.

use super::rehab_task::{self, RehabRun};
use super::{write_err, AppError};
use crate::io::problem::Problem;
use crate::io::results::write_json;
use crate::io::InputError;
use crate::report::programme::{self, WeekRow};
use rayon::prelude::*;
use std::path::Path;
use std::process::ExitCode;

/// The folder of one week's run, e.g. `week_03` (or `week_2.5`).
pub fn week_dir(w: f64) -> String {
    if w.fract() == 0.0 {
        format!("week_{:02}", w as u64)
    } else {
        format!("week_{w}")
    }
}

/// One rehab problem per week of a programme, each checked as a rehab
/// problem (`rehab_task::setup`) before anything is solved.
pub fn week_problems(problem: &Problem, file: &Path) -> Result<Vec<(f64, Problem)>, InputError> {
    let spec = problem.rehab.as_ref().expect("called for rehab problems");
    let weeks = spec.weeks.as_ref().expect("called for programmes");
    if spec.week.is_some() || spec.day.is_some() {
        return Err(InputError::new(
            file,
            "rehab.weeks",
            "is given together with rehab.week or rehab.day",
            "give one week (rehab.week) or a programme (rehab.weeks)",
        ));
    }
    let mut out = Vec::new();
    for w in weeks.weeks(file)? {
        let mut p = problem.clone();
        p.name = format!("{}_{}", problem.name, week_dir(w));
        let r = p.rehab.as_mut().expect("a rehab problem");
        r.weeks = None;
        r.week = Some(w);
        rehab_task::setup(&p, file).map_err(|mut e| {
            e.message = format!("programme week {w}: {}", e.message);
            e
        })?;
        out.push((w, p));
    }
    Ok(out)
}

/// The programme's row of one finished week (the operated leg's prescription).
fn week_row(week: f64, run: &RehabRun) -> WeekRow {
    let (r, p) = (&run.report, &run.prescription);
    let o = &p.legs[0];
    WeekRow {
        week,
        folder: week_dir(week),
        stage: r.stage_note.clone().unwrap_or_else(|| r.source.clone()),
        allowed: r.legs[0].allowed,
        arcs_deg: [
            o.hip_flexion_deg,
            o.knee_flexion_deg,
            o.ankle_dorsiflexion_deg,
        ],
        toe_excursion_cm: o.toe_excursion_cm,
        peak_torque_nm: [o.peak_torque_nm[0], o.peak_torque_nm[1]],
        mean_power_w: o.mean_power_w,
        thrust_n: p.legs.iter().map(|l| l.thrust_n).sum(),
        verdict: r.verdict.headline(),
        safe: r.safe,
        reasons: r.verdict.reasons.clone(),
    }
}

/// Run every week (in parallel), write the programme, exit 0 only if every
/// week's verdict is SAFE.
pub fn run_cli(problem: &Problem, file: &Path, out: &Path) -> Result<ExitCode, AppError> {
    problem.check_name(file)?;
    let weeks = week_problems(problem, file)?;
    let runs: Vec<Result<(f64, RehabRun), AppError>> = weeks
        .par_iter()
        .map(|(w, p)| rehab_task::run(p, file, &out.join(week_dir(*w))).map(|r| (*w, r)))
        .collect();
    let mut rows = Vec::new();
    for r in runs {
        let (w, run) = r?;
        rows.push(week_row(w, &run));
    }
    let p = out.join("problem.json");
    write_json(&p, problem).map_err(write_err(&p))?;
    let p = out.join("programme.json");
    write_json(&p, &rows).map_err(write_err(&p))?;
    let md = programme::markdown(&problem.name, &rows);
    let p = out.join("programme.md");
    crate::io::write_atomic(&p, md.as_bytes()).map_err(write_err(&p))?;
    let html = programme::html(&problem.name, &rows);
    let p = out.join("programme.html");
    crate::io::write_atomic(&p, html.as_bytes()).map_err(write_err(&p))?;
    print!("{md}");
    println!("results        {}", out.display());
    Ok(if rows.iter().all(|r| r.safe) {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
