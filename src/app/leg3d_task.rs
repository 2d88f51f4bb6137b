//! `task: optimize` with a `leg3d` section: design the kick on the 3D leg,
//! replay it in the SE(3) model, write solution3d.json, solution3d.csv and
//! the side and front views of the motion.

use super::{plot_err, write_err, AppError};
use crate::io::results::{write_csv, write_json};
use crate::leg3d::nlp::{Collocation3d, V};
use crate::leg3d::replay::{replay, replay_reduced, Replay};
use crate::leg3d::verdict::{robust_design, MonteCarlo3d};
use crate::leg3d::{Coordinate, DOF};
use crate::plot::{stick_strip_axes, Frame};
use crate::spec::problem::Problem;
use crate::sqp::SqpStatus;
use serde::Serialize;
use std::path::Path;
use std::process::ExitCode;

/// Coupling frequency (Hz) of the SE(3) model's stiff joints in the replay:
/// the replay's joint compliance error falls as its inverse square and is
/// about 1e-4 rad here on the kick design (tests/leg3d.rs).
pub const REPLAY_JOINT_FREQUENCY: f64 = 480.0;

/// What a 3D kick design found: solution3d.json.
#[derive(Debug, Clone, Serialize)]
pub struct Solution3d {
    /// Problem name.
    pub name: String,
    /// SQP status.
    pub status: String,
    /// Its message.
    pub message: String,
    /// SQP iterations.
    pub iterations: usize,
    /// Solve time (s).
    pub solve_seconds: f64,
    /// Objective J (effort integral, N^2 m^2 s).
    pub objective: f64,
    /// Mean thrust (N).
    pub mean_thrust: f64,
    /// Mesh intervals and scheme.
    pub intervals: usize,
    /// Collocation scheme.
    pub transcription: String,
    /// Coordinate names, in the order of every row below.
    pub coordinates: Vec<&'static str>,
    /// Locked coordinates.
    pub locked: Vec<&'static str>,
    /// Collocation point times (s).
    pub time: Vec<f64>,
    /// Joint angles per point (rad).
    pub angle: Vec<[f64; DOF]>,
    /// Joint rates per point (rad/s).
    pub rate: Vec<[f64; DOF]>,
    /// Muscle torques per point (N m).
    pub torque: Vec<[f64; DOF]>,
    /// The knee's off-axis moments per point (N m): towards varus
    /// (adduction of the shank) and towards internal rotation, supplied by
    /// the knee's structures rather than its muscles.
    pub knee_off_axis: Vec<[f64; 2]>,
    /// Largest joint-angle difference of the SE(3) replay from the
    /// collocated motion (rad), and its coordinate.
    pub se3_replay_error: (f64, &'static str),
    /// The same for the reduced model's own replay (the collocation's accuracy).
    pub reduced_replay_error: (f64, &'static str),
    /// Largest accepted replay error (optimize.verification.tolerance, rad).
    pub tolerance: f64,
    /// Converged and replayed within the tolerance.
    pub verified: bool,
    /// The verdict, when the problem gives hip precautions.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub verdict: Option<Verdict3d>,
}

/// A 3D kick's verdict under hip precautions: verdict3d.json.
#[derive(Debug, Clone, Serialize)]
pub struct Verdict3d {
    /// Problem name.
    pub name: String,
    /// The kick (`flutter`, `breaststroke`).
    pub kick: &'static str,
    /// SAFE: designed, converged, replayed in the SE(3) model within the
    /// tolerance, and every Monte Carlo leg inside every limit.
    pub safe: bool,
    /// Why not, in a clinician's words (empty when safe).
    pub reasons: Vec<String>,
    /// The precautions in force, with their sources.
    pub precautions: Vec<String>,
    /// The Monte Carlo (absent when the kick could not be designed).
    pub monte_carlo: Option<MonteCarlo3d>,
    /// Design rounds (the first and each back-off of the limits a varied
    /// leg crossed; 0 when the kick could not be designed).
    pub design_rounds: usize,
}

/// Run the 3D design and write its files under `out`: the solution (when
/// the kick could be designed) and, with precautions, the verdict.
pub fn run(
    problem: &Problem,
    file: &Path,
    out: &Path,
) -> Result<(Option<Solution3d>, Option<Verdict3d>), AppError> {
    problem.check_name(file)?;
    let spec = problem.leg3d.as_ref().expect("a leg3d section");
    let design = spec.problem3d(problem, file)?;
    if !design.conflicts.is_empty() {
        let v = verdict(problem, spec.kick.name(), &design, None, None);
        let p = out.join("verdict3d.json");
        write_json(&p, &v).map_err(write_err(&p))?;
        return Ok((None, Some(v)));
    }
    let tolerance = design.planar.verification.tolerance;
    let nlp = Collocation3d::new(design.problem.clone());
    let x0 = nlp.guess(&design.planar);
    let settings = &design.planar.solver;
    let (nlp, r, mc) = match design.uncertainty {
        Some(u) => {
            let (chain, clinical) = (&design.chain, &design.clinical);
            let d = robust_design(nlp, x0, settings, chain, clinical, u, tolerance);
            (d.nlp, d.result, Some((d.monte_carlo, d.rounds)))
        }
        None => {
            let r = crate::sqp::solve(&nlp, x0, settings);
            (nlp, r, None)
        }
    };
    let se3 = replay(&nlp, &r.x, REPLAY_JOINT_FREQUENCY);
    let own = replay_reduced(&nlp, &r.x, 20);
    let mut sol = record(problem, &nlp, &r, (&se3, &own), tolerance);
    if let Some((mc, rounds)) = mc {
        let mut v = verdict(problem, spec.kick.name(), &design, Some(&sol), Some(mc));
        v.design_rounds = rounds;
        let p = out.join("verdict3d.json");
        write_json(&p, &v).map_err(write_err(&p))?;
        sol.verdict = Some(v);
    }
    write_files(problem, &nlp, &sol, out)?;
    let v = sol.verdict.clone();
    Ok((Some(sol), v))
}

/// SAFE only when the kick was designed, converged, replayed within the
/// tolerance and every Monte Carlo leg kept every limit.
fn verdict(
    problem: &Problem,
    kick: &'static str,
    design: &crate::spec::leg3d::Design3d,
    sol: Option<&Solution3d>,
    mc: Option<MonteCarlo3d>,
) -> Verdict3d {
    let mut reasons = design.conflicts.clone();
    if let Some(s) = sol {
        if s.status != "converged" {
            reasons.push(format!(
                "no kick was found within the limits ({})",
                s.message
            ));
        } else if !s.verified {
            reasons.push(format!(
                "the kick, replayed, leaves the designed motion by {:.1} deg at the {}",
                s.se3_replay_error.0.to_degrees(),
                s.se3_replay_error.1.replace('_', " ")
            ));
        }
    }
    if let Some(m) = &mc {
        if m.unsafe_samples > 0 {
            reasons.push(format!(
                "in {} of {} legs varied by {:.0} % the {} crosses its limit by up to {:.1} deg",
                m.unsafe_samples,
                m.uncertainty.samples,
                100.0 * m.uncertainty.relative,
                m.worst_coordinate.replace('_', " "),
                m.worst_crossing.to_degrees()
            ));
        }
    }
    Verdict3d {
        name: problem.name.clone(),
        kick,
        safe: reasons.is_empty() && sol.is_some() && mc.is_some(),
        reasons,
        precautions: design.precautions.clone(),
        monte_carlo: mc,
        design_rounds: 0,
    }
}

/// The record of a solve.
fn record(
    problem: &Problem,
    nlp: &Collocation3d,
    r: &crate::sqp::SqpResult,
    (se3, own): (&Replay, &Replay),
    tolerance: f64,
) -> Solution3d {
    let np = nlp.num_points();
    let name = |k: usize| Coordinate::ALL[k].name();
    let rates = |p: usize| {
        let s = nlp.joint_state(&nlp.state(&r.x, p));
        std::array::from_fn(|k| s[V + k])
    };
    let converged = r.status == SqpStatus::Converged;
    Solution3d {
        name: problem.name.clone(),
        status: format!("{:?}", r.status).to_lowercase(),
        message: r.message.clone(),
        iterations: r.iterations,
        solve_seconds: r.seconds,
        objective: r.objective,
        mean_thrust: nlp.mean_thrust(&r.x),
        intervals: nlp.problem.intervals,
        transcription: nlp.problem.scheme.name().to_string(),
        coordinates: (0..DOF).map(name).collect(),
        locked: (0..DOF)
            .filter(|&k| nlp.problem.locked[k])
            .map(name)
            .collect(),
        time: nlp.times.clone(),
        angle: (0..np).map(|p| nlp.joint_angles(&r.x, p)).collect(),
        rate: (0..np).map(rates).collect(),
        torque: (0..np).map(|p| nlp.torques(&r.x, p)).collect(),
        knee_off_axis: (0..np).map(|p| nlp.knee_off_axis(&r.x, p)).collect(),
        se3_replay_error: (se3.max_angle_error.0, name(se3.max_angle_error.1)),
        reduced_replay_error: (own.max_angle_error.0, name(own.max_angle_error.1)),
        tolerance,
        verified: converged && se3.max_angle_error.0 <= tolerance,
        verdict: None,
    }
}

/// solution3d.json, solution3d.csv, kick3d_side.svg and kick3d_front.svg.
fn write_files(
    problem: &Problem,
    nlp: &Collocation3d,
    sol: &Solution3d,
    out: &Path,
) -> Result<(), AppError> {
    let p = out.join("solution3d.json");
    write_json(&p, sol).map_err(write_err(&p))?;
    let p = out.join("problem.json");
    write_json(&p, problem).map_err(write_err(&p))?;
    let p = out.join("solution3d.csv");
    let mut header = vec!["t".to_string()];
    for what in ["angle", "rate", "torque"] {
        header.extend(sol.coordinates.iter().map(|c| format!("{what}_{c}")));
    }
    let header: Vec<&str> = header.iter().map(String::as_str).collect();
    let rows = (0..sol.time.len()).map(|p| {
        let mut r = vec![sol.time[p]];
        r.extend_from_slice(&sol.angle[p]);
        r.extend_from_slice(&sol.rate[p]);
        r.extend_from_slice(&sol.torque[p]);
        r
    });
    write_csv(&p, &header, rows).map_err(write_err(&p))?;
    views(problem, nlp, sol, out)
}

/// The side (x-y) and front (z-y) views of nine frames over the cycle.
fn views(
    problem: &Problem,
    nlp: &Collocation3d,
    sol: &Solution3d,
    out: &Path,
) -> Result<(), AppError> {
    let np = sol.time.len();
    let picks: Vec<usize> = (0..9).map(|i| i * (np - 1) / 8).collect();
    let leg = &nlp.problem.leg;
    let positions: Vec<_> = picks
        .iter()
        .map(|&p| leg.joint_positions(&sol.angle[p]))
        .collect();
    let length: f64 = leg.bodies.iter().map(|b| b.length).sum();
    for (file, axes, (h, v), spacing) in [
        ("kick3d_side.svg", ("x", "y"), (0, 1), 1.1 * length),
        ("kick3d_front.svg", ("z", "y"), (2, 1), 0.6 * length),
    ] {
        let frames: Vec<Frame> = picks
            .iter()
            .zip(&positions)
            .map(|(&p, pos)| Frame {
                t: sol.time[p],
                points: pos.iter().map(|x| (x[h], x[v])).collect(),
            })
            .collect();
        let title = format!(
            "{}: the kick seen from the {}",
            problem.name,
            if h == 0 { "side" } else { "front" }
        );
        let path = out.join(file);
        stick_strip_axes(&path, &title, &frames, spacing, axes).map_err(plot_err(&path))?;
    }
    Ok(())
}

/// The command-line entry: run, print a summary, exit 0 when converged,
/// replayed within the tolerance and (with precautions) SAFE, else 1.
pub fn run_cli(problem: &Problem, file: &Path, out: &Path) -> Result<ExitCode, AppError> {
    let (sol, verdict) = run(problem, file, out)?;
    println!("problem        {} (3D leg)", problem.name);
    if let Some(sol) = &sol {
        print_solution(sol);
    }
    let mut ok = sol.as_ref().is_some_and(|s| s.verified);
    if let Some(v) = &verdict {
        for p in &v.precautions {
            println!("precaution     {p}");
        }
        println!(
            "verdict        {}",
            if v.safe { "SAFE" } else { "NOT SAFE" }
        );
        for r in &v.reasons {
            println!("  because      {r}");
        }
        ok &= v.safe;
    }
    println!("results        {}", out.display());
    Ok(if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// The solve's lines of the summary.
fn print_solution(sol: &Solution3d) {
    let message = if sol.message.is_empty() {
        String::new()
    } else {
        format!(" ({})", sol.message)
    };
    println!("status         {}{message}", sol.status);
    println!("objective J    {:.10}", sol.objective);
    println!(
        "mesh           {} intervals, {}",
        sol.intervals, sol.transcription
    );
    println!("iterations     {}", sol.iterations);
    println!("mean thrust    {:.4} N", sol.mean_thrust);
    println!("solve time     {:.3} s", sol.solve_seconds);
    for (k, c) in sol.coordinates.iter().enumerate() {
        let (lo, hi) = sol
            .angle
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| {
                (a.min(q[k]), b.max(q[k]))
            });
        println!(
            "  {c:<16} {:7.1} .. {:6.1} deg",
            lo.to_degrees(),
            hi.to_degrees()
        );
    }
    let largest = |i: usize| {
        sol.knee_off_axis
            .iter()
            .fold(0.0_f64, |m, k| m.max(k[i].abs()))
    };
    println!(
        "knee off-axis  varus-valgus up to {:.2} N m, rotation up to {:.2} N m",
        largest(0),
        largest(1)
    );
    println!(
        "replay         SE(3) model {:.2e} rad ({}), reduced model {:.2e} rad; tolerance {:.1e}",
        sol.se3_replay_error.0, sol.se3_replay_error.1, sol.reduced_replay_error.0, sol.tolerance
    );
    println!("verified       {}", sol.verified);
}
