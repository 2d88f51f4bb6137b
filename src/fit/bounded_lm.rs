//! Levenberg-Marquardt with simple bounds, as an argmin [`Solver`], and the
//! stationarity (KKT) test that decides whether a fit converged.
//!
//! Each iteration solves the damped, bounded linear least-squares problem
//! `min |r + J dp|^2 + mu dp^T D dp` subject to `lower <= p + dp <= upper`
//! (Marquardt's scaling `D = diag(J^T J)`): the unconstrained minimiser when
//! it stays in the box, else a box-constrained QP on Clarabel, the bounds it
//! reaches set exactly. The trial point costs one residual-only simulation;
//! it is accepted when the actual decrease is a fair share of the predicted
//! one (gain ratio), and only then is its Jacobian computed (one
//! sensitivity simulation). The damping falls by 10 (3) when the gain ratio
//! exceeds 0.75 (0.25) and grows by a doubling factor after each rejected
//! step (Nielsen).
//!
//! Why the step is a QP: a step computed for the free values alone and then
//! clipped onto the box (or halved until inside it) is not the minimiser
//! of the model in the box. Near a bound (a damping or a stiffness going to
//! zero) the clipped step's gain ratio is poor, the damping grows by
//! factors of 2, 4, 8, 16 and then needs several good steps to come down:
//! the fit creeps along the bound (0.6 % of the cost per cycle on the
//! patient's freed stiffness and damping) and stops at its iteration limit.
//! The QP's step is the model's minimiser in the box, so the gain ratio
//! measures the model alone.
//!
//! Convergence is the first-order (KKT) condition of the bounded problem,
//! measured where statistics can read it: the Bates & Watts relative offset
//! of the free directions `sqrt(|Q1^T r|^2 / p_F) / sqrt(|Q2^T r|^2 / (m - p_F))`
//! (`J_F = Q1 R`, [`stationarity`]) at most the tolerance, i.e. the remaining
//! Gauss-Newton step is a negligible fraction of the parameters' statistical
//! uncertainty, with every active bound's multiplier of the right sign by
//! construction; or, for fits to exact data, what a step could still remove
//! is below the integration accuracy. A stall (the damping grows without a
//! decrease) is not convergence: it is reported as such.

use super::least_squares::FitProblem;
use argmin::core::{
    Error, IterState, Problem, Solver, State, TerminationReason, TerminationStatus, KV,
};
use nalgebra::{DMatrix, DVector};

/// A trial point of a step: parameters, residuals, Jacobian and cost.
type Trial = (DVector<f64>, DVector<f64>, DMatrix<f64>, f64);

/// First-order optimality of a bounded least-squares point.
#[derive(Debug, Clone, PartialEq)]
pub struct Stationarity {
    /// Relative offset of the free directions (0 when `r` is orthogonal to them).
    pub relative_offset: f64,
    /// RMS over the residuals of `r`'s part in the free directions' tangent
    /// plane, `|Q1^T r| / sqrt(m)`: what a Gauss-Newton step could still remove.
    pub tangent_rms: f64,
    /// Values held at a bound by the gradient (KKT multiplier > 0).
    pub active: Vec<usize>,
}

impl Stationarity {
    /// The KKT test: stationary when the relative offset is at most
    /// `tolerance`, or when what a step could still remove is below the
    /// residuals' resolution `resolution` (per residual: the integration
    /// accuracy; for a fit to exact data the relative offset only measures
    /// integration noise).
    pub fn stationary(&self, tolerance: f64, resolution: f64) -> bool {
        self.relative_offset <= tolerance || self.tangent_rms <= resolution
    }
}

/// Whether `p[i]` sits on its lower (`-1`) or upper (`+1`) bound.
fn at_bound(p: f64, lo: f64, hi: f64) -> i8 {
    let tol = |b: f64| 1e-10 * (1.0 + b.abs());
    if lo.is_finite() && p <= lo + tol(lo) {
        -1
    } else if hi.is_finite() && p >= hi - tol(hi) {
        1
    } else {
        0
    }
}

/// The active set at `p`: values on a bound that the gradient `g` pushes outwards.
pub fn active_set(g: &DVector<f64>, p: &[f64], lower: &[f64], upper: &[f64]) -> Vec<usize> {
    (0..p.len())
        .filter(|&i| match at_bound(p[i], lower[i], upper[i]) {
            -1 => g[i] > 0.0,
            1 => g[i] < 0.0,
            _ => false,
        })
        .collect()
}

