//! The QP subproblem on Clarabel, built once with a fixed sparsity pattern
//! and updated in place (presolve off) at every SQP iteration.
//!
//! For `l <= c(x) + J d <= u` the QP rows are, in order:
//! equalities `J d = l - c` (zero cone), then `J d <= u - c` and
//! `-J d <= c - l` for the finite one-sided bounds (nonnegative cone).
//! An elastic variant relaxes every nonlinear row with slacks `>= 0`
//! penalised by `rho sum s` (`p - n` on an equality, one slack on each
//! finite side of an inequality): with bounds that admit a point, it is
//! always feasible.
//! A relaxed QP ([`QpSubproblem::relaxed`], the SQP's plain QP) leaves out
//! the linear inequality rows that are far from both bounds, and puts back
//! any that a step reaches: a smaller KKT system, the same solution.
//! Measurements behind the tolerances and Clarabel settings: docs/tuning.md.

use super::nlp::Nlp;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

/// Where a QP constraint row comes from.
#[derive(Debug, Clone, Copy)]
enum RowKind {
    /// NLP equality row.
    Eq(usize),
    /// NLP upper bound.
    Upper(usize),
    /// NLP lower bound.
    Lower(usize),
}

/// Outcome of one QP solve.
#[derive(Debug, Clone, PartialEq)]
pub enum QpOutcome {
    /// Solved: the step and the NLP multipliers (`L = f + lambda^T c`).
    Solved {
        /// Step.
        d: Vec<f64>,
        /// Multiplier estimates, one per NLP row.
        lambda: Vec<f64>,
        /// Interior-point iterations.
        iterations: u32,
        /// Sum of elastic slacks (0 for the plain QP).
        elastic_slack: f64,
    },
    /// Linearisation infeasible.
    Infeasible,
    /// Clarabel failed (numerical error, iteration limit).
    Failed(String),
}

/// A Clarabel solver for the SQP subproblem with a fixed pattern.
pub struct QpSubproblem {
    /// Built at the first solve from real data (equilibration uses it).
    solver: Option<DefaultSolver<f64>>,
    a_pattern: CscMatrix<f64>,
    p_pattern: CscMatrix<f64>,
    cones: Vec<SupportedConeT<f64>>,
    n: usize,
    rows: Vec<RowKind>,
    /// For each nonzero of A: (index into the NLP Jacobian values, sign), or
    /// an elastic slack entry (usize::MAX).
    a_src: Vec<(usize, f64)>,
    p_src: Vec<usize>,
    hess_pattern: Vec<(usize, usize)>,
    /// Elastic: slack pairs per nonlinear equality row.
    elastic_rows: Vec<usize>,
    elastic_rho: f64,
    a_vals: Vec<f64>,
    p_vals: Vec<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    /// Clarabel's duality-gap tolerance (absolute and relative) for the
    /// next solve.
    gap_tol: f64,
    /// The gap tolerance the solver's settings hold.
    applied_gap_tol: f64,
    /// Reference settings ([`Self::set_reference_accuracy`]): the
    /// feasibility tolerance, iterative refinement on.
    reference: Option<f64>,
    /// Which NLP inequality rows the QP holds (all but the relaxed ones).
    keep: Vec<bool>,
    /// Relaxed rows: `(NLP row, [(Jacobian entry, column)])`.
    relaxed: RelaxedRows,
}

/// Margin, as a fraction of a two-sided row's range `u - l`, that a linear
/// inequality row must keep from both bounds to be left out of the QP.
pub const RELAX_MARGIN: f64 = 0.25;

/// The tight duality-gap tolerance of a QP (absolute and relative), the
/// default of [`qp_settings`].
pub const GAP_TOL_TIGHT: f64 = 1e-10;

/// Clarabel's gap and feasibility tolerances as the reference another
/// solver's QP solutions are compared with
/// ([`QpSubproblem::set_reference_accuracy`]; its step moves by 1e-7 to
/// 2e-6 between 1e-14 and 1e-15 on the collocation QPs, and by up to 1e-5
/// between 1e-12 and 1e-14).
pub const REFERENCE_TOL: f64 = 1e-14;

