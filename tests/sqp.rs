//! The SQP's parts on small NLPs with known solutions (termination at a
//! degenerate KKT point, restoration from an infeasible linearisation,
//! infeasibility, the working-set Newton step's local rate), and the kick
//! design grid on a coarse mesh.

use swimleg::app::kick_grid;
use swimleg::ocp::Scheme;
use swimleg::sqp::augmented::AugmentedHessian;
use swimleg::sqp::eqp::{Bound, EqpSolver, InertiaSettings, PointValues, QpCheck, Regularization};
use swimleg::sqp::nlp::{HessianModel, Nlp};
use swimleg::sqp::termination::{kkt_residuals, TerminationSettings};
use swimleg::sqp::{self, IterationRecord, NewtonOutcome, SqpSettings, SqpStatus, StepKind};

/// A small dense NLP in two variables from closures.
struct Small {
    l: Vec<f64>,
    u: Vec<f64>,
    f: fn(&[f64]) -> f64,
    g: fn(&[f64]) -> [f64; 2],
    /// Objective Hessian `[h00, h01, h11]`.
    h: fn(&[f64]) -> [f64; 3],
    c: fn(&[f64], &mut [f64]),
    /// Jacobian rows (dense 2 columns).
    j: fn(&[f64]) -> Vec<[f64; 2]>,
    /// Constraint Hessians `[h00, h01, h11]` per row.
    ch: fn(&[f64]) -> Vec<[f64; 3]>,
    linear: Vec<bool>,
    jp: Vec<(usize, usize)>,
    hp: Vec<(usize, usize)>,
}

impl Small {
    #[allow(clippy::too_many_arguments)]
    fn new(
        l: Vec<f64>,
        u: Vec<f64>,
        f: fn(&[f64]) -> f64,
        g: fn(&[f64]) -> [f64; 2],
        h: fn(&[f64]) -> [f64; 3],
        c: fn(&[f64], &mut [f64]),
        j: fn(&[f64]) -> Vec<[f64; 2]>,
        ch: fn(&[f64]) -> Vec<[f64; 3]>,
        linear: Vec<bool>,
    ) -> Self {
        let m = l.len();
        let jp = (0..m).flat_map(|r| [(r, 0), (r, 1)]).collect();
        Self {
            l,
            u,
            f,
            g,
            h,
            c,
            j,
            ch,
            linear,
            jp,
            hp: vec![(0, 0), (0, 1), (1, 1)],
        }
    }
}

impl Nlp for Small {
    fn num_vars(&self) -> usize {
        2
    }
    fn constraint_bounds(&self) -> (&[f64], &[f64]) {
        (&self.l, &self.u)
    }
    fn objective(&self, x: &[f64]) -> f64 {
        (self.f)(x)
    }
    fn gradient(&self, x: &[f64], g: &mut [f64]) {
        g.copy_from_slice(&(self.g)(x));
    }
    fn constraints(&self, x: &[f64], c: &mut [f64]) {
        (self.c)(x, c)
    }
    fn jacobian_pattern(&self) -> &[(usize, usize)] {
        &self.jp
    }
    fn jacobian_values(&self, x: &[f64], v: &mut [f64]) {
        for (r, row) in (self.j)(x).iter().enumerate() {
            v[2 * r] = row[0];
            v[2 * r + 1] = row[1];
        }
    }
    fn hessian_pattern(&self) -> &[(usize, usize)] {
        &self.hp
    }
    fn hessian_values(&self, x: &[f64], lambda: &[f64], model: HessianModel, v: &mut [f64]) {
        v.copy_from_slice(&(self.h)(x));
        if model != HessianModel::GaussNewton {
            for (r, hc) in (self.ch)(x).iter().enumerate() {
                for k in 0..3 {
                    v[k] += lambda[r] * hc[k];
                }
            }
        }
    }
    fn is_linear_row(&self, i: usize) -> bool {
        self.linear[i]
    }
}

