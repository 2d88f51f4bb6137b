//! `optimize replan`: from a solution.json of an optimize problem, re-plan
//! after a change of the least mean thrust, of the cycle frequency or a
//! shift of the cycle, by the real-time iteration ([`crate::record::replan`],
//! a few full SQP steps from the previous point and multipliers); write the
//! files of `optimize --problem` and replan.json (what changed, the QPs, the
//! time). [`replan`] is the library path (the bench and the tests call it).

use super::solution::{solution_record, write_outputs};
use super::AppError;
use crate::io::results::write_json;
use crate::io::solution::{read_solution, SolutionRecord};
use crate::io::InputError;
use crate::ocp::{Guess, SolutionTrajectory};
use crate::spec::ocp::{BoundarySpec, OcpSpec};
use crate::spec::problem::{Problem, Task};
use crate::sqp::{SqpResult, SqpStatus, StepKind};
use crate::transcription::Transcribed;
use serde::Serialize;
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

/// What changes between the previous solution's problem and the re-planned one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", content = "value", rename_all = "snake_case")]
pub enum Change {
    /// Nothing: the same problem solved again from its solution.
    None,
    /// A new least mean thrust (N), `optimize.cycle.min_mean_thrust`.
    Thrust(f64),
    /// A new cycle frequency (Hz) of a periodic problem: the horizon
    /// becomes one cycle, `1 / frequency`.
    Frequency(f64),
    /// The periodic solution rotated by this fraction of the period (the
    /// plan from a later phase of the cycle on).
    Shift(f64),
}

/// A re-planned problem: the changed problem, its transcription and the
/// real-time iteration's outcome.
pub struct Replanned {
    /// The changed problem (what problem.json gets).
    pub problem: Problem,
    /// Its transcription; the initial guess is the previous solution on its mesh.
    pub t: Transcribed,
    /// The real-time iteration.
    pub result: SqpResult,
    /// Wall time (s) from the previous solution to the new one: the change,
    /// the transcription and the iteration.
    pub seconds: f64,
    /// Of it, the transcription of the changed problem (s).
    pub transcribe_seconds: f64,
}

/// Check the command's options before any computation: finite, and in range.
pub fn check_change(change: Change) -> Result<Change, AppError> {
    let bad = |opt: &str, v: f64, want: &str| {
        AppError::Failed(format!(
            "optimize replan: option `{opt}`: got {v}; give {want}"
        ))
    };
    match change {
        Change::Thrust(v) if !(v.is_finite() && v > 0.0) => Err(bad(
            "--thrust",
            v,
            "the new least mean thrust, a finite number of newtons > 0",
        )),
        Change::Frequency(v) if !(v.is_finite() && v > 0.0) => Err(bad(
            "--frequency",
            v,
            "the new cycle frequency, a finite number of hertz > 0",
        )),
        Change::Shift(v) if !v.is_finite() => Err(bad(
            "--shift",
            v,
            "a finite fraction of the period (0.25: a quarter cycle later)",
        )),
        c => Ok(c),
    }
}

/// A plain optimize problem (no rehab section): the only kind one solution
/// of which can be re-planned.
fn check_problem(problem: &Problem, file: &Path) -> Result<(), AppError> {
    if problem.task != Task::Optimize || problem.rehab.is_some() {
        return Err(InputError::new(
            file,
            if problem.rehab.is_some() {
                "rehab"
            } else {
                "task"
            },
            "makes this no single optimal-control solve: `optimize replan` re-plans one",
            "give a `task: optimize` problem without a `rehab` section",
        )
        .into());
    }
    problem.check_name(file)?;
    Ok(())
}