/// The duality-gap tolerance the SQP asks for near feasibility, until a
/// line search fails.
pub const GAP_TOL_DEFAULT: f64 = 1e-8;

/// The duality-gap tolerance far from feasibility (constraint violation
/// above [`super::FAR_VIOLATION`]).
pub const GAP_TOL_FAR: f64 = 1e-4;

/// Clarabel's feasibility tolerance (`tol_feas`) of every QP.
pub const FEASIBILITY_TOL: f64 = 1e-10;

/// Clarabel's iteration limit of one QP.
pub const QP_MAX_ITERATIONS: u32 = 100;

/// Clarabel settings for SQP subproblems.
pub fn qp_settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        // faer rather than Clarabel's default qdldl (docs/tuning.md)
        .direct_solve_method("faer".to_string())
        .tol_gap_abs(GAP_TOL_TIGHT)
        .tol_gap_rel(GAP_TOL_TIGHT)
        // tight also far from feasibility (docs/tuning.md)
        .tol_feas(FEASIBILITY_TOL)
        .max_iter(QP_MAX_ITERATIONS)
        .max_threads(1)
        // off: it doubled the QP time (docs/tuning.md)
        .iterative_refinement_enable(false)
        .build()
        .expect("valid Clarabel settings")
}

/// Whether `v` keeps [`RELAX_MARGIN`] of the finite range `[l, u]` from
/// both bounds.
fn clear_of_bounds(v: f64, l: f64, u: f64) -> bool {
    let m = RELAX_MARGIN * (u - l);
    l.is_finite() && u.is_finite() && l < u && v >= l + m && v <= u - m
}

/// Build a CSC matrix from triplets `(row, col, source)`; returns the
/// matrix (values zero) and the source of each stored entry.
fn csc_from<T: Copy>(
    m: usize,
    n: usize,
    mut trip: Vec<(usize, usize, T)>,
) -> (CscMatrix<f64>, Vec<T>) {
    trip.sort_by_key(|&(r, c, _)| (c, r));
    let mut colptr = vec![0usize; n + 1];
    let mut rowval = Vec::with_capacity(trip.len());
    let mut src = Vec::with_capacity(trip.len());
    for &(r, c, s) in &trip {
        colptr[c + 1] += 1;
        rowval.push(r);
        src.push(s);
    }
    for c in 0..n {
        colptr[c + 1] += colptr[c];
    }
    let nnz = rowval.len();
    (CscMatrix::new(m, n, colptr, rowval, vec![0.0; nnz]), src)
}

/// The inequality rows left out of a relaxed QP, each with its Jacobian
/// entries `(index in the value array, column)`.
type RelaxedRows = Vec<(usize, Vec<(usize, usize)>)>;

/// The inequality rows `keep` leaves out, with their Jacobian entries.
fn relaxed_rows(nlp: &dyn Nlp, keep: &[bool]) -> RelaxedRows {
    let (l, u) = nlp.constraint_bounds();
    let mut relaxed: RelaxedRows = Vec::new();
    let mut relaxed_of = vec![usize::MAX; l.len()];
    for i in 0..l.len() {
        if !keep[i] && l[i] != u[i] {
            relaxed_of[i] = relaxed.len();
            relaxed.push((i, Vec::new()));
        }
    }
    for (k, &(r, c)) in nlp.jacobian_pattern().iter().enumerate() {
        if relaxed_of[r] != usize::MAX {
            relaxed[relaxed_of[r]].1.push((k, c));
        }
    }
    relaxed
}

