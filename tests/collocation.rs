//! B1 and B2 of benchmarks.md by direct collocation: the optimal J against
//! CasADi + IPOPT (same scheme, same N, same initial guess), convergence,
//! joint limits respected on the mesh; and bad problems get a clear status.

mod common;

use serde_json::Value;
use swimleg::model::{PlanarChain, NSEG};
use swimleg::ocp::Scheme;
use swimleg::spec::ocp::transcribe;
use swimleg::sqp::{self, SqpStatus};
use swimleg::transcription::{var, Transcribed, PHI};

const REFERENCE: &str = include_str!("data/collocation_reference.json");
const B1: &str = include_str!("../problems/bench_b1.json");
const B2: &str = include_str!("../problems/bench_b2.json");

/// IPOPT's `(J, iterations)` on the same problem, scheme and mesh.
fn reference(problem: &str, scheme: &str, n: usize) -> (f64, f64) {
    let v: Value = serde_json::from_str(REFERENCE).unwrap();
    let row = v["solves"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["problem"] == problem && s["transcription"] == scheme && s["intervals"] == n)
        .expect("reference row");
    (
        row["objective"].as_f64().expect("objective"),
        row["iterations"].as_f64().expect("iterations"),
    )
}

/// The problem `text` (read as `name`) transcribed at (scheme, n), with a
/// Hessian model other than the problem's if given, and its chain.
fn transcribed(
    text: &str,
    name: &str,
    scheme: Scheme,
    n: usize,
    hessian: Option<swimleg::spec::ocp::HessianKind>,
) -> (Transcribed, PlanarChain<NSEG>) {
    let (p, file) = common::parse(text, name);
    let mut spec = p.optimize.clone().unwrap();
    spec.intervals = n;
    spec.transcription = scheme;
    if let Some(h) = hessian {
        spec.solver.hessian = h;
    }
    let chain = p.chain(file).unwrap();
    (transcribe(&spec, file, chain.clone()).unwrap(), chain)
}

/// Solve at (scheme, n); check status, J and the joint limits on the mesh.
fn check(text: &str, name: &str, bench: &str, scheme: Scheme, n: usize) {
    check_with(text, name, bench, scheme, n, None);
}

/// [`check`] with a Hessian model other than the problem's.
fn check_with(
    text: &str,
    name: &str,
    bench: &str,
    scheme: Scheme,
    n: usize,
    hessian: Option<swimleg::spec::ocp::HessianKind>,
) {
    let (t, chain) = transcribed(text, name, scheme, n, hessian);
    let r = sqp::solve(&t.nlp, t.x0.clone(), &t.settings);
    assert_eq!(
        r.status,
        SqpStatus::Converged,
        "{bench} {} N={n}: {}",
        scheme.name(),
        r.message
    );
    let (j_ref, ipopt_iterations) = reference(bench, scheme.name(), n);
    let rel = (r.objective - j_ref).abs() / j_ref;
    eprintln!(
        "{bench} {:<16} N={n}: J = {:.10} (IPOPT {j_ref:.10}), rel {rel:.2e}, {} it, {:.3} s",
        scheme.name(),
        r.objective,
        r.iterations,
        r.seconds
    );
    assert!(
        rel <= 1e-6,
        "{bench} {} N={n}: J = {} vs {j_ref} (rel {rel:e})",
        scheme.name(),
        r.objective
    );
    assert!(r.violation <= 1e-8, "constraint violation {}", r.violation);
    // issue 12's bound: at most 1.5 times IPOPT's iterations
    assert!(
        r.iterations as f64 <= 1.5 * ipopt_iterations,
        "{bench} {} N={n}: {} iterations, IPOPT {ipopt_iterations}",
        scheme.name(),
        r.iterations
    );
    // joint limits at every collocation point
    let rel_lim = t.limits.relative;
    for p in 0..t.nlp.num_points() {
        let phi = nalgebra::SVector::<f64, 4>::from_fn(|i, _| r.x[var(p, PHI, i)]);
        let q = chain.relative_angles(&phi);
        for i in 0..4 {
            assert!(
                q[i] >= rel_lim.lower[i] - 1e-8 && q[i] <= rel_lim.upper[i] + 1e-8,
                "point {p} joint {i}: q = {}",
                q[i]
            );
        }
    }
}

