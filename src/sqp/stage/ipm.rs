//! Mehrotra's predictor-corrector interior point on a [`StageQp`].
//!
//! The inequality rows are eliminated from each Newton system
//! ([`super::bounds`]), leaving the stage-structured KKT system of the
//! Riccati recursion ([`super::riccati`]) with Hessians `H_k + D_k' Sigma_k
//! D_k`. A global row is `a' z - y = 0` with a slack variable `y` in the
//! row's bounds (`a' z = b` for an equality); its multipliers `mu` are
//! found by a Schur complement: with `K^-1` the Riccati solution map and
//! `x_0` the solution without the global rows,
//! `(G K^-1 G' + diag(1 / Sigma_y)) dmu = G x_0 + R_g + (R_y + w_y) / Sigma_y`,
//! then `dz` solved again with `G' dmu` in the gradient. `G K^-1 G'` costs
//! one backward pass with a column per row ([`Factor::schur`]), once per
//! iteration.

use super::bounds::{Bounds, BoundsStep, Compl, TO_BOUNDARY};
use super::reduce;
use super::riccati::{Factor, KktRhs, KktSolution, StageQp};
use nalgebra::{DMatrix, DVector};

/// Iterative refinement steps of a Newton direction at most.
const REFINEMENT_STEPS: usize = 2;

/// A direction is refined while what it leaves of its Newton system
/// exceeds this fraction of the termination tolerances.
const REFINEMENT_FRACTION: f64 = 0.1;

/// Directions are refined once both residuals are within this factor of
/// their tolerances.
const REFINEMENT_FROM: f64 = 100.0;

/// Tolerances and limits of the interior point.
#[derive(Debug, Clone, Copy)]
pub struct IpmSettings {
    /// Iteration limit.
    pub max_iterations: u32,
    /// Primal and dual residuals, relative to `1 +` the data's size.
    pub tol_feas: f64,
    /// Complementarity `sum t z`, relative to `max(1, |objective|)`.
    pub tol_gap: f64,
}

impl Default for IpmSettings {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            tol_feas: 1e-10,
            tol_gap: 1e-10,
        }
    }
}

/// The interior point's solution.
#[derive(Debug, Clone)]
pub struct IpmSolution {
    /// Stage variables.
    pub z: Vec<DVector<f64>>,
    /// Stage equality multipliers.
    pub nu: Vec<DVector<f64>>,
    /// Dynamics multipliers.
    pub pi: Vec<DVector<f64>>,
    /// Stage inequality multipliers `z_u - z_l`.
    pub ineq: Vec<DVector<f64>>,
    /// Global row multipliers.
    pub global: Vec<f64>,
    /// Iterations.
    pub iterations: u32,
}

/// The iterate.
struct Iterate {
    x: KktSolution,
    /// Global multipliers.
    mu: DVector<f64>,
    /// Global slack variables (equality rows: their value).
    y: DVector<f64>,
    /// Stage inequality rows.
    b: Vec<Bounds>,
    /// Global rows' bounds on `y` (none for equalities).
    gb: Bounds,
}

/// The residuals of the KKT conditions.
struct Residuals {
    /// Stationarity per stage.
    d: Vec<DVector<f64>>,
    /// Stationarity of `y`.
    y: DVector<f64>,
    /// Dynamics `[A B] z_k + c_k - s_{k+1}`.
    dynamics: Vec<DVector<f64>>,
    /// Equalities `E z - e`.
    eq: Vec<DVector<f64>>,
    /// Global rows `a' z - y`.
    g: DVector<f64>,
    /// Inequality residuals `(R_l, R_u)` per stage.
    b: Vec<(DVector<f64>, DVector<f64>)>,
    /// Of the global slacks.
    gb: (DVector<f64>, DVector<f64>),
    /// The largest term of the stationarity residuals (`|H z|`, `|E' nu|`,
    /// `|D' z|`, `|[A B]' pi|`, `|pi|`, `|a mu|`).
    dual_terms: f64,
}