/// The QP's rows in cone order: every equality row first (their count is
/// returned), then each kept inequality's finite upper and lower sides; and
/// the nonlinear equality rows that get elastic slacks in an elastic QP.
fn qp_rows(nlp: &dyn Nlp, keep: &[bool], elastic: bool) -> (Vec<RowKind>, usize, Vec<usize>) {
    let (l, u) = nlp.constraint_bounds();
    let mut rows = Vec::new();
    let mut elastic_rows = Vec::new();
    for i in 0..l.len() {
        if l[i] == u[i] {
            rows.push(RowKind::Eq(i));
            if elastic && !nlp.is_linear_row(i) {
                elastic_rows.push(i);
            }
        }
    }
    let n_eq = rows.len();
    for i in 0..l.len() {
        if l[i] != u[i] && keep[i] {
            if u[i].is_finite() {
                rows.push(RowKind::Upper(i));
            }
            if l[i].is_finite() {
                rows.push(RowKind::Lower(i));
            }
        }
    }
    (rows, n_eq, elastic_rows)
}

/// The QP rows `(QP row, sign)` of each NLP row.
fn nlp_to_qp_rows(nlp: &dyn Nlp, rows: &[RowKind]) -> Vec<Vec<(usize, f64)>> {
    let mut qp_rows_of: Vec<Vec<(usize, f64)>> = vec![Vec::new(); nlp.constraint_bounds().0.len()];
    for (qr, kind) in rows.iter().enumerate() {
        match *kind {
            RowKind::Eq(i) | RowKind::Upper(i) => qp_rows_of[i].push((qr, 1.0)),
            RowKind::Lower(i) => qp_rows_of[i].push((qr, -1.0)),
        }
    }
    qp_rows_of
}

/// The elastic slack columns `(QP row, coefficient)`: an equality row of
/// `elastic_rows` gets `p - n`, and (with `elastic`) a one-sided row of a
/// nonlinear inequality one slack that relaxes it (`J d - s <= rhs`).
fn slack_columns(
    nlp: &dyn Nlp,
    rows: &[RowKind],
    qp_rows_of: &[Vec<(usize, f64)>],
    elastic_rows: &[usize],
    elastic: bool,
) -> Vec<(usize, f64)> {
    let mut slack_cols: Vec<(usize, f64)> = Vec::new();
    for &i in elastic_rows {
        let qr = qp_rows_of[i][0].0;
        slack_cols.push((qr, 1.0));
        slack_cols.push((qr, -1.0));
    }
    if elastic {
        for (qr, kind) in rows.iter().enumerate() {
            if let RowKind::Upper(i) | RowKind::Lower(i) = *kind {
                if !nlp.is_linear_row(i) {
                    slack_cols.push((qr, -1.0));
                }
            }
        }
    }
    slack_cols
}

/// The pattern of `A` (`n_rows` QP rows, then one cone row `-s <= 0` per
/// slack) and the source of each entry: `(Jacobian entry, sign)`, or
/// `(usize::MAX, coefficient)` for a slack's.
fn constraint_matrix(
    nlp: &dyn Nlp,
    n: usize,
    n_rows: usize,
    qp_rows_of: &[Vec<(usize, f64)>],
    slack_cols: &[(usize, f64)],
) -> (CscMatrix<f64>, Vec<(usize, f64)>) {
    let n_slack = slack_cols.len();
    let mut trip: Vec<(usize, usize, (usize, f64))> = Vec::new();
    for (k, &(r, c)) in nlp.jacobian_pattern().iter().enumerate() {
        for &(qr, s) in &qp_rows_of[r] {
            trip.push((qr, c, (k, s)));
        }
    }
    // elastic slacks s >= 0 as extra cone rows -s <= 0
    for (e, &(qr, coef)) in slack_cols.iter().enumerate() {
        trip.push((qr, n + e, (usize::MAX, coef)));
        trip.push((n_rows + e, n + e, (usize::MAX, -1.0)));
    }
    csc_from(n_rows + n_slack, n + n_slack, trip)
}

