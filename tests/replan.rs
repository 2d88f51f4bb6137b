//! Re-planning (`optimize replan`, `app::replan_task::replan`): the
//! real-time iteration from a previous solution reaches the optimum a full
//! solve of the changed problem finds, returns an unchanged problem's
//! solution at once, and a shifted periodic optimum keeps its J; bad input
//! is one line and exit 2 before any solve. The kick design at N = 25.

mod common;

use common::{manifest, Sandbox};
use swimleg::app::replan_task::{previous_of, replan, Change, Replanned};
use swimleg::io::solution::SolutionRecord;
use swimleg::record::{mesh_rows, solve};
use swimleg::spec::ocp::transcribe;
use swimleg::spec::problem::{self, Problem};
use swimleg::sqp::{SqpResult, SqpStatus};
use swimleg::transcription::Transcribed;

const KICK: &str = "problems/kick_freestyle_design.json";

/// The kick design at N = 25 (`edit` changes its optimize section first),
/// its file, transcription and converged solve.
fn kick_25(
    edit: impl FnOnce(&mut swimleg::spec::ocp::OcpSpec),
) -> (Problem, std::path::PathBuf, Transcribed, SqpResult) {
    let file = manifest(KICK);
    let mut p = problem::load(&file).expect("kick design loads");
    let spec = p.optimize.as_mut().expect("optimize section");
    spec.intervals = 25;
    edit(spec);
    let spec = spec.clone();
    let t = transcribe(&spec, &file, p.chain(&file).expect("chain")).expect("transcribes");
    let r = solve(&t);
    assert_eq!(r.status, SqpStatus::Converged, "{}", r.message);
    (p, file, t, r)
}

/// Re-plan `p` from `prev` after `change`, at most 10 QPs.
fn replanned(
    p: &Problem,
    file: &std::path::Path,
    prev: &SolutionRecord,
    change: Change,
) -> Replanned {
    replan(p, file, (prev, file), change, 10).expect("re-plans")
}