/// A Newton direction.
struct Direction {
    x: KktSolution,
    mu: DVector<f64>,
    y: DVector<f64>,
    b: Vec<BoundsStep>,
    gb: BoundsStep,
}

fn inf(v: &DVector<f64>) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

fn inf_all<'a>(vs: impl IntoIterator<Item = &'a DVector<f64>>) -> f64 {
    vs.into_iter().fold(0.0f64, |m, v| m.max(inf(v)))
}

fn finite_inf(v: &DVector<f64>) -> f64 {
    v.iter()
        .filter(|x| x.is_finite())
        .fold(0.0f64, |m, x| m.max(x.abs()))
}

fn is_eq(qp: &StageQp, r: usize) -> bool {
    qp.global[r].lo == qp.global[r].hi
}

impl Iterate {
    /// The start: zero variables and multipliers, slacks at least 1.
    fn start(qp: &StageQp) -> Self {
        let x = KktSolution::zeros(qp);
        let b = qp
            .stages
            .iter()
            .map(|s| Bounds::new(s.lo.clone(), s.hi.clone(), &DVector::zeros(s.lo.len())))
            .collect();
        let ng = qp.global.len();
        let y = DVector::from_fn(ng, |r, _| if is_eq(qp, r) { qp.global[r].lo } else { 0.0 });
        let side = |r: usize, v: f64| if is_eq(qp, r) { f64::NAN } else { v };
        let glo = DVector::from_fn(ng, |r, _| side(r, qp.global[r].lo));
        let ghi = DVector::from_fn(ng, |r, _| side(r, qp.global[r].hi));
        // an equality row's y has no sides
        let glo = glo.map(|v| if v.is_nan() { f64::NEG_INFINITY } else { v });
        let ghi = ghi.map(|v| if v.is_nan() { f64::INFINITY } else { v });
        let gb = Bounds::new(glo, ghi, &y);
        Self {
            x,
            mu: DVector::zeros(ng),
            y,
            b,
            gb,
        }
    }

    /// Total complementarity and the number of finite sides.
    fn complementarity(&self) -> (f64, usize) {
        let c = self.b.iter().map(|b| b.complementarity()).sum::<f64>() + self.gb.complementarity();
        let m = self.b.iter().map(|b| b.sides()).sum::<usize>() + self.gb.sides();
        (c, m)
    }

    /// The KKT residuals.
    fn residuals(&self, qp: &StageQp) -> Residuals {
        let n = qp.stages.len();
        let z = &self.x.z;
        let mut d = Vec::with_capacity(n);
        let mut dynamics = Vec::with_capacity(n - 1);
        let mut eq = Vec::with_capacity(n);
        let mut b = Vec::with_capacity(n);
        let mut dual_terms = 0.0f64;
        for (k, st) in qp.stages.iter().enumerate() {
            let hz = &st.h * &z[k];
            let en = st.eq.tr_mul(&self.x.nu[k]);
            let dz = st.ineq.tr_mul(&self.b[k].multiplier());
            dual_terms = dual_terms.max(inf(&hz)).max(inf(&en)).max(inf(&dz));
            let mut r = hz + &st.q + en + dz;
            if k + 1 < n {
                let ap = st.dynamics.tr_mul(&self.x.pi[k]);
                dual_terms = dual_terms.max(inf(&ap)).max(inf(&self.x.pi[k]));
                r += ap;
                let next = &st.dynamics * &z[k] + &st.dynamics_c;
                dynamics.push(next - z[k + 1].rows(0, qp.stages[k + 1].ns));
            }
            if k > 0 {
                let mut s = r.rows_mut(0, st.ns);
                s -= &self.x.pi[k - 1];
            }
            d.push(r);
            eq.push(&st.eq * &z[k] - &st.eq_rhs);
            b.push(self.b[k].residuals(&(&st.ineq * &z[k])));
        }
        let ng = qp.global.len();
        for (r, row) in qp.global.iter().enumerate() {
            for (k, a) in &row.terms {
                d[*k].axpy(self.mu[r], a, 1.0);
                dual_terms = dual_terms.max(self.mu[r].abs() * inf(a));
            }
        }
        let gm = self.gb.multiplier();
        let y = DVector::from_fn(ng, |r, _| {
            if is_eq(qp, r) {
                0.0
            } else {
                gm[r] - self.mu[r]
            }
        });
        let g = DVector::from_fn(ng, |r, _| qp.global[r].value(z) - self.y[r]);
        let gb = self.gb.residuals(&self.y);
        Residuals {
            d,
            y,
            dynamics,
            eq,
            g,
            b,
            gb,
            dual_terms,
        }
    }
}