/// `min (x0 - 1)^2 + x1^2` s.t. `x0 <= 1` (weakly active: at the solution
/// `x0 = 1` with multiplier 0) and `x1 = 0` written twice (dependent
/// gradients, so the multipliers are not unique): a degenerate KKT point
/// (neither strict complementarity nor LICQ) at `(1, 0)`.
fn degenerate() -> Small {
    Small::new(
        vec![f64::NEG_INFINITY, 0.0, 0.0],
        vec![1.0, 0.0, 0.0],
        |x| (x[0] - 1.0).powi(2) + x[1] * x[1],
        |x| [2.0 * (x[0] - 1.0), 2.0 * x[1]],
        |_| [2.0, 0.0, 2.0],
        |x, c| {
            c[0] = x[0];
            c[1] = x[1];
            c[2] = 2.0 * x[1];
        },
        |_| vec![[1.0, 0.0], [0.0, 1.0], [0.0, 2.0]],
        |_| vec![[0.0; 3]; 3],
        vec![true, true, true],
    )
}

#[test]
fn termination_recognises_a_degenerate_kkt_point() {
    let nlp = degenerate();
    let x = [1.0, 0.0];
    let (mut g, mut c) = ([0.0; 2], [0.0; 3]);
    let mut jac = vec![0.0; 6];
    nlp.gradient(&x, &mut g);
    nlp.constraints(&x, &mut c);
    nlp.jacobian_values(&x, &mut jac);
    let t = TerminationSettings::default();
    // any multipliers of the dependent rows: zero gradient there
    for lam in [[0.0, 0.0, 0.0], [0.0, 2.0, -1.0], [0.0, -4.0, 2.0]] {
        let r = kkt_residuals(&nlp, &g, &c, &jac, &lam, t.s_max);
        assert!(t.is_kkt_point(&r), "{lam:?}: {r:?}");
    }
    // a multiplier of the wrong kind on the weakly active row is not KKT:
    // it leaves a gradient residual
    let r = kkt_residuals(&nlp, &g, &c, &jac, &[1.0, 0.0, 0.0], t.s_max);
    assert!(!t.is_kkt_point(&r));
    // away from the bound, a nonzero multiplier breaks complementarity
    let x = [0.5, 0.0];
    nlp.gradient(&x, &mut g);
    nlp.constraints(&x, &mut c);
    let r = kkt_residuals(&nlp, &g, &c, &jac, &[0.0, 0.0, 0.0], t.s_max);
    assert!(r.dual > 0.5 && !t.is_kkt_point(&r));
    let r = kkt_residuals(&nlp, &g, &c, &jac, &[1.0, 0.0, 0.0], t.s_max);
    assert!(r.dual < 1e-12 && r.complementarity > 0.4 && !t.is_kkt_point(&r));
}

#[test]
fn sqp_converges_at_the_degenerate_point() {
    let nlp = degenerate();
    let r = sqp::solve(&nlp, vec![-2.0, 3.0], &SqpSettings::default());
    assert_eq!(r.status, SqpStatus::Converged, "{}", r.message);
    // at the weakly active bound, complementarity (1 - x0) lambda_0 <= tol
    // (IPOPT's product; s_c = 1 here) with stationarity lambda_0 =
    // 2 (1 - x0) + r (|r| <= tol_dual) bounds the distance:
    // 2 (1 - x0)^2 <= tol, so 1 - x0 <= sqrt(tol / 2) (the error an
    // interior-point method leaves at a degenerate bound, IPOPT's too)
    let s = SqpSettings::default();
    let bound = (s.tol_complementarity / 2.0).sqrt();
    assert!(r.x[0] <= 1.0 + 1e-8 && 1.0 - r.x[0] <= bound, "{:?}", r.x);
    assert!(r.x[1].abs() < 1e-8, "{:?}", r.x);
    assert!(r.objective <= bound * bound, "{}", r.objective);
    // a convex quadratic: the first QP step is exact
    assert!(r.iterations <= 2, "{} iterations", r.iterations);
}

/// The working-set Newton step at `x` on `rows` of `nlp`, and what the
/// check of it as the full QP's solution says.
fn newton_check(nlp: &Small, x: [f64; 2], rows: &[(usize, Bound)]) -> (Vec<f64>, QpCheck) {
    let m = nlp.l.len();
    let (mut g, mut c) = ([0.0; 2], vec![0.0; m]);
    let mut jac = vec![0.0; 2 * m];
    let mut hess = [0.0; 3];
    nlp.gradient(&x, &mut g);
    nlp.constraints(&x, &mut c);
    nlp.jacobian_values(&x, &mut jac);
    nlp.hessian_values(&x, &vec![0.0; m], HessianModel::Exact, &mut hess);
    let mut eqp = EqpSolver::new(nlp, InertiaSettings::default());
    let at = PointValues {
        g: &g,
        c: &c,
        jac: &jac,
        hess: &hess,
    };
    let st = eqp
        .solve(nlp, rows, &at, Regularization::Usual)
        .expect("factorises");
    let check = st.check_qp_solution(nlp, rows, &c, &jac, 1e-10);
    (st.d, check)
}

