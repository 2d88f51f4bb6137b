//! The structured (Riccati) QP against Clarabel: the same QPs, the same
//! step, objective and multipliers.

mod common;

use swimleg::ocp::Scheme;
use swimleg::sqp::nlp::{HessianModel, Nlp};
use swimleg::sqp::qp::{QpOutcome, QpSubproblem};
use swimleg::sqp::stage::{QpComparison, StageSubproblem};
use swimleg::sqp::{QpSolver, SqpStatus};
use swimleg::transcription::Transcribed;

/// The QP's values at `x` with multipliers `lam` (Gauss-Newton Hessian on
/// its support).
struct Values {
    g: Vec<f64>,
    c: Vec<f64>,
    jac: Vec<f64>,
    h: Vec<f64>,
    pattern: Vec<(usize, usize)>,
}

fn values(nlp: &dyn Nlp, x: &[f64], lam: &[f64]) -> Values {
    let m = lam.len();
    let mut g = vec![0.0; x.len()];
    let mut c = vec![0.0; m];
    let mut jac = vec![0.0; nlp.jacobian_pattern().len()];
    let mut hess = vec![0.0; nlp.hessian_pattern().len()];
    nlp.gradient(x, &mut g);
    nlp.constraints(x, &mut c);
    nlp.jacobian_values(x, &mut jac);
    nlp.hessian_values(x, lam, HessianModel::GaussNewton, &mut hess);
    let support = nlp.hessian_support(HessianModel::GaussNewton);
    let h = support.iter().map(|&k| hess[k]).collect();
    let pattern = support.iter().map(|&k| nlp.hessian_pattern()[k]).collect();
    Values {
        g,
        c,
        jac,
        h,
        pattern,
    }
}

fn solved(o: QpOutcome) -> (Vec<f64>, Vec<f64>, u32) {
    match o {
        QpOutcome::Solved {
            d,
            lambda,
            iterations,
            ..
        } => (d, lambda, iterations),
        other => panic!("QP: {other:?}"),
    }
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
}