impl Residuals {
    fn primal(&self) -> f64 {
        let bl = self
            .b
            .iter()
            .map(|(l, u)| inf(l).max(inf(u)))
            .fold(0.0, f64::max);
        inf_all(&self.dynamics)
            .max(inf_all(&self.eq))
            .max(inf(&self.g))
            .max(bl)
            .max(inf(&self.gb.0))
            .max(inf(&self.gb.1))
    }

    fn dual(&self) -> f64 {
        inf_all(&self.d).max(inf(&self.y))
    }
}

/// The data's sizes `(primal, dual)` the residuals are measured against
/// (the dual also against the largest term of the stationarity residual).
fn data_scale(qp: &StageQp) -> (f64, f64) {
    let mut p = 0.0f64;
    let mut d = 0.0f64;
    for st in &qp.stages {
        p = p
            .max(inf(&st.dynamics_c))
            .max(inf(&st.eq_rhs))
            .max(finite_inf(&st.lo))
            .max(finite_inf(&st.hi));
        d = d.max(inf(&st.q));
    }
    for g in &qp.global {
        for v in [g.lo, g.hi] {
            if v.is_finite() {
                p = p.max(v.abs());
            }
        }
    }
    (1.0 + p, 1.0 + d)
}

/// The objective `sum 1/2 z'Hz + q'z`.
fn objective(qp: &StageQp, z: &[DVector<f64>]) -> f64 {
    qp.stages
        .iter()
        .zip(z)
        .map(|(st, zk)| 0.5 * zk.dot(&(&st.h * zk)) + st.q.dot(zk))
        .sum()
}

/// The Schur complement of the global rows of one iteration's Newton
/// systems (the Riccati factorisation itself is in the [`Factor`]).
struct Newton {
    /// `1 / Sigma_y` of the global rows (0 for equalities).
    dy: DVector<f64>,
    /// LU of `G K^-1 G' + diag(dy)`.
    schur: Option<nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>>,
}

/// The nonzeros `(column, value)` of each inequality row of each stage,
/// found once per QP (the rows do not change between iterations).
type RowNonzeros = Vec<Vec<Vec<(usize, f64)>>>;

/// The nonzeros of every stage's inequality rows.
fn row_nonzeros(qp: &StageQp) -> RowNonzeros {
    qp.stages
        .iter()
        .map(|st| {
            let d = &st.ineq;
            (0..d.nrows())
                .map(|i| {
                    (0..d.ncols())
                        .map(|j| (j, d[(i, j)]))
                        .filter(|&(_, v)| v != 0.0)
                        .collect()
                })
                .collect()
        })
        .collect()
}

/// `h += D' diag(sigma) D` (`h` n x n, column-major), row by row over
/// each row's nonzeros `rows`.
fn add_rows_outer(hv: &mut [f64], n: usize, rows: &[Vec<(usize, f64)>], sigma: &DVector<f64>) {
    for (nz, &si) in rows.iter().zip(sigma.iter()) {
        for &(a, va) in nz {
            let col = &mut hv[a * n..(a + 1) * n];
            let sa = si * va;
            for &(b, vb) in nz {
                col[b] += sa * vb;
            }
        }
    }
}