/// The columns of `j` not in `active`.
fn free_columns(j: &DMatrix<f64>, active: &[usize]) -> (DMatrix<f64>, Vec<usize>) {
    let free: Vec<usize> = (0..j.ncols()).filter(|i| !active.contains(i)).collect();
    (j.select_columns(free.iter()), free)
}

/// The KKT test's measure at `p` with residuals `r` and Jacobian `j`.
pub fn stationarity(
    j: &DMatrix<f64>,
    r: &DVector<f64>,
    p: &[f64],
    lower: &[f64],
    upper: &[f64],
) -> Stationarity {
    let g = j.transpose() * r;
    let active = active_set(&g, p, lower, upper);
    let (jf, _) = free_columns(j, &active);
    let (m, pf) = jf.shape();
    if pf == 0 {
        return Stationarity {
            relative_offset: 0.0,
            tangent_rms: 0.0,
            active,
        };
    }
    // |Q1^T r|^2 over the numerically nonsingular directions of J_F
    let svd = jf.svd(true, false);
    let u = svd.u.expect("U computed");
    let smax = svd.singular_values.max();
    let tol = smax * f64::EPSILON * m.max(pf) as f64;
    let mut along = 0.0;
    let mut rank = 0;
    for (k, &s) in svd.singular_values.iter().enumerate() {
        if s > tol {
            along += u.column(k).dot(r).powi(2);
            rank += 1;
        }
    }
    let across = (r.norm_squared() - along).max(0.0);
    let dof = m.saturating_sub(rank).max(1) as f64;
    let relative_offset = if along == 0.0 {
        0.0
    } else if across == 0.0 {
        f64::INFINITY
    } else {
        (along / rank.max(1) as f64).sqrt() / (across / dof).sqrt()
    };
    Stationarity {
        relative_offset,
        tangent_rms: (along / m.max(1) as f64).sqrt(),
        active,
    }
}

/// Levenberg-Marquardt with bounds on the values.
pub struct BoundedLm {
    lower: Vec<f64>,
    upper: Vec<f64>,
    tolerance: f64,
    resolution: f64,
    mu: f64,
    nu: f64,
    current: Option<(DVector<f64>, DMatrix<f64>)>,
    converged: bool,
    stalled: bool,
}

impl BoundedLm {
    /// A solver for values within `[lower, upper]`, stopping where
    /// [`Stationarity::stationary`]`(tolerance, resolution)` holds.
    pub fn new(lower: Vec<f64>, upper: Vec<f64>, tolerance: f64, resolution: f64) -> Self {
        Self {
            lower,
            upper,
            tolerance,
            resolution,
            mu: 1e-3,
            nu: 2.0,
            current: None,
            converged: false,
            stalled: false,
        }
    }

    fn project(&self, p: &DVector<f64>) -> DVector<f64> {
        DVector::from_fn(p.len(), |i, _| p[i].clamp(self.lower[i], self.upper[i]))
    }

    /// The damped normal matrix in Marquardt's units `z = sqrt(D) dp`,
    /// `H = C J^T J C + mu I` with `C = D^{-1/2}`, and `C`'s diagonal.
    fn damped_system(&self, j: &DMatrix<f64>) -> (DMatrix<f64>, DVector<f64>) {
        let a = j.transpose() * j;
        let dmax = a.diagonal().max().max(1e-300);
        let c = DVector::from_fn(a.nrows(), |i, _| 1.0 / a[(i, i)].max(1e-12 * dmax).sqrt());
        let mut h = DMatrix::from_fn(a.nrows(), a.ncols(), |i, k| c[i] * a[(i, k)] * c[k]);
        for i in 0..h.nrows() {
            h[(i, i)] += self.mu;
        }
        (h, c)
    }