/// The pattern of `P` (the Hessian pattern and a diagonal entry per slack)
/// and the source of each entry: the Hessian value index, or `usize::MAX`.
fn hessian_matrix(
    hess_pattern: &[(usize, usize)],
    n: usize,
    n_slack: usize,
) -> (CscMatrix<f64>, Vec<usize>) {
    let mut ptrip: Vec<(usize, usize, usize)> = Vec::new();
    for (k, &(r, c)) in hess_pattern.iter().enumerate() {
        ptrip.push((r, c, k));
    }
    for s in 0..n_slack {
        ptrip.push((n + s, n + s, usize::MAX));
    }
    csc_from(n + n_slack, n + n_slack, ptrip)
}

impl QpSubproblem {
    /// Set up the pattern from the NLP (values filled at the first `solve`).
    /// With `elastic`, every nonlinear equality row gets slacks `p - n`.
    /// `hess_pattern` is the upper-triangular pattern of the Hessian values
    /// later passed to [`Self::solve`] (the NLP's, or an augmented one).
    pub fn new(
        nlp: &dyn Nlp,
        hess_pattern: &[(usize, usize)],
        elastic: bool,
        elastic_rho: f64,
    ) -> Result<Self, String> {
        let keep = vec![true; nlp.constraint_bounds().0.len()];
        Self::build(nlp, hess_pattern, elastic, elastic_rho, keep)
    }

    /// The plain QP without the linear two-sided inequality rows whose
    /// values `c` keep [`RELAX_MARGIN`] of their range from both bounds (on
    /// B1: the torque bounds and the hip's limits). A relaxed QP's solution
    /// that satisfies the left-out rows solves the full QP (it is convex);
    /// [`Self::solve`] checks that, and when a row is broken puts it back
    /// (with every left-out row its step brings near a bound) and solves
    /// again, so the result is always the full QP's.
    pub fn relaxed(
        nlp: &dyn Nlp,
        hess_pattern: &[(usize, usize)],
        c: &[f64],
    ) -> Result<Self, String> {
        let (l, u) = nlp.constraint_bounds();
        let keep = (0..l.len())
            .map(|i| !(nlp.is_linear_row(i) && clear_of_bounds(c[i], l[i], u[i])))
            .collect();
        Self::build(nlp, hess_pattern, false, 0.0, keep)
    }

    fn build(
        nlp: &dyn Nlp,
        hess_pattern: &[(usize, usize)],
        elastic: bool,
        elastic_rho: f64,
        keep: Vec<bool>,
    ) -> Result<Self, String> {
        let n = nlp.num_vars();
        let relaxed = relaxed_rows(nlp, &keep);
        let (rows, n_eq, elastic_rows) = qp_rows(nlp, &keep, elastic);
        let qp_rows_of = nlp_to_qp_rows(nlp, &rows);
        let slack_cols = slack_columns(nlp, &rows, &qp_rows_of, &elastic_rows, elastic);
        let n_slack = slack_cols.len();
        let nv = n + n_slack;
        let m = rows.len() + n_slack;
        let (a, a_src) = constraint_matrix(nlp, n, rows.len(), &qp_rows_of, &slack_cols);
        let (p, p_src) = hessian_matrix(hess_pattern, n, n_slack);
        let cones = vec![
            SupportedConeT::ZeroConeT(n_eq),
            SupportedConeT::NonnegativeConeT(m - n_eq),
        ];
        let q = vec![0.0; nv];
        let b = vec![0.0; m];
        Ok(Self {
            solver: None,
            a_pattern: a,
            p_pattern: p,
            cones,
            n,
            rows,
            a_vals: vec![0.0; a_src.len()],
            p_vals: vec![0.0; p_src.len()],
            a_src,
            p_src,
            hess_pattern: hess_pattern.to_vec(),
            elastic_rows,
            elastic_rho,
            q,
            b,
            gap_tol: GAP_TOL_TIGHT,
            applied_gap_tol: GAP_TOL_TIGHT,
            reference: None,
            keep,
            relaxed,
        })
    }