/// Factor the Newton system at the iterate into `factor`: the Hessians
/// `H_k + D_k' Sigma_k D_k` written straight into its blocks.
fn newton(
    qp: &StageQp,
    nz: &RowNonzeros,
    it: &Iterate,
    factor: &mut Factor,
) -> Result<Newton, String> {
    factor.factor(qp, |k, m| {
        let st = &qp.stages[k];
        m.copy_from_slice(st.h.as_slice());
        add_rows_outer(m, st.n(), &nz[k], &it.b[k].sigma());
    })?;
    let ng = qp.global.len();
    let sy = it.gb.sigma();
    let dy = DVector::from_fn(ng, |r, _| if is_eq(qp, r) { 0.0 } else { 1.0 / sy[r] });
    let schur = if ng > 0 {
        let s = factor.schur(qp) + DMatrix::from_diagonal(&dy);
        let lu = s.lu();
        if !lu.is_invertible() {
            return Err("singular Schur complement of the global rows".into());
        }
        Some(lu)
    } else {
        None
    };
    Ok(Newton { dy, schur })
}

/// The Newton direction for complementarity residuals `rc` (per stage) and
/// `rcg` (global slacks).
fn direction(
    qp: &StageQp,
    it: &Iterate,
    res: &Residuals,
    factor: &mut Factor,
    nw: &Newton,
    rc: &[Compl],
    rcg: &Compl,
) -> Direction {
    let q: Vec<DVector<f64>> = (0..qp.stages.len())
        .map(|k| {
            let w = it.b[k].gradient_term(&res.b[k], &rc[k]);
            let mut v = res.d[k].clone();
            v.gemv_tr(1.0, &qp.stages[k].ineq, &w, 1.0);
            v
        })
        .collect();
    let rhs = KktRhs {
        q: &q,
        c: &res.dynamics,
    };
    let mut x = KktSolution::zeros(qp);
    factor.solve(qp, &rhs, &mut x);
    let ng = qp.global.len();
    let wy = it.gb.gradient_term(&res.gb, rcg);
    let mut dmu = DVector::zeros(ng);
    if let Some(lu) = &nw.schur {
        let r = DVector::from_fn(ng, |r, _| {
            qp.global[r].value(&x.z) + res.g[r] + nw.dy[r] * (res.y[r] + wy[r])
        });
        dmu = lu.solve(&r).expect("factorised as invertible");
        // again with the global rows' part G' dmu of the gradient
        let mut q = q;
        for (r, row) in qp.global.iter().enumerate() {
            for (k, a) in &row.terms {
                q[*k].axpy(dmu[r], a, 1.0);
            }
        }
        let rhs = KktRhs {
            q: &q,
            c: &res.dynamics,
        };
        factor.solve(qp, &rhs, &mut x);
    }
    let dy = DVector::from_fn(ng, |r, _| nw.dy[r] * (dmu[r] - res.y[r] - wy[r]));
    let b = (0..qp.stages.len())
        .map(|k| it.b[k].step(&(&qp.stages[k].ineq * &x.z[k]), &res.b[k], &rc[k]))
        .collect();
    let gb = it.gb.step(&dy, &res.gb, rcg);
    Direction {
        x,
        mu: dmu,
        y: dy,
        b,
        gb,
    }
}

/// `(a, b) + (c, d)` of two pairs of vectors.
fn add_pair(
    a: &(DVector<f64>, DVector<f64>),
    b: &(DVector<f64>, DVector<f64>),
) -> (DVector<f64>, DVector<f64>) {
    (&a.0 + &b.0, &a.1 + &b.1)
}

