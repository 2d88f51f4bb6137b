//! A rehab programme: `"rehab": {"weeks": [first, last], ...}` runs the same
//! kick for every week, each with its own stage limits (and the surgeon's),
//! designed and verified on its own, in parallel (rayon: the weeks are
//! independent), and writes `week_NN/` (a full rehab run each),
//! programme.md, programme.html and programme.json.

use super::rehab_task::{self, RehabRun};
use super::{write_err, AppError};
use crate::io::results::write_json;
use crate::report::programme::{self, WeekRow};
use crate::spec::problem::Problem;
use crate::spec::rehab::{programme_weeks, week_dir};
use rayon::prelude::*;
use std::path::Path;
use std::process::ExitCode;

/// The programme's row of one finished week (the operated leg's prescription).
fn week_row(week: f64, run: &RehabRun) -> WeekRow {
    let (r, p) = (&run.report, &run.prescription);
    let o = &p.legs[0];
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
    let weeks = programme_weeks(problem, file)?;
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