/// The previous solution must be of this problem's mesh: its intervals,
/// scheme and horizon.
fn check_mesh(spec: &OcpSpec, from: &Path, prev: &SolutionRecord) -> Result<(), InputError> {
    let fix = "re-plan from a solution.json `optimize` wrote for this problem (or set the problem's `optimize.intervals` and `transcription` to the solution's)";
    let (n, scheme) = (spec.intervals, spec.transcription.name());
    match (prev.intervals, prev.transcription.as_deref()) {
        (Some(pn), _) if pn != n => Err(InputError::new(
            from,
            "intervals",
            format!("is {pn}, the problem's mesh has {n} intervals"),
            fix,
        )),
        (_, Some(ps)) if ps != scheme => Err(InputError::new(
            from,
            "transcription",
            format!("is `{ps}`, the problem's is `{scheme}`"),
            fix,
        )),
        (None, _) | (_, None) => Err(InputError::new(
            from,
            "intervals",
            "is missing (with `transcription`): the mesh of this solution is unknown",
            fix,
        )),
        _ => {
            let (t0, t1) = (prev.time[0], prev.time[prev.time.len() - 1]);
            let tol = 1e-9 * spec.duration;
            if t0.abs() > tol || (t1 - spec.duration).abs() > tol {
                return Err(InputError::new(
                    from,
                    "time",
                    format!(
                        "spans {t0} to {t1} s, the problem's horizon `optimize.duration` is {} s",
                        spec.duration
                    ),
                    fix,
                ));
            }
            Ok(())
        }
    }
}

/// Apply `change` to the optimize section `spec` (a copy) and to the
/// previous trajectory; whether the previous multipliers still belong to
/// the changed NLP's rows (not after a shift, which moves them along the
/// cycle).
fn apply(
    change: Change,
    spec: &mut OcpSpec,
    file: &Path,
    traj: SolutionTrajectory,
) -> Result<(SolutionTrajectory, bool), InputError> {
    let needs_periodic = |opt: &str| {
        InputError::new(
            file,
            "optimize.periodic",
            format!("is false: `{opt}` changes the cycle of a periodic problem"),
            "re-plan a periodic problem (one cycle, `periodic: true`), or use `--thrust`",
        )
    };
    match change {
        Change::None => Ok((traj, true)),
        Change::Thrust(v) => {
            let Some(t) = spec.cycle.as_mut().and_then(|c| c.min_mean_thrust.as_mut()) else {
                return Err(InputError::new(
                    file,
                    "optimize.cycle.min_mean_thrust",
                    "is not set: `--thrust` changes that row",
                    "give the problem a least mean thrust, solve it, then re-plan",
                ));
            };
            *t = v;
            Ok((traj, true))
        }
        Change::Frequency(hz) => {
            if !spec.periodic {
                return Err(needs_periodic("--frequency"));
            }
            let factor = 1.0 / (hz * spec.duration);
            super::kick_grid::retune(spec, hz, None);
            if let Some(w) = spec.harmonic_torques.as_mut() {
                *w /= factor;
            }
            Ok((traj.time_scaled(factor), true))
        }
        Change::Shift(fraction) => {
            if !spec.periodic {
                return Err(needs_periodic("--shift"));
            }
            let shifted = traj.shifted(fraction);
            let last = shifted.time.len() - 1;
            move_boundary(&mut spec.initial_state, &shifted, 0);
            move_boundary(&mut spec.final_state, &shifted, last);
            Ok((shifted, false))
        }
    }
}

/// The fixed entries of a boundary state take the shifted motion's values
/// at point `p` (the phase condition moves with the cycle).
fn move_boundary(b: &mut BoundarySpec, traj: &SolutionTrajectory, p: usize) {
    for (entries, values) in [(&mut b.phi, &traj.phi[p]), (&mut b.dphi, &traj.dphi[p])] {
        for (e, &v) in entries.iter_mut().flatten().zip(values) {
            if e.is_some() {
                *e = Some(v);
            }
        }
    }
}