/// What a direction `dir` leaves of its Newton system `J dir = -res` (the
/// complementarity rows `z dt + t dz = -rc`): `res + J dir` and `rc + z dt
/// + t dz`, computed on the unreduced system (the rows' slacks and duals
/// apart, with the true Hessians and rows instead of the factorised
/// `H + D' Sigma D`).
fn newton_residuals(
    qp: &StageQp,
    it: &Iterate,
    (res, rc, rcg): (&Residuals, &[Compl], &Compl),
    dir: &Direction,
) -> (Residuals, Vec<Compl>, Compl) {
    let n = qp.stages.len();
    let dz = &dir.x.z;
    let (mut d, mut dynamics, mut b, mut c) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (k, st) in qp.stages.iter().enumerate() {
        let step = &dir.b[k];
        let mut r = &res.d[k] + &st.h * &dz[k];
        r.gemv_tr(1.0, &st.ineq, &(&step.zu - &step.zl), 1.0);
        if k + 1 < n {
            r.gemv_tr(1.0, &st.dynamics, &dir.x.pi[k], 1.0);
            let next = &res.dynamics[k] + &st.dynamics * &dz[k];
            dynamics.push(next - dz[k + 1].rows(0, qp.stages[k + 1].ns));
        }
        if k > 0 {
            let mut s = r.rows_mut(0, st.ns);
            s -= &dir.x.pi[k - 1];
        }
        d.push(r);
        let (bp, bc) = it.b[k].linear_parts(&(&st.ineq * &dz[k]), step);
        b.push(add_pair(&res.b[k], &bp));
        c.push(add_pair(&rc[k], &bc));
    }
    for (r, row) in qp.global.iter().enumerate() {
        for (k, a) in &row.terms {
            d[*k].axpy(dir.mu[r], a, 1.0);
        }
    }
    let ng = qp.global.len();
    let dgm = &dir.gb.zu - &dir.gb.zl;
    let y = DVector::from_fn(ng, |r, _| {
        if is_eq(qp, r) {
            0.0
        } else {
            res.y[r] + dgm[r] - dir.mu[r]
        }
    });
    let g = DVector::from_fn(ng, |r, _| res.g[r] + qp.global[r].value(dz) - dir.y[r]);
    let (gp, gc) = it.gb.linear_parts(&dir.y, &dir.gb);
    let out = Residuals {
        d,
        y,
        dynamics,
        eq: res.eq.clone(),
        g,
        b,
        gb: add_pair(&res.gb, &gp),
        dual_terms: res.dual_terms,
    };
    (out, c, add_pair(rcg, &gc))
}

/// The Newton direction of [`direction`], refined by at most
/// [`REFINEMENT_STEPS`] steps of iterative refinement on the unreduced
/// system ([`newton_residuals`]) while what it leaves of its Newton
/// system exceeds [`REFINEMENT_FRACTION`] of the termination tolerances
/// `tol` (primal, dual): near the solution `Sigma` of the active rows
/// reaches 1e20 and more, and the factorised system's round-off would
/// otherwise hold the dual residual at up to 1e-8 of the multipliers'
/// size, above the tolerance (measured on the kick design's and B1's
/// last QPs: docs/optimiser.md).
fn refined_direction(
    qp: &StageQp,
    it: &Iterate,
    (res, tol): (&Residuals, (f64, f64)),
    factor: &mut Factor,
    nw: &Newton,
    (rc, rcg): (&[Compl], &Compl),
) -> Direction {
    let mut dir = direction(qp, it, res, factor, nw, rc, rcg);
    if res.primal() > REFINEMENT_FROM * tol.0 || res.dual() > REFINEMENT_FROM * tol.1 {
        // far from the tolerances the direction's round-off is far below
        // the residuals it reduces
        return dir;
    }
    for _ in 0..REFINEMENT_STEPS {
        let (r, c, cg) = newton_residuals(qp, it, (res, rc, rcg), &dir);
        if r.primal() <= REFINEMENT_FRACTION * tol.0 && r.dual() <= REFINEMENT_FRACTION * tol.1 {
            break;
        }
        let corr = direction(qp, it, &r, factor, nw, &c, &cg);
        dir.add(&corr);
    }
    dir
}

impl Direction {
    /// `self += o`.
    fn add(&mut self, o: &Direction) {
        self.x.axpy(1.0, &o.x);
        self.mu += &o.mu;
        self.y += &o.y;
        for (s, t) in self.b.iter_mut().zip(&o.b) {
            s.add(t);
        }
        self.gb.add(&o.gb);
    }

    fn max_step(&self, it: &Iterate) -> f64 {
        it.b.iter()
            .zip(&self.b)
            .map(|(b, s)| b.max_step(s))
            .fold(it.gb.max_step(&self.gb), f64::min)
    }