    /// Solve `min 1/2 d'Hd + g'd` s.t. the linearised constraints at `c`
    /// with Jacobian values `jac` and Hessian values `hess` (in the
    /// pattern given to [`Self::new`]).
    /// `reg` is added to the Hessian diagonal (proximal regularisation).
    /// For a [`Self::relaxed`] QP the result is the full QP's: rows its
    /// step breaks are put back and the QP solved again.
    pub fn solve(
        &mut self,
        nlp: &dyn Nlp,
        g: &[f64],
        c: &[f64],
        jac: &[f64],
        hess: &[f64],
        reg: f64,
    ) -> QpOutcome {
        let mut spent = 0;
        loop {
            let out = self.solve_held_rows(nlp, g, c, jac, hess, reg);
            if self.relaxed.is_empty() {
                return out;
            }
            let (l, u) = nlp.constraint_bounds();
            let mut broken = false;
            let mut back = Vec::new();
            match &out {
                QpOutcome::Solved { d, iterations, .. } => {
                    spent += *iterations;
                    for (i, entries) in &self.relaxed {
                        let v =
                            c[*i] + entries.iter().map(|&(k, col)| jac[k] * d[col]).sum::<f64>();
                        broken |= v < l[*i] || v > u[*i];
                        if !clear_of_bounds(v, l[*i], u[*i]) {
                            back.push(*i);
                        }
                    }
                }
                // a relaxation's infeasibility is the full QP's
                QpOutcome::Infeasible => return out,
                QpOutcome::Failed(_) => {
                    broken = true;
                    back = self.relaxed.iter().map(|r| r.0).collect();
                }
            }
            if !broken {
                if let QpOutcome::Solved {
                    d,
                    lambda,
                    elastic_slack,
                    ..
                } = out
                {
                    return QpOutcome::Solved {
                        d,
                        lambda,
                        iterations: spent,
                        elastic_slack,
                    };
                }
                return out;
            }
            let mut keep = std::mem::take(&mut self.keep);
            for i in back {
                keep[i] = true;
            }
            let gap_tol = self.gap_tol;
            match Self::build(nlp, &self.hess_pattern, false, 0.0, keep) {
                Ok(q) => *self = q,
                Err(e) => return QpOutcome::Failed(e),
            }
            self.gap_tol = gap_tol;
        }
    }

    /// One Clarabel solve of the rows held.
    fn solve_held_rows(
        &mut self,
        nlp: &dyn Nlp,
        g: &[f64],
        c: &[f64],
        jac: &[f64],
        hess: &[f64],
        reg: f64,
    ) -> QpOutcome {
        self.fill_values(nlp, g, c, jac, hess, reg);
        if let Err(msg) = self.load_solver() {
            return QpOutcome::Failed(msg);
        }
        let solver = self.solver.as_mut().expect("solver built above");
        solver.solve();
        let m = nlp.constraint_bounds().0.len();
        self.outcome(m)
    }

    /// The QP's data (`A`, `P`, `q`, `b`) at the point.
    fn fill_values(
        &mut self,
        nlp: &dyn Nlp,
        g: &[f64],
        c: &[f64],
        jac: &[f64],
        hess: &[f64],
        reg: f64,
    ) {
        let (l, u) = nlp.constraint_bounds();
        let hp = &self.hess_pattern;
        for (k, &(s, sign)) in self.a_src.iter().enumerate() {
            self.a_vals[k] = if s == usize::MAX { sign } else { sign * jac[s] };
        }
        for (k, &s) in self.p_src.iter().enumerate() {
            self.p_vals[k] = if s == usize::MAX {
                reg
            } else {
                let (r, cc) = hp[s];
                hess[s] + if r == cc { reg } else { 0.0 }
            };
        }
        self.q[..self.n].copy_from_slice(g);
        for s in self.n..self.q.len() {
            self.q[s] = self.elastic_rho;
        }
        for (qr, kind) in self.rows.iter().enumerate() {
            self.b[qr] = match *kind {
                RowKind::Eq(i) => l[i] - c[i],
                RowKind::Upper(i) => u[i] - c[i],
                RowKind::Lower(i) => c[i] - l[i],
            };
        }
        for v in self.b[self.rows.len()..].iter_mut() {
            *v = 0.0;
        }
    }