#[test]
fn newton_step_on_dependent_working_rows_is_the_qp_solution_when_they_agree() {
    // x1 = 0 and 2 x1 = 0: dependent gradients, one solution d1 = -x1; from
    // (0.5, 0.1) the Newton step (exact for this quadratic) is (0.5, -0.1),
    // which also keeps x0 <= 1
    let nlp = degenerate();
    let rows = [(1, Bound::Equality), (2, Bound::Equality)];
    let (d, check) = newton_check(&nlp, [0.5, 0.1], &rows);
    assert_eq!(check, QpCheck::Solution);
    assert!(
        (d[0] - 0.5).abs() < 1e-9 && (d[1] + 0.1).abs() < 1e-9,
        "{d:?}"
    );
    // x0 <= 1 held as well: the step is the same (the bound is weakly
    // active at the solution, multiplier 0: the right sign)
    let rows = [
        (0, Bound::Upper),
        (1, Bound::Equality),
        (2, Bound::Equality),
    ];
    let (d, check) = newton_check(&nlp, [0.5, 0.1], &rows);
    assert_eq!(check, QpCheck::Solution);
    assert!((d[0] - 0.5).abs() < 1e-9, "{d:?}");
}

#[test]
fn newton_step_on_inconsistent_working_rows_is_never_taken() {
    // x1 = 0 and x1 + x1^2 = 0 linearised at x1 = 0.1: d1 = -0.1 and
    // d1 = -0.11 / 1.2, parallel gradients, no common step
    let nlp = Small::new(
        vec![0.0, 0.0],
        vec![0.0, 0.0],
        |x| (x[0] - 1.0).powi(2) + x[1] * x[1],
        |x| [2.0 * (x[0] - 1.0), 2.0 * x[1]],
        |_| [2.0, 0.0, 2.0],
        |x, c| {
            c[0] = x[1];
            c[1] = x[1] + x[1] * x[1];
        },
        |x| vec![[0.0, 1.0], [0.0, 1.0 + 2.0 * x[1]]],
        |_| vec![[0.0; 3], [0.0, 0.0, 2.0]],
        vec![true, false],
    );
    let rows = [(0, Bound::Equality), (1, Bound::Equality)];
    let (_, check) = newton_check(&nlp, [0.0, 0.1], &rows);
    assert_eq!(check, QpCheck::Inconsistent);
    // the SQP still solves the problem (x1 = 0 meets both rows)
    let r = sqp::solve(&nlp, vec![0.0, 0.1], &SqpSettings::default());
    assert_eq!(r.status, SqpStatus::Converged, "{}", r.message);
    assert!(
        (r.x[0] - 1.0).abs() < 1e-8 && r.x[1].abs() < 1e-8,
        "{:?}",
        r.x
    );
}

/// `min 1/2 (-x0^2 + 2 x0 x1 + x1^2) + x0 / 2 + x1` on `0 <= x0 <= 2`: an
/// indefinite Hessian, positive definite on `x0 = const`. At `(0, 0)`,
/// holding `x0 >= 0` the step has a wrong-signed multiplier (the objective
/// falls as `x0` grows); without it the inertia-corrected (shifted) step
/// moves `x0` below 0: the working-set updates alternate between the two
/// sets. (The solution is `(2, -3)`.)
fn alternating() -> Small {
    Small::new(
        vec![0.0],
        vec![2.0],
        |x| 0.5 * (-x[0] * x[0] + 2.0 * x[0] * x[1] + x[1] * x[1]) + 0.5 * x[0] + x[1],
        |x| [-x[0] + x[1] + 0.5, x[0] + x[1] + 1.0],
        |_| [-1.0, 1.0, 1.0],
        |x, c| c[0] = x[0],
        |_| vec![[1.0, 0.0]],
        |_| vec![[0.0; 3]],
        vec![true],
    )
}