/// Re-plan `problem` (its file `file`) from the previous solution `prev`
/// (read from `from`) after `change`, by at most `max_qps` full SQP steps.
pub fn replan(
    problem: &Problem,
    file: &Path,
    (prev, from): (&SolutionRecord, &Path),
    change: Change,
    max_qps: usize,
) -> Result<Replanned, AppError> {
    let change = check_change(change)?;
    check_problem(problem, file)?;
    check_mesh(problem.optimize_spec(file)?, from, prev)?;
    let chain = problem.chain(file)?;
    let start = Instant::now();
    let mut changed = problem.clone();
    let spec = changed
        .optimize
        .as_mut()
        .expect("checked: an optimize section");
    let traj = SolutionTrajectory {
        time: prev.time.clone(),
        phi: prev.phi.clone(),
        dphi: prev.dphi.clone(),
        torque: prev.torque.clone(),
        ddphi: prev.ddphi.clone(),
    };
    let (traj, same_rows) = apply(change, spec, file, traj)?;
    let mut cp = spec.problem(file, &chain)?;
    cp.initial_guess = Guess::Solution(traj);
    let t = crate::transcription::transcribe(&cp, chain);
    let transcribe_seconds = start.elapsed().as_secs_f64();
    let points = t.nlp.num_points();
    if prev.time.len() != points {
        return Err(InputError::new(
            from,
            "time",
            format!(
                "has {} points, the problem's mesh has {points}",
                prev.time.len()
            ),
            "re-plan from a solution.json `optimize` wrote for this problem",
        )
        .into());
    }
    let multipliers = match &prev.multipliers {
        Some(l) if same_rows => Some(check_rows(l, &t, from)?.to_vec()),
        _ => None,
    };
    let result = crate::record::replan(&t, multipliers, max_qps);
    Ok(Replanned {
        problem: changed,
        t,
        result,
        seconds: start.elapsed().as_secs_f64(),
        transcribe_seconds,
    })
}

/// The previous multipliers, one per constraint row of the new NLP.
fn check_rows<'a>(l: &'a [f64], t: &Transcribed, from: &Path) -> Result<&'a [f64], InputError> {
    let m = crate::sqp::nlp::Nlp::constraint_bounds(&t.nlp).0.len();
    if l.len() != m {
        return Err(InputError::new(
            from,
            "multipliers",
            format!(
                "has {} values, the problem has {m} constraint rows",
                l.len()
            ),
            "re-plan from a solution.json `optimize` wrote for this problem",
        ));
    }
    if l.iter().any(|v| !v.is_finite()) {
        return Err(InputError::new(
            from,
            "multipliers",
            "holds a value that is not finite",
            "re-plan from a solution.json `optimize` wrote for this problem",
        ));
    }
    Ok(l)
}

/// What a re-plan starts from, as solution.json would give it: the record
/// of the solve `r` of `t` (for re-plans in memory: the bench, the tests).
pub fn previous_of(t: &Transcribed, r: &SqpResult) -> SolutionRecord {
    let sol = crate::record::mesh_rows(t, &r.x);
    SolutionRecord {
        time: t.nlp.times.clone(),
        phi: sol.phi,
        dphi: sol.dphi,
        torque: sol.torque,
        ddphi: Some(sol.ddphi),
        objective: Some(r.objective),
        intervals: Some(t.nlp.intervals),
        transcription: Some(t.scheme.name().to_string()),
        multipliers: Some(r.lambda.clone()),
    }
}

/// replan.json: what was re-planned from what, and how.
#[derive(Debug, Clone, Serialize)]
pub struct ReplanRecord {
    /// The previous solution.json.
    pub from: String,
    /// The change (`kind` none | thrust | frequency | shift, and its `value`).
    pub change: Change,
    /// The previous solution's objective J.
    pub previous_objective: Option<f64>,
    /// The QPs allowed (`--max-qps`).
    pub max_qps: usize,
    /// The QPs (SQP steps) taken.
    pub qps: usize,
    /// Of them, solved by the working-set Newton step (exact Hessian).
    pub newton_steps: usize,
    /// converged (a KKT point) | max_iterations (not converged after the
    /// QPs allowed) | infeasible | failed.
    pub status: SqpStatus,
    /// Why it is not converged, if it is not.
    pub message: String,
    /// J of the re-planned problem.
    pub objective: f64,
    /// Largest constraint violation at the result.
    pub max_constraint_violation: f64,
    /// Scaled dual residual (stationarity) at the result.
    pub dual_residual: f64,
    /// Wall time from the previous solution to the new one (s).
    pub seconds: f64,
    /// Of it, the transcription of the changed problem (s).
    pub transcribe_seconds: f64,
    /// The real-time iteration (s).
    pub sqp_seconds: f64,
    /// Clarabel's QP solves within it (s).
    pub qp_seconds: f64,
    /// The working-set KKT solves within it (s).
    pub working_set_seconds: f64,
}