    /// The damped step from `p` (residuals `r`, Jacobian `j`) that stays in
    /// the box: the minimiser of `|r + J dp|^2 + mu dp^T D dp` subject to
    /// `lower <= p + dp <= upper` (Marquardt's `D = diag(J^T J)`), with the
    /// bounds the step reaches set exactly. The unconstrained minimiser
    /// when it lies in the box, else the box-constrained QP on Clarabel.
    fn step(&self, p: &DVector<f64>, r: &DVector<f64>, j: &DMatrix<f64>) -> Option<DVector<f64>> {
        let (h, c) = self.damped_system(j);
        let q = (j.transpose() * r).component_mul(&c);
        let z = h.clone().cholesky()?.solve(&(-&q));
        let trial = p + z.component_mul(&c);
        if self.project(&trial) == trial {
            return Some(trial);
        }
        let lo = DVector::from_fn(p.len(), |i, _| (self.lower[i] - p[i]) / c[i]);
        let hi = DVector::from_fn(p.len(), |i, _| (self.upper[i] - p[i]) / c[i]);
        let (z, at) = box_qp(&h, &q, &lo, &hi)?;
        let mut trial = p + z.component_mul(&c);
        for (i, side) in at {
            trial[i] = if side < 0 {
                self.lower[i]
            } else {
                self.upper[i]
            };
        }
        Some(self.project(&trial))
    }

    /// The projected Gauss-Newton step from `p` with Armijo backtracking
    /// (residual-only trials, halving up to 12 times): the accepted point
    /// with its residuals, Jacobian and cost, or `None` (then the damped
    /// step is tried).
    fn gauss_newton_step(
        &self,
        problem: &mut Problem<FitProblem>,
        p: &DVector<f64>,
        r: &DVector<f64>,
        j: &DMatrix<f64>,
        cost: f64,
    ) -> Option<Trial> {
        let g = j.transpose() * r;
        let active = active_set(&g, p.as_slice(), &self.lower, &self.upper);
        let (jf, free) = free_columns(j, &active);
        let dpf = jf.svd(true, true).solve(&(-r), 1e-12).ok()?;
        let mut t = 1.0;
        for _ in 0..12 {
            let mut trial = p.clone();
            for (k, &i) in free.iter().enumerate() {
                trial[i] += t * dpf[k];
            }
            // a Gauss-Newton step that leaves the box is not shortened
            // into it (halving it towards a bound crept along the bound at
            // a fraction of the step per iteration): the bounded damped
            // step below takes over
            if self.project(&trial) != trial {
                return None;
            }
            let slope = g.dot(&(&trial - p));
            // not a descent direction (or NaN)
            if slope.is_nan() || slope >= 0.0 {
                return None;
            }
            let ct = problem.cost(&trial).ok()?;
            if ct.is_finite() && ct <= cost + 1e-4 * slope {
                let (rt, jt) = evaluate(problem, &trial)?;
                let ct = 0.5 * rt.norm_squared();
                return Some((trial, rt, jt, ct));
            }
            t *= 0.5;
        }
        None
    }
}

/// `min 1/2 z^T H z + q^T z` subject to `lo <= z <= hi` (infinite entries:
/// no bound) on Clarabel: the minimiser and the bounds it reaches (index,
/// `-1` lower or `+1` upper: those whose multiplier exceeds their slack).
fn box_qp(
    h: &DMatrix<f64>,
    q: &DVector<f64>,
    lo: &DVector<f64>,
    hi: &DVector<f64>,
) -> Option<(DVector<f64>, Vec<(usize, i8)>)> {
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::SupportedConeT::NonnegativeConeT;
    use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus};
    let n = h.nrows();
    // P: the upper triangle of H, column by column
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    for k in 0..n {
        for i in 0..=k {
            rowval.push(i);
            nzval.push(h[(i, k)]);
        }
        colptr.push(rowval.len());
    }
    let pm = CscMatrix::new(n, n, colptr, rowval, nzval);
    // A z <= b: +z_i <= hi_i and -z_i <= -lo_i for the finite bounds
    let (mut colptr, mut rowval, mut nzval) = (vec![0], Vec::new(), Vec::new());
    let (mut b, mut rows) = (Vec::new(), Vec::new());
    for i in 0..n {
        for (side, bound) in [(1i8, hi[i]), (-1i8, lo[i])] {
            if bound.is_finite() {
                rowval.push(b.len());
                nzval.push(f64::from(side));
                b.push(f64::from(side) * bound);
                rows.push((i, side));
            }
        }
        colptr.push(rowval.len());
    }
    let am = CscMatrix::new(b.len(), n, colptr, rowval, nzval);
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .direct_solve_method("faer".to_string())
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .max_iter(200)
        .max_threads(1)
        .build()
        .ok()?;
    let cones = [NonnegativeConeT(b.len())];
    let mut solver = DefaultSolver::new(&pm, q.as_slice(), &am, &b, &cones, settings).ok()?;
    solver.solve();
    let sol = &solver.solution;
    if !matches!(
        sol.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    ) {
        return None;
    }
    let at = rows
        .iter()
        .enumerate()
        .filter(|&(k, _)| sol.z[k] > sol.s[k])
        .map(|(_, &row)| row)
        .collect();
    Some((DVector::from_column_slice(&sol.x), at))
}