#[test]
fn b1_trapezoidal_n50_matches_ipopt() {
    check(B1, "problems/bench_b1.json", "B1", Scheme::Trapezoidal, 50);
}

/// Far from feasibility (violation above 1) a Newton step is taken only
/// if it solves the QP. B1's iterations 2-4 (Hermite-Simpson, N = 100) try
/// three whose first working-set update changes 109-251 of some 2500 rows;
/// none settles in its four updates. Given up at that first update, the
/// SQP reaches IPOPT's optimum in the same iterations with fewer
/// working-set factorisations.
#[test]
fn b1_gives_up_newton_steps_whose_first_update_is_large() {
    let (t, _) = transcribed(
        B1,
        "problems/bench_b1.json",
        Scheme::HermiteSimpson,
        100,
        None,
    );
    let solve = |limit: f64| {
        let mut s = t.settings;
        s.newton_first_update_limit = limit;
        sqp::solve(&t.nlp, t.x0.clone(), &s)
    };
    let given_up = solve(t.settings.newton_first_update_limit);
    let tried_out = solve(f64::INFINITY);
    let (j_ref, _) = reference("B1", "hermite-simpson", 100);
    for r in [&given_up, &tried_out] {
        assert_eq!(r.status, SqpStatus::Converged, "{}", r.message);
        assert!(
            (r.objective - j_ref).abs() / j_ref <= 1e-6,
            "J {}",
            r.objective
        );
    }
    assert_eq!(given_up.iterations, tried_out.iterations);
    let working_set =
        |r: &sqp::SqpResult| -> u64 { r.history.iter().map(|h| h.newton_factorizations).sum() };
    assert!(
        working_set(&given_up) < working_set(&tried_out),
        "{} working-set factorisations, {} without giving up",
        working_set(&given_up),
        working_set(&tried_out)
    );
}

#[test]
fn b1_hermite_simpson_n50_matches_ipopt() {
    check(
        B1,
        "problems/bench_b1.json",
        "B1",
        Scheme::HermiteSimpson,
        50,
    );
}

/// At N = 200 the working-set Newton steps, taken short of their QP's
/// solution, once cycled through seven iterates until max_iterations; the
/// filter on such steps (sqp/linesearch.rs) ends that cycle, and the Newton
/// watchdog (`SqpSettings::newton_stall`) the two-set flip that follows.
#[test]
fn b1_hermite_simpson_n200_matches_ipopt() {
    check(
        B1,
        "problems/bench_b1.json",
        "B1",
        Scheme::HermiteSimpson,
        200,
    );
}

#[test]
fn b2_trapezoidal_n50_matches_ipopt() {
    check(B2, "problems/bench_b2.json", "B2", Scheme::Trapezoidal, 50);
}

#[test]
fn b2_hermite_simpson_n50_matches_ipopt() {
    check(
        B2,
        "problems/bench_b2.json",
        "B2",
        Scheme::HermiteSimpson,
        50,
    );
}

/// The exact Lagrangian Hessian made definite by `rho J_E^T J_E`
/// (sqp/augmented.rs) reaches the same optimum as IPOPT.
#[test]
fn b2_with_the_augmented_exact_hessian_matches_ipopt() {
    for scheme in [Scheme::Trapezoidal, Scheme::HermiteSimpson] {
        check_with(
            B2,
            "problems/bench_b2.json",
            "B2",
            scheme,
            50,
            Some(swimleg::spec::ocp::HessianKind::Exact),
        );
    }
}

/// `hessian: exact` on B1, whose first iterates are far from feasible:
/// where no `rho` makes `H + rho J_E^T J_E` definite, the QP takes the
/// Gauss-Newton Hessian. With a full-space shift instead, both schemes
/// stopped at 200 iterations (J 586.2 and 615.3, steps cut short by the
/// shift); now they reach IPOPT's optimum within 1.5x its iterations.
#[test]
fn b1_with_the_exact_hessian_matches_ipopt() {
    for scheme in [Scheme::Trapezoidal, Scheme::HermiteSimpson] {
        check_with(
            B1,
            "problems/bench_b1.json",
            "B1",
            scheme,
            50,
            Some(swimleg::spec::ocp::HessianKind::Exact),
        );
    }
}