/// Largest difference of two row sets.
fn max_diff(a: &[[f64; 4]], b: &[[f64; 4]]) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| x.iter().zip(y).map(|(u, v)| (u - v).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn small_thrust_change_reaches_the_full_solves_optimum() {
    let (p, file, t, r) = kick_25(|_| {});
    let prev = previous_of(&t, &r);
    let thrust = 3.0 * 1.02;
    let re = replanned(&p, &file, &prev, Change::Thrust(thrust));
    assert_eq!(
        re.result.status,
        SqpStatus::Converged,
        "{}",
        re.result.message
    );
    assert!(re.result.iterations <= 10);
    // the truth: the changed problem solved from scratch (its own guess)
    let spec = re.problem.optimize.as_ref().unwrap();
    assert_eq!(spec.cycle.as_ref().unwrap().min_mean_thrust, Some(thrust));
    let full_t = transcribe(spec, &file, p.chain(&file).unwrap()).unwrap();
    let full = solve(&full_t);
    assert_eq!(full.status, SqpStatus::Converged, "{}", full.message);
    assert!(
        (re.result.objective - full.objective).abs() <= 1e-6,
        "J {} against the full solve's {}",
        re.result.objective,
        full.objective
    );
    let (a, b) = (mesh_rows(&re.t, &re.result.x), mesh_rows(&full_t, &full.x));
    // both KKT points to tol_primal 1e-8 and tol_dual 1e-6: the same point
    // to well within 1e-5 rad and 1e-3 N m
    assert!(
        max_diff(&a.phi, &b.phi) <= 1e-5,
        "phi differs by {}",
        max_diff(&a.phi, &b.phi)
    );
    assert!(
        max_diff(&a.dphi, &b.dphi) <= 1e-4,
        "dphi differs by {}",
        max_diff(&a.dphi, &b.dphi)
    );
    assert!(
        max_diff(&a.torque, &b.torque) <= 1e-3,
        "torque differs by {}",
        max_diff(&a.torque, &b.torque)
    );
    let achieved = re.t.nlp.mean_thrust(&re.result.x);
    assert!(
        achieved >= thrust - 1e-8,
        "mean thrust {achieved} below {thrust}"
    );
}

#[test]
fn frequency_change_reaches_the_line_searched_sqps_optimum_from_the_same_start() {
    let (p, file, t, r) = kick_25(|_| {});
    let prev = previous_of(&t, &r);
    let re = replanned(&p, &file, &prev, Change::Frequency(1.65));
    assert_eq!(
        re.result.status,
        SqpStatus::Converged,
        "{}",
        re.result.message
    );
    let spec = re.problem.optimize.as_ref().unwrap();
    assert!((spec.duration - 1.0 / 1.65).abs() < 1e-15);
    // the truth: the line-searched SQP from the same start, the previous
    // motion run faster (from the design's own guess it ends at another of
    // the kick's local optima, J 216.10 against 215.42)
    let full = solve(&re.t);
    assert_eq!(full.status, SqpStatus::Converged, "{}", full.message);
    assert!(
        (re.result.objective - full.objective).abs() <= 1e-6,
        "J {} against the full solve's {}",
        re.result.objective,
        full.objective
    );
}

#[test]
fn no_change_returns_the_converged_solution_at_once() {
    let (p, file, t, r) = kick_25(|_| {});
    let prev = previous_of(&t, &r);
    let re = replanned(&p, &file, &prev, Change::None);
    assert_eq!(
        re.result.status,
        SqpStatus::Converged,
        "{}",
        re.result.message
    );
    assert!(re.result.iterations <= 1, "{} QPs", re.result.iterations);
    assert_eq!(re.result.objective, r.objective);
    assert_eq!(re.result.x, r.x);
}

#[test]
fn shift_reaches_the_full_solves_optimum_of_the_shifted_problem() {
    // 0.1 of the cycle is 2.5 of the 25 intervals: the shift takes the
    // midpoint of the third interval to the first node, so the start is
    // no solution of the shifted mesh (nodes and midpoints play different
    // parts in the Hermite-Simpson defects)
    let (p, file, t, r) = kick_25(|_| {});
    let prev = previous_of(&t, &r);
    let re = replanned(&p, &file, &prev, Change::Shift(0.1));
    assert_eq!(
        re.result.status,
        SqpStatus::Converged,
        "{}",
        re.result.message
    );
    // the phase condition moves with the cycle: the hip rate at the new
    // t = 0 is pinned to the previous motion's at 0.1 of the cycle
    let spec = re.problem.optimize.as_ref().unwrap();
    let pinned = spec.initial_state.dphi.as_ref().unwrap()[0].unwrap();
    let (a, b) = (mesh_rows(&t, &r.x), mesh_rows(&re.t, &re.t.x0));
    assert_eq!(a.dphi.len(), 51);
    assert!((pinned - a.dphi[5][0]).abs() < 1e-12, "pinned {pinned}");
    assert!(
        (b.dphi[0][0] - pinned).abs() < 1e-12,
        "the start holds the pin"
    );
    // the truth: the shifted problem solved from scratch
    let full_t = transcribe(spec, &file, p.chain(&file).unwrap()).unwrap();
    let full = solve(&full_t);
    assert_eq!(full.status, SqpStatus::Converged, "{}", full.message);
    assert!(
        (re.result.objective - full.objective).abs() <= 1e-6,
        "J {} against the full solve's {}",
        re.result.objective,
        full.objective
    );
}

/// A hand-made solution.json of `intervals` Hermite-Simpson intervals over
/// the kick's horizon (0.625 s).
fn solution_file(sb: &Sandbox, intervals: usize) -> std::path::PathBuf {
    let np = 2 * intervals + 1;
    let time: Vec<f64> = (0..np)
        .map(|k| 0.625 * k as f64 / (np - 1) as f64)
        .collect();
    let zeros = vec![[0.0; 4]; np];
    let v = serde_json::json!({
        "time": time, "phi": zeros, "dphi": zeros, "torque": zeros,
        "intervals": intervals, "transcription": "hermite-simpson",
    });
    let path = sb.path("solution.json");
    std::fs::write(&path, v.to_string()).unwrap();
    path
}

/// Exit 2 and one line on stderr naming every needle.
#[track_caller]
fn assert_one_line(out: &std::process::Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err:?}");
    assert!(
        err.starts_with("error: ") && err.matches('\n').count() == 1,
        "{err:?}"
    );
    for n in needles {
        assert!(err.contains(n), "{n:?} missing from {err:?}");
    }
}

#[test]
fn a_solution_of_another_mesh_is_refused() {
    let sb = Sandbox::new("replan", "mesh");
    let problem = manifest(KICK);
    // the shipped problem has 50 intervals
    let from = solution_file(&sb, 25);
    let out = sb.run(&[
        "replan",
        "--problem",
        problem.to_str().unwrap(),
        "--from",
        from.to_str().unwrap(),
        "--out",
        sb.path("out").to_str().unwrap(),
    ]);
    assert_one_line(
        &out,
        &[
            from.to_str().unwrap(),
            "field `intervals`",
            "is 25",
            "50 intervals",
        ],
    );
    assert!(!sb.path("out").exists(), "nothing written");
}

#[test]
fn bad_options_and_missing_files_are_one_line() {
    let sb = Sandbox::new("replan", "options");
    let problem = manifest(KICK);
    let from = solution_file(&sb, 50);
    for (opt, value) in [
        ("--thrust", "NaN"),
        ("--frequency", "-1"),
        ("--shift", "inf"),
    ] {
        let out = sb.run(&[
            "replan",
            "--problem",
            problem.to_str().unwrap(),
            "--from",
            from.to_str().unwrap(),
            opt,
            value,
        ]);
        assert_one_line(&out, &[&format!("option `{opt}`")]);
    }
    let missing = sb.path("nowhere.json");
    let out = sb.run(&[
        "replan",
        "--problem",
        problem.to_str().unwrap(),
        "--from",
        missing.to_str().unwrap(),
    ]);
    assert_one_line(&out, &["field `--from`", "cannot read"]);
}