#[test]
fn working_set_updates_can_alternate_on_an_indefinite_hessian() {
    // the mechanism the Newton step's cycle test guards against (the kick
    // below): each set's check names the other
    let nlp = alternating();
    let held = [(0, Bound::Lower)];
    let (d, check) = newton_check(&nlp, [0.0, 0.0], &held);
    assert_eq!(check, QpCheck::Update(vec![]), "{d:?}");
    let (d, check) = newton_check(&nlp, [0.0, 0.0], &[]);
    assert!(d[0] < 0.0, "{d:?}");
    assert_eq!(check, QpCheck::Update(held.to_vec()));
}

/// The 1.0 Hz, 3 N kick (trapezoidal, N = 50): near its optimum the
/// working-set updates of every Newton step alternated between two sets
/// (a row whose multiplier has the wrong sign while it is held, and which
/// the inertia-shifted step without it breaks), each step taken from the
/// shifted set, and the SQP stopped at max_iterations (200) at J 339.38.
/// Holding the set whose reduced Hessian is positive definite when an
/// update returns to a set already solved, it converges at the optimum
/// CasADi + IPOPT reach from the same guess (J = 338.064975658 in 42
/// iterations: ../shared/peers/ipopt/kick_ocp.py solve --N 50 --scheme
/// trap --freq 1.0 --min-thrust 3, run beside ours on 2026-12-20).
#[test]
fn a_kick_whose_working_set_updates_alternate_converges_at_ipopts_optimum() {
    let r = kick_grid::solve_one(1.0, 3.0, 50, Scheme::Trapezoidal);
    assert_converged_at(&r, 338.064975658);
    assert_newton_records_agree(&r.history);
}

/// The 1.2 Hz, 2 N kick (Hermite-Simpson, N = 100): near its optimum the
/// Gauss-Newton QP steps crawled (0.07 long, the dual residual falling 1 %
/// an iteration) while every Newton step, 2.3-3.3 long, was refused as
/// longer than ten times the last step, and the SQP stopped at
/// max_iterations (200) with J 4e-7 above IPOPT's. Widening the allowed
/// length after each refusal, it converges at the optimum CasADi + IPOPT
/// reach from the same guess (J = 165.439642648 in 50 iterations:
/// ../shared/peers/ipopt/kick_ocp.py solve --N 100 --scheme hs --freq 1.2
/// --min-thrust 2, run beside ours on 2026-12-21).
#[test]
fn a_kick_whose_newton_steps_outgrow_the_crawling_qp_steps_converges_at_ipopts_optimum() {
    let r = kick_grid::solve_one(1.2, 2.0, 100, Scheme::HermiteSimpson);
    assert_converged_at(&r, 165.439642648);
    assert_within_issue_iterations(&r, 50);
    assert_newton_records_agree(&r.history);
}

/// `r` took at most 1.5 times IPOPT's `ipopt` iterations (issue 12).
fn assert_within_issue_iterations(r: &sqp::SqpResult, ipopt: usize) {
    assert!(
        r.iterations as f64 <= 1.5 * ipopt as f64,
        "{} iterations, over 1.5x IPOPT's {ipopt}",
        r.iterations
    );
}

/// `r` converged, at the objective `ipopt` to 1e-6 (the grid's test of the
/// same local optimum).
fn assert_converged_at(r: &sqp::SqpResult, ipopt: f64) {
    assert_eq!(r.status, SqpStatus::Converged, "{}", r.message);
    assert!(
        ((r.objective - ipopt) / ipopt).abs() <= 1e-6,
        "J {} against IPOPT's {ipopt}",
        r.objective
    );
}

/// `min x0^2 + x1^2` on the circle `x0^2 + x1^2 = 4`... with `x0 <= 3` and
/// `x1 = 0.5` (linear): feasible at `x0 = sqrt(3.75)`, but linearised at
/// `x0 = 0.1` the circle asks for `x0 ~ 20`, beyond `x0 <= 3`: the first
/// QP is infeasible and the elastic QP (restoration) gives the steps.
fn circle() -> Small {
    Small::new(
        vec![4.0, f64::NEG_INFINITY, 0.5],
        vec![4.0, 3.0, 0.5],
        |x| x[0] * x[0] + x[1] * x[1],
        |x| [2.0 * x[0], 2.0 * x[1]],
        |_| [2.0, 0.0, 2.0],
        |x, c| {
            c[0] = x[0] * x[0] + x[1] * x[1];
            c[1] = x[0];
            c[2] = x[1];
        },
        |x| vec![[2.0 * x[0], 2.0 * x[1]], [1.0, 0.0], [0.0, 1.0]],
        |_| vec![[2.0, 0.0, 2.0], [0.0; 3], [0.0; 3]],
        vec![false, true, true],
    )
}