    /// Hand the data and the gap tolerance to Clarabel: updated in place,
    /// or the solver built at the first solve.
    fn load_solver(&mut self) -> Result<(), String> {
        if let Some(solver) = self.solver.as_mut() {
            if self.gap_tol != self.applied_gap_tol {
                let mut st = solver.settings().clone();
                st.tol_gap_abs = self.gap_tol;
                st.tol_gap_rel = self.gap_tol;
                if let Err(e) = solver.update_settings(st) {
                    return Err(format!("Clarabel settings update: {e}"));
                }
                self.applied_gap_tol = self.gap_tol;
            }
            let upd = solver
                .update_P(&self.p_vals)
                .and_then(|_| solver.update_A(&self.a_vals))
                .and_then(|_| solver.update_q(&self.q))
                .and_then(|_| solver.update_b(&self.b));
            if let Err(e) = upd {
                return Err(format!("Clarabel data update: {e}"));
            }
        } else {
            self.a_pattern.nzval.copy_from_slice(&self.a_vals);
            self.p_pattern.nzval.copy_from_slice(&self.p_vals);
            let mut st = qp_settings();
            st.tol_gap_abs = self.gap_tol;
            st.tol_gap_rel = self.gap_tol;
            if let Some(tol) = self.reference {
                st.tol_feas = tol;
                st.iterative_refinement_enable = true;
            }
            self.applied_gap_tol = self.gap_tol;
            match DefaultSolver::new(
                &self.p_pattern,
                &self.q,
                &self.a_pattern,
                &self.b,
                &self.cones,
                st,
            ) {
                Ok(s) => self.solver = Some(s),
                Err(e) => return Err(format!("Clarabel setup: {e}")),
            }
        }
        Ok(())
    }

    /// The outcome of the solve just done, with one multiplier per NLP row
    /// (`m` of them).
    fn outcome(&self, m: usize) -> QpOutcome {
        let sol = &self.solver.as_ref().expect("solved").solution;
        match sol.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                let mut lambda = vec![0.0; m];
                for (qr, kind) in self.rows.iter().enumerate() {
                    match *kind {
                        RowKind::Eq(i) | RowKind::Upper(i) => lambda[i] += sol.z[qr],
                        RowKind::Lower(i) => lambda[i] -= sol.z[qr],
                    }
                }
                let elastic_slack = sol.x[self.n..].iter().map(|v| v.abs()).sum();
                QpOutcome::Solved {
                    d: sol.x[..self.n].to_vec(),
                    lambda,
                    iterations: sol.iterations,
                    elastic_slack,
                }
            }
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                QpOutcome::Infeasible
            }
            s => QpOutcome::Failed(format!("Clarabel status {s:?}")),
        }
    }

    /// Duality-gap tolerance (Clarabel's `tol_gap_abs` and `tol_gap_rel`)
    /// for the following solves; the feasibility tolerance stays tight.
    pub fn set_gap_tolerance(&mut self, tol: f64) {
        self.gap_tol = tol;
    }

    /// Solve the following QPs as a reference for other solvers: gap and
    /// feasibility tolerances `tol`, Clarabel's iterative refinement on
    /// (off in the SQP, where it doubled the QP time).
    pub fn set_reference_accuracy(&mut self, tol: f64) {
        self.reference = Some(tol);
        self.gap_tol = tol;
        self.solver = None;
    }

    /// Number of NLP rows left out of the QP (0 unless [`Self::relaxed`]).
    pub fn relaxed_rows(&self) -> usize {
        self.relaxed.len()
    }

    /// Number of elastic rows (0 for the plain QP).
    pub fn elastic_rows(&self) -> usize {
        self.elastic_rows.len()
    }
}