#[test]
fn unreachable_final_state_is_never_converged() {
    // B1 with torques capped at 0.5: the leg cannot lift to the final pose
    let (p, file) = common::parse(B1, "problems/bench_b1.json");
    let mut spec = p.optimize.clone().unwrap();
    spec.intervals = 20;
    let tb = spec.limits.torque.as_mut().unwrap();
    tb.lower = vec![Some(-0.5); 4];
    tb.upper = vec![Some(0.5); 4];
    spec.solver.max_iterations = 60;
    let t = transcribe(&spec, file, p.chain(file).unwrap()).unwrap();
    let r = sqp::solve(&t.nlp, t.x0.clone(), &t.settings);
    assert_ne!(
        r.status,
        SqpStatus::Converged,
        "J = {}, violation {}",
        r.objective,
        r.violation
    );
    assert!(r.violation > 1e-3, "violation {}", r.violation);
    assert!(!r.message.is_empty());
}

#[test]
fn infeasible_limits_and_too_few_intervals_are_input_errors() {
    let (p, file) = common::parse(B1, "problems/bench_b1.json");
    let chain = p.chain(file).unwrap();
    let mut spec = p.optimize.clone().unwrap();
    spec.limits.relative.as_mut().unwrap().lower[1] = Some(1.0); // above the upper 0.8
    let e = transcribe(&spec, file, chain.clone())
        .err()
        .expect("rejected");
    assert!(
        e.to_string().contains("optimize.limits.relative.lower[1]"),
        "{e}"
    );
    let mut spec = p.optimize.clone().unwrap();
    spec.intervals = 1;
    spec.transcription = Scheme::Trapezoidal;
    let e = transcribe(&spec, file, chain.clone())
        .err()
        .expect("rejected");
    assert!(e.to_string().contains("optimize.intervals"), "{e}");
    let mut spec = p.optimize.clone().unwrap();
    // the final knee angle q2 = 0.3 lies outside [0, 0.2]
    spec.limits.relative.as_mut().unwrap().upper[1] = Some(0.2);
    let e = transcribe(&spec, file, chain).err().expect("rejected");
    assert!(e.to_string().contains("optimize.final_state.phi[1]"), "{e}");
}

/// At N = 200 (Hermite-Simpson) B2's optimum has a weakly active bound: the
/// interior-point QPs leave its slack and multiplier both near 1e-6, a KKT
/// point to round-off that the termination test must recognise (it ran to
/// the iteration limit at the optimum when complementarity was the
/// min-function of slack and multiplier).
#[test]
fn b2_hermite_simpson_n200_converges_at_its_weakly_active_bound() {
    check(
        B2,
        "problems/bench_b2.json",
        "B2",
        Scheme::HermiteSimpson,
        200,
    );
}

/// `optimize bench --problem` (the protocol of the IPOPT peer's B1/B2
/// figure: several solves in one process, the median time): B2 at HS
/// N = 25 solved twice, both times at IPOPT's J, the row's time the median
/// of the two it lists, and the times of its parts within each.
#[test]
fn bench_of_one_problem_repeats_its_solve() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_optimize"))
        .args([
            "bench",
            "--problem",
            "problems/bench_b2.json",
            "--intervals",
            "25",
        ])
        .args([
            "--transcription",
            "hermite-simpson",
            "--repeats",
            "2",
            "--json",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run optimize bench");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let row: Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let (j_ref, _) = reference("B2", "hermite-simpson", 25);
    let j = row["objective"].as_f64().unwrap();
    assert_eq!(row["status"], "converged");
    assert!(
        ((j - j_ref) / j_ref).abs() <= 1e-6,
        "J {j} vs IPOPT {j_ref}"
    );
    let each: Vec<f64> = row["solve_seconds_each"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_f64().unwrap())
        .collect();
    assert_eq!(each.len(), 2);
    let median = row["solve_seconds"].as_f64().unwrap();
    assert!((median - 0.5 * (each[0] + each[1])).abs() <= 1e-12);
    // the parts (Clarabel's QPs, the working-set solves) within each whole
    for (k, whole) in each.iter().enumerate() {
        let qp = row["qp_seconds_each"][k].as_f64().unwrap();
        let ws = row["working_set_seconds_each"][k].as_f64().unwrap();
        assert!(
            qp > 0.0 && ws > 0.0 && qp + ws <= *whole,
            "{qp} + {ws} of {whole}"
        );
    }
}