impl ReplanRecord {
    /// The record of re-plan `r` from `from`.
    fn of(r: &Replanned, from: &Path, prev: Option<f64>, change: Change, max_qps: usize) -> Self {
        let s = &r.result;
        Self {
            from: from.display().to_string(),
            change,
            previous_objective: prev,
            max_qps,
            qps: s.iterations,
            newton_steps: newton_steps(s),
            status: s.status,
            message: s.message.clone(),
            objective: s.objective,
            max_constraint_violation: s.violation,
            dual_residual: s.dual_residual,
            seconds: r.seconds,
            transcribe_seconds: r.transcribe_seconds,
            sqp_seconds: s.seconds,
            qp_seconds: s.phase_seconds.qp,
            working_set_seconds: s.phase_seconds.working_set,
        }
    }
}

/// The steps of a run that were working-set Newton steps.
pub fn newton_steps(r: &SqpResult) -> usize {
    r.history
        .iter()
        .filter(|h| h.kind == StepKind::Newton)
        .count()
}

/// `optimize replan`: read, re-plan, verify, write the files, print a
/// summary; exit code 0 when converged and safe, 1 otherwise.
pub fn run_cli(
    problem: &Problem,
    file: &Path,
    from: &Path,
    change: Change,
    max_qps: usize,
    out: &Path,
) -> Result<ExitCode, AppError> {
    let change = check_change(change)?;
    let prev = read_solution(from, file, "--from")?;
    let r = replan(problem, file, (&prev, from), change, max_qps)?;
    let spec = r.problem.optimize_spec(file)?;
    let sol = solution_record(&r.t, &r.result, spec.verification.tolerance);
    write_outputs(&r.problem, &r.t, &sol, out)?;
    let rec = ReplanRecord::of(&r, from, prev.objective, change, max_qps);
    let p = out.join("replan.json");
    write_json(&p, &rec).map_err(super::write_err(&p))?;
    print_summary(&r.problem.name, &rec, &sol.verification, out);
    Ok(
        if rec.status == SqpStatus::Converged && sol.verification.safe {
            ExitCode::SUCCESS
        } else {
            ExitCode::from(1)
        },
    )
}

/// The terminal summary of a re-plan.
fn print_summary(name: &str, rec: &ReplanRecord, v: &crate::safety::Verification, out: &Path) {
    println!("problem        {name}");
    println!("change         {:?}, from {}", rec.change, rec.from);
    let why = if rec.message.is_empty() {
        String::new()
    } else {
        format!(" ({})", rec.message)
    };
    println!("status         {}{why}", rec.status);
    match rec.previous_objective {
        Some(j) => println!("objective J    {:.10} (previous {j:.10})", rec.objective),
        None => println!("objective J    {:.10}", rec.objective),
    }
    println!(
        "QPs            {} of at most {} ({} working-set Newton steps)",
        rec.qps, rec.max_qps, rec.newton_steps
    );
    println!(
        "re-plan time   {:.2} ms (transcription {:.2} ms, SQP {:.2} ms: QPs {:.2} ms, working-set solves {:.2} ms)",
        rec.seconds * 1e3,
        rec.transcribe_seconds * 1e3,
        rec.sqp_seconds * 1e3,
        rec.qp_seconds * 1e3,
        rec.working_set_seconds * 1e3
    );
    println!(
        "violation      {:.2e} on the mesh; dual residual {:.2e}",
        rec.max_constraint_violation, rec.dual_residual
    );
    super::optimize_task::print_verdict(v, out);
}