    fn complementarity_after(&self, it: &Iterate, a: f64) -> f64 {
        it.b.iter()
            .zip(&self.b)
            .map(|(b, s)| b.complementarity_after(s, a))
            .sum::<f64>()
            + it.gb.complementarity_after(&self.gb, a)
    }
}

impl Iterate {
    fn update(&mut self, d: &Direction, a: f64) {
        self.x.axpy(a, &d.x);
        self.mu.axpy(a, &d.mu, 1.0);
        self.y.axpy(a, &d.y, 1.0);
        for (b, s) in self.b.iter_mut().zip(&d.b) {
            b.update(s, a);
        }
        self.gb.update(&d.gb, a);
    }

    fn solution(self, iterations: u32) -> IpmSolution {
        IpmSolution {
            ineq: self.b.iter().map(|b| b.multiplier()).collect(),
            global: self.mu.iter().copied().collect(),
            z: self.x.z,
            nu: self.x.nu,
            pi: self.x.pi,
            iterations,
        }
    }
}

/// One predictor-corrector step; the corrector's direction refined
/// against the termination tolerances `tol` (primal, dual), the
/// predictor's (which only sets the centring) not.
fn iterate(
    qp: &StageQp,
    nz: &RowNonzeros,
    factor: &mut Factor,
    it: &mut Iterate,
    (res, tol): (&Residuals, (f64, f64)),
) -> Result<(), String> {
    let nw = newton(qp, nz, it, factor)?;
    let (comp, m) = it.complementarity();
    let rc: Vec<Compl> = it.b.iter().map(|b| b.affine_compl()).collect();
    let rcg = it.gb.affine_compl();
    let aff = direction(qp, it, res, factor, &nw, &rc, &rcg);
    if m == 0 {
        it.update(&aff, 1.0);
        return Ok(());
    }
    let mu = comp / m as f64;
    let a_aff = aff.max_step(it);
    let mu_aff = aff.complementarity_after(it, a_aff) / m as f64;
    let sigma_mu = (mu_aff / mu).powi(3) * mu;
    let rc: Vec<Compl> =
        it.b.iter()
            .zip(&aff.b)
            .map(|(b, s)| b.corrector_compl(s, sigma_mu))
            .collect();
    let rcg = it.gb.corrector_compl(&aff.gb, sigma_mu);
    let dir = refined_direction(qp, it, (res, tol), factor, &nw, (&rc, &rcg));
    let a = (TO_BOUNDARY * dir.max_step(it)).min(1.0);
    it.update(&dir, a);
    Ok(())
}

/// Solve the QP: its stage equalities eliminated ([`reduce`]), the
/// interior point on the reduced QP, the solution expanded.
pub fn solve(qp: &StageQp, s: &IpmSettings) -> Result<IpmSolution, String> {
    let (reduced, red) = reduce::reduce(qp)?;
    let sol = solve_reduced(&reduced, s)?;
    Ok(red.expand(qp, sol))
}

/// The interior point on a QP whose stages have no equalities (as
/// [`reduce::reduce`] leaves them).
pub fn solve_reduced(qp: &StageQp, s: &IpmSettings) -> Result<IpmSolution, String> {
    let (ps, ds) = data_scale(qp);
    let nz = row_nonzeros(qp);
    let mut factor = Factor::new(qp)?;
    let mut it = Iterate::start(qp);
    for k in 0..=s.max_iterations {
        let res = it.residuals(qp);
        let (comp, _) = it.complementarity();
        let obj = objective(qp, &it.x.z).abs().max(1.0);
        let ds = ds.max(res.dual_terms);
        if res.primal() <= s.tol_feas * ps
            && res.dual() <= s.tol_feas * ds
            && comp <= s.tol_gap * obj
        {
            return Ok(it.solution(k));
        }
        if k == s.max_iterations {
            break;
        }
        let tol = (s.tol_feas * ps, s.tol_feas * ds);
        iterate(qp, &nz, &mut factor, &mut it, (&res, tol))?;
    }
    Err(format!(
        "structured QP: iteration limit {} reached",
        s.max_iterations
    ))
}