fn inf(a: &[f64]) -> f64 {
    a.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

fn stationarity(nlp: &dyn Nlp, v: &Values, d: &[f64], l: &[f64], reg: f64) -> f64 {
    let mut r = v.g.clone();
    for (i, ri) in r.iter_mut().enumerate() {
        *ri += reg * d[i];
    }
    for (e, &(i, j)) in v.pattern.iter().enumerate() {
        r[i] += v.h[e] * d[j];
        if i != j {
            r[j] += v.h[e] * d[i];
        }
    }
    for (k, &(row, col)) in nlp.jacobian_pattern().iter().enumerate() {
        r[col] += v.jac[k] * l[row];
    }
    inf(&r)
}

/// `(objective, largest violation, largest complementarity |lambda| * gap,
/// largest wrong-signed multiplier)` of a QP solution.
fn quality(nlp: &dyn Nlp, v: &Values, d: &[f64], l: &[f64], reg: f64) -> (f64, f64, f64, f64) {
    let (lo, hi) = nlp.constraint_bounds();
    let mut val = v.c.clone();
    for (k, &(row, col)) in nlp.jacobian_pattern().iter().enumerate() {
        val[row] += v.jac[k] * d[col];
    }
    let (mut viol, mut comp, mut sign) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..val.len() {
        viol = viol.max(lo[i] - val[i]).max(val[i] - hi[i]);
        if lo[i] != hi[i] {
            if l[i] > 0.0 {
                comp = comp.max(l[i] * (hi[i] - val[i]).abs());
                if !hi[i].is_finite() {
                    sign = sign.max(l[i]);
                }
            } else {
                comp = comp.max(-l[i] * (val[i] - lo[i]).abs());
                if !lo[i].is_finite() {
                    sign = sign.max(-l[i]);
                }
            }
        }
    }
    let mut obj = 0.0;
    for (i, di) in d.iter().enumerate() {
        obj += v.g[i] * di + 0.5 * reg * di * di;
    }
    for (e, &(i, j)) in v.pattern.iter().enumerate() {
        obj += if i == j {
            0.5 * v.h[e] * d[i] * d[i]
        } else {
            v.h[e] * d[i] * d[j]
        };
    }
    (obj, viol, comp, sign)
}

/// B1's first QP (N = 10, trapezoidal) by both solvers: the same
/// objective to 1e-8 and both feasible. The steps themselves differ by
/// about 1e-4 (measured), the multipliers of dependent rows more: the QP
/// is nearly flat along the accelerations (the Gauss-Newton Hessian and
/// the 1e-8 proximal term), so a step is fixed only as far as each
/// solver's tolerances fix the objective; they are printed, not compared.
#[test]
fn b1_first_qp_agrees_with_clarabel() {
    let t = common::transcribed("bench_b1.json", Scheme::Trapezoidal, 10);
    let nlp = &t.nlp;
    let lam = vec![0.0; nlp.constraint_bounds().0.len()];
    let v = values(nlp, &t.x0, &lam);
    let reg = 1e-8;
    let mut cl = QpSubproblem::new(nlp, &v.pattern, false, 0.0).unwrap();
    let (d1, l1, i1) = solved(cl.solve(nlp, &v.g, &v.c, &v.jac, &v.h, reg));
    let st = nlp.stage_structure().unwrap();
    let mut sq = StageSubproblem::new(nlp, &st, &v.pattern).unwrap();
    let (d2, l2, i2) = solved(sq.solve(nlp, &v.g, &v.c, &v.jac, &v.h, reg));
    let (q1, q2) = (
        quality(nlp, &v, &d1, &l1, reg),
        quality(nlp, &v, &d2, &l2, reg),
    );
    eprintln!(
        "d {:.2e} (|d| {:.2e}), lambda {:.2e} (|l| {:.2e}), its {i1} {i2}; stationarity {:.2e} {:.2e}; (objective, violation, complementarity, sign) {q1:?} {q2:?}",
        max_diff(&d1, &d2),
        inf(&d1),
        max_diff(&l1, &l2),
        inf(&l1),
        stationarity(nlp, &v, &d1, &l1, reg),
        stationarity(nlp, &v, &d2, &l2, reg)
    );
    assert!((q1.0 - q2.0).abs() <= 1e-8 * q1.0.abs().max(1.0));
    assert!(q1.1 <= 1e-8 && q2.1 <= 1e-8, "violations {} {}", q1.1, q2.1);
}

/// Solve `t` with the structured QP, each of its QPs solved by Clarabel
/// too; the result and the comparison.
fn checked_run(t: &Transcribed) -> (swimleg::sqp::SqpResult, QpComparison) {
    let mut s = t.settings;
    s.qp_solver = QpSolver::Structured;
    s.check_structured_qps = true;
    let r = swimleg::sqp::solve(&t.nlp, t.x0.clone(), &s);
    let check = r.qp.check.expect("the structured QP ran, checked");
    (r, check)
}

/// Every plain QP of SQP runs on B1 (both schemes, N = 25; and
/// Hermite-Simpson N = 100), B2 (Hermite-Simpson N = 25 and 100) and the
/// kick design (Hermite-Simpson N = 50) solved by the structured QP (which
/// the run uses, at the tight gap tolerance for the comparison) and by
/// Clarabel at its reference accuracy (`qp::REFERENCE_TOL`, iterative
/// refinement on). Asserted: each run converges on the structured QP
/// without a fallback to Clarabel, to the objective of the run on
/// Clarabel (1e-8), and the QPs solved by both have the same objective
/// (1e-8). Printed, not asserted: the steps' and multipliers' differences
/// and how many QPs' steps agree to 1e-8 (measured: 3 of 6, 1 of 6, 0 of
/// 2, 0 of 6, 0 of 2, 4 of 10; the largest differences 3.4e-7 .. 2.9e-5,
/// relative to max(1, |Clarabel's step|)). Neither solution is that
/// exact on these QPs, whose active sets hold many nearly dependent rows
/// (a joint's limit at the nodes and the Hermite-Simpson midpoints along
/// a stretch where it binds): Clarabel's own step moves by 1e-7 .. 2e-6
/// between its tolerances 1e-14 and 1e-15 (`examples/stage_qp_bench`
/// with `REF=1e-14 REF2=1e-15`), and B1's and B2's first QPs move by
/// 1.3e-8 and 3.1e-7 when the Jacobian and Hessian move by one unit in
/// the last place; docs/optimiser.md has the measurements.
#[test]
fn every_sqp_qp_agrees_with_clarabel() {
    for (name, scheme, n) in [
        ("bench_b1.json", Scheme::Trapezoidal, 25),
        ("bench_b1.json", Scheme::HermiteSimpson, 25),
        ("bench_b2.json", Scheme::HermiteSimpson, 25),
        ("bench_b1.json", Scheme::HermiteSimpson, 100),
        ("bench_b2.json", Scheme::HermiteSimpson, 100),
        ("kick_freestyle_design.json", Scheme::HermiteSimpson, 50),
    ] {
        let t = common::transcribed(name, scheme, n);
        let (r, c) = checked_run(&t);
        let reference = swimleg::sqp::solve(&t.nlp, t.x0.clone(), &t.settings);
        let (ours, theirs) = c.seconds_per_qp();
        eprintln!(
            "{name} {scheme:?} {n}: {:?} in {} its, J {} (Clarabel's run {}); {:?}; per QP ours {:.2} ms, Clarabel {:.2} ms",
            r.status,
            r.iterations,
            r.objective,
            reference.objective,
            r.qp,
            ours * 1e3,
            theirs * 1e3
        );
        assert_eq!(r.status, SqpStatus::Converged);
        assert_eq!(r.qp.solver, QpSolver::Structured);
        assert!(r.qp.structured_qps > 0);
        assert_eq!(r.qp.fallbacks, 0);
        assert_eq!(reference.qp.solver, QpSolver::Clarabel);
        let dj = (r.objective - reference.objective).abs();
        assert!(dj <= 1e-8 * reference.objective.abs().max(1.0), "{dj}");
        assert!(c.qps > 0);
        assert!(c.objective <= 1e-8, "{}", c.objective);
        eprintln!(
            "  steps agreeing to 1e-8: {} of {} QPs compared",
            c.steps_agreeing, c.qps
        );
    }
}