type LmState = IterState<DVector<f64>, (), DMatrix<f64>, (), (), f64>;

/// Residuals and Jacobian at `p`, `None` when the simulation fails.
fn evaluate(
    problem: &mut Problem<FitProblem>,
    p: &DVector<f64>,
) -> Option<(DVector<f64>, DMatrix<f64>)> {
    let j = problem.jacobian(p).ok()?;
    let r = problem.apply(p).ok()?;
    r.iter().all(|v| v.is_finite()).then_some((r, j))
}

impl Solver<FitProblem<'_>, LmState> for BoundedLm {
    fn name(&self) -> &str {
        "Levenberg-Marquardt with bounds"
    }

    fn init(
        &mut self,
        problem: &mut Problem<FitProblem>,
        state: LmState,
    ) -> Result<(LmState, Option<KV>), Error> {
        let p0 = state
            .get_param()
            .cloned()
            .ok_or_else(|| Error::msg("Levenberg-Marquardt needs a start"))?;
        let p0 = self.project(&p0);
        let (r, j) = evaluate(problem, &p0)
            .ok_or_else(|| Error::msg("the simulation at the start failed"))?;
        let cost = 0.5 * r.norm_squared();
        self.current = Some((r, j));
        Ok((state.param(p0).cost(cost), None))
    }

    fn next_iter(
        &mut self,
        problem: &mut Problem<FitProblem>,
        state: LmState,
    ) -> Result<(LmState, Option<KV>), Error> {
        let p = state.get_param().cloned().expect("parameters set in init");
        let cost = state.get_cost();
        let (r, j) = self.current.clone().expect("evaluated in init");
        let st = stationarity(&j, &r, p.as_slice(), &self.lower, &self.upper);
        if st.stationary(self.tolerance, self.resolution) {
            self.converged = true;
            return Ok((state, None));
        }
        if let Some((t, rt, jt, ct)) = self.gauss_newton_step(problem, &p, &r, &j, cost) {
            self.current = Some((rt, jt));
            return Ok((state.param(t).cost(ct), None));
        }
        // the trial point costs a residual-only simulation; its
        // Jacobian (a sensitivity simulation) only when it is accepted
        let accepted = self.step(&p, &r, &j).and_then(|t| {
            let dp = &t - &p;
            let predicted = cost - 0.5 * (&r + &j * &dp).norm_squared();
            let ct = problem.cost(&t).ok()?;
            let rho = (cost - ct) / predicted;
            if !(predicted > 0.0 && ct < cost && rho > 1e-4) {
                return None;
            }
            let (rt, jt) = evaluate(problem, &t)?;
            let ct = 0.5 * rt.norm_squared();
            Some((t, rt, jt, ct, rho))
        });
        match accepted {
            Some((t, rt, jt, ct, rho)) => {
                // a good agreement with the model lets the damping fall
                // quickly towards a pure Gauss-Newton step
                self.mu *= if rho > 0.75 {
                    0.1
                } else if rho > 0.25 {
                    0.3
                } else {
                    1.0
                };
                self.mu = self.mu.max(1e-15);
                self.nu = 2.0;
                self.current = Some((rt, jt));
                Ok((state.param(t).cost(ct), None))
            }
            None => {
                self.mu = (self.mu * self.nu).max(1e-6);
                self.nu *= 2.0;
                if self.mu > 1e16 {
                    self.stalled = true;
                }
                Ok((state, None))
            }
        }
    }

    fn terminate(&mut self, _state: &LmState) -> TerminationStatus {
        if self.converged {
            TerminationStatus::Terminated(TerminationReason::SolverConverged)
        } else if self.stalled {
            TerminationStatus::Terminated(TerminationReason::SolverExit(
                "no decrease: the damping grew without an acceptable step".into(),
            ))
        } else {
            TerminationStatus::NotTerminated
        }
    }
}
