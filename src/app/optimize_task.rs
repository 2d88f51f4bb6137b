//! `task: optimize`: transcribe, solve with the SQP, verify by
//! re-simulation, and write solution.json, solution.csv and the plots
//! (the record and the files are [`super::solution`]'s, shared with rehab).

use super::solution::{solution_record, solve, write_outputs, Solution};
use super::AppError;
use crate::spec::ocp::transcribe;
use crate::spec::problem::Problem;
use crate::sqp::SqpStatus;
use std::path::Path;
use std::process::ExitCode;

/// Run an optimize problem, write results, return the solution.
pub fn run(problem: &Problem, file: &Path, out: &Path) -> Result<Solution, AppError> {
    // transcribe validates the spec and reads its data files, once
    problem.check_name(file)?;
    let spec = problem.optimize_spec(file)?;
    let chain = problem.chain(file)?;
    let t = transcribe(spec, file, chain)?;
    let r = solve(&t);
    let sol = solution_record(&t, &r, spec.verification.tolerance);
    write_outputs(problem, &t, &sol, out)?;
    Ok(sol)
}

/// The command-line entry: run, print a one-screen summary, exit code.
/// (A problem with a `rehab` section is the rehab task's: `rehab_task::run_cli`.)
pub fn run_cli(problem: &Problem, file: &Path, out: &Path) -> Result<ExitCode, AppError> {
    let sol = run(problem, file, out)?;
    let v = &sol.verification;
    println!("problem        {}", problem.name);
    println!(
        "status         {}{}",
        sol.status,
        if sol.message.is_empty() {
            String::new()
        } else {
            format!(" ({})", sol.message)
        }
    );
    println!("objective J    {:.10}", sol.objective);
    println!(
        "mesh           {} intervals, {}",
        sol.intervals, sol.transcription
    );
    println!("iterations     {}", sol.iterations);
    if let Some(thrust) = sol.mean_thrust {
        println!(
            "mean thrust    {thrust:.4} N, mean power {:.4} W",
            sol.mean_power
        );
    }
    println!("solve time     {:.3} s", sol.solve_seconds);
    println!(
        "violation      {:.2e} on the mesh; dual residual {:.2e}",
        sol.max_constraint_violation, sol.dual_residual
    );
    println!(
        "re-simulation  limit crossing {:.2e} rad, final-state error {:.2e}, periodicity error {:.2e}, max interval error {:.2e}",
        v.max_limit_violation, v.final_state_error, v.periodicity_error, v.max_interval_error
    );
    print_verdict(v, out);
    Ok(if sol.status == SqpStatus::Converged && v.safe {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// The run summary's last lines: the verification's verdict (and why not)
/// and where the results are.
pub(super) fn print_verdict(v: &crate::safety::Verification, out: &Path) {
    let why = if v.reason.is_empty() {
        String::new()
    } else {
        format!(" ({})", v.reason)
    };
    println!("safe           {}{why}", v.safe);
    println!("results        {}", out.display());
}