#[test]
fn restoration_leads_from_an_infeasible_linearisation_to_the_solution() {
    let nlp = circle();
    let r = sqp::solve(&nlp, vec![0.1, 0.5], &SqpSettings::default());
    assert_eq!(r.status, SqpStatus::Converged, "{}", r.message);
    assert!(r.history[0].elastic, "the first QP is infeasible");
    assert!((r.x[0] - 3.75f64.sqrt()).abs() < 1e-7, "{:?}", r.x);
    assert!((r.x[1] - 0.5).abs() < 1e-9);
}

#[test]
fn infeasible_constraints_are_reported_never_converged() {
    // x0^2 + x1^2 = -1 has no solution; the violation is least at 0
    let nlp = Small::new(
        vec![-1.0],
        vec![-1.0],
        |x| x[0] + x[1],
        |_| [1.0, 1.0],
        |_| [0.0; 3],
        |x, c| c[0] = x[0] * x[0] + x[1] * x[1],
        |x| vec![[2.0 * x[0], 2.0 * x[1]]],
        |_| vec![[2.0, 0.0, 2.0]],
        vec![false],
    );
    let r = sqp::solve(&nlp, vec![0.7, -0.3], &SqpSettings::default());
    assert_ne!(r.status, SqpStatus::Converged);
    assert!(r.violation > 0.5, "{}", r.violation);
}

#[test]
fn newton_steps_converge_quadratically_on_a_curved_constraint() {
    // min x0 + x1 on the circle x0^2 + x1^2 = 2: solution (-1, -1), lambda
    // 1/2; Gauss-Newton (objective Hessian 0) has no curvature at all, so
    // only the Lagrangian Hessian finishes fast
    let nlp = Small::new(
        vec![2.0],
        vec![2.0],
        |x| x[0] + x[1],
        |_| [1.0, 1.0],
        |_| [0.0; 3],
        |x, c| c[0] = x[0] * x[0] + x[1] * x[1],
        |x| vec![[2.0 * x[0], 2.0 * x[1]]],
        |_| vec![[2.0, 0.0, 2.0]],
        vec![false],
    );
    let r = sqp::solve(&nlp, vec![-1.3, -0.6], &SqpSettings::default());
    assert_eq!(r.status, SqpStatus::Converged, "{}", r.message);
    assert!((r.x[0] + 1.0).abs() < 1e-8 && (r.x[1] + 1.0).abs() < 1e-8);
    assert!((r.lambda[0] - 0.5).abs() < 1e-6, "{:?}", r.lambda);
    assert!(r.history.iter().any(|h| h.kind == StepKind::Newton));
    assert!(r.iterations <= 12, "{} iterations", r.iterations);
    // no working set before the first QP: no Newton attempt
    assert_eq!(r.history[0].newton, NewtonOutcome::NotTried);
    assert_newton_records_agree(&r.history);
}

/// Each iteration's record of its Newton step agrees with the step taken:
/// a Newton step was taken exactly when the outcome says so, an attempt
/// spends at least one working-set factorisation and no attempt none, and
/// the history's factorisation count is the QPs' iterations plus those.
fn assert_newton_records_agree(history: &[IterationRecord]) {
    for h in history {
        let taken = matches!(h.newton, NewtonOutcome::Solution | NewtonOutcome::Inexact);
        assert_eq!(taken, h.kind == StepKind::Newton, "{h:?}");
        assert_eq!(
            h.newton == NewtonOutcome::NotTried,
            h.newton_factorizations == 0,
            "{h:?}"
        );
        assert_eq!(taken, h.qp_iterations == 0, "{h:?}");
    }
    let qp: u64 = history.iter().map(|h| u64::from(h.qp_iterations)).sum();
    let eqp: u64 = history.iter().map(|h| h.newton_factorizations).sum();
    assert_eq!(sqp::factorizations(history), qp + eqp);
}

#[test]
fn status_is_honest_when_stopped_short() {
    // one iteration cannot reach the circle problem's tolerances
    let nlp = circle();
    let s = SqpSettings {
        max_iterations: 1,
        ..Default::default()
    };
    let r = sqp::solve(&nlp, vec![0.1, 0.5], &s);
    assert_eq!(r.status, SqpStatus::MaxIterations);
    assert!(r.violation > s.tol_primal);
}

#[test]
fn kick_design_grid_converges_on_a_coarse_mesh() {
    // 4 frequencies x 3 thrusts, both schemes, N = 10 (the bench runs N = 25-100)
    for scheme in [Scheme::Trapezoidal, Scheme::HermiteSimpson] {
        for row in kick_grid::run(10, scheme) {
            let r = &row.result;
            assert_eq!(
                r.status,
                SqpStatus::Converged,
                "{} Hz, {} N, {}: {} after {} iterations",
                row.freq,
                row.thrust,
                scheme.name(),
                r.message,
                r.iterations
            );
            assert!(r.violation <= 1e-8 && r.dual_residual <= 1e-6);
            assert_newton_records_agree(&r.history);
        }
    }
}

/// The 1.4 Hz, 5 N kick (Hermite-Simpson, N = 50): at its optimum the
/// working rows are nearly dependent, and the Newton step on the QP's
/// working set, solved with the usual dual regularisation, misses those
/// rows by 2e-8. Before the second solve with the smaller regularisation
/// the SQP cycled there to max_iterations (200); now it converges at the
/// optimum CasADi + IPOPT reach from the same guess (J = 657.205950324,
/// ../shared/peers/ipopt/kick_ocp.py, run beside ours on 2026-12-20).
#[test]
fn a_kick_with_dependent_working_rows_converges_at_ipopts_optimum() {
    let r = kick_grid::solve_one(1.4, 5.0, 50, Scheme::HermiteSimpson);
    assert_converged_at(&r, 657.205950324);
    assert_within_issue_iterations(&r, 42);
}

/// `min 1/2 (a x0^2 + b x1^2)` with the one row `x0`, an equality or not.
fn quadratic_with_row(a: f64, b: f64, equality: bool) -> (Small, [f64; 3]) {
    let upper = if equality { 0.0 } else { 1.0 };
    let nlp = Small::new(
        vec![0.0],
        vec![upper],
        |_| 0.0,
        |_| [0.0, 0.0],
        |_| [0.0; 3],
        |x, c| c[0] = x[0],
        |_| vec![[1.0, 0.0]],
        |_| vec![[0.0; 3]],
        vec![true],
    );
    (nlp, [a, 0.0, b])
}

/// The augmented exact Hessian is used exactly where Debreu's lemma gives
/// it: `H + rho J_E^T J_E` is positive definite for a large `rho` if and
/// only if `H` is positive definite on the null space of the equality rows.
#[test]
fn augmented_hessian_is_definite_only_where_h_is_on_the_equality_null_space() {
    let jac = [1.0, 0.0];
    // (H's diagonal, row x0 an equality, definite for some rho)
    let cases = [
        ((-1.0, 1.0), true, true),   // null space x1: H = 1 there
        ((1.0, -1.0), true, false),  // null space x1: H = -1 there
        ((-1.0, 1.0), false, false), // no equality row: H itself, indefinite
        ((1.0, 2.0), false, true),   // H definite already
    ];
    for ((a, b), equality, definite) in cases {
        let (nlp, hess) = quadratic_with_row(a, b, equality);
        let mut aug = AugmentedHessian::new(&nlp);
        let mut vals = vec![0.0; aug.pattern.len()];
        assert_eq!(
            aug.values(&hess, &jac, &mut vals),
            definite,
            "H = diag({a}, {b}), equality {equality}"
        );
        if !definite {
            continue;
        }
        let slot = |r, c| aug.pattern.iter().position(|&p| p == (r, c)).unwrap();
        let (d0, d1) = (slot(0, 0), slot(1, 1));
        // P = H + rho e0 e0^T over the equality rows: only (0, 0) moves
        let shifted = if equality { a + aug.rho } else { a };
        assert!((vals[d0] - shifted).abs() <= 1e-12 * aug.rho.max(1.0));
        assert_eq!(vals[d1], b);
        // the Gauss-Newton fallback's assembly: H as it is, rho 0
        aug.unaugmented(&hess, &jac, &mut vals);
        assert_eq!((vals[d0], vals[d1], aug.rho), (a, b, 0.0));
    }
}
