//! The stage QP's data and the Riccati recursion that solves its
//! equality-constrained Newton systems.
//!
//! Stage `k` (of `0..=N`) has variables `z_k = (s_k, u_k)`. The system
//! solved is the KKT system of
//!
//! ```text
//! min  sum_k 1/2 z_k' H_k z_k + q_k' z_k
//! s.t. s_{k+1} = [A_k B_k] z_k + c_k            (multiplier pi_k)
//! ```
//!
//! (stage equalities are eliminated before, [`super::reduce`]).
//! Backward, with the cost-to-go `V_{k+1}(s) = 1/2 s' P s + p' s`:
//! `M = H_k + [A B]' P_{k+1} [A B]`, `M_uu = L L'` (Cholesky), `Y = L^-1
//! M_us`; the input minimising `M` is `u = K s + d` with `K = -L^-T Y`,
//! and `P_k = M_ss - Y' Y`. Forward: a free first state minimises `V_0`
//! (Cholesky of `P_0`), then `u_k`, `s_{k+1}` and
//! `pi_k = P_{k+1} s_{k+1} + p_{k+1}`.
//!
//! A [`Factor`] holds every block it needs, allocated once per QP
//! ([`Factor::new`]) and overwritten by each iteration's factorisation
//! and solves; the arithmetic is [`super::dense`]'s.

use super::chol::factor_in_place;
use super::dense::{self, dot};
use nalgebra::{DMatrix, DVector};

/// One stage of a stage-structured QP.
#[derive(Debug, Clone)]
pub struct Stage {
    /// State dimension `n_s`.
    pub ns: usize,
    /// Input dimension `n_u`.
    pub nu: usize,
    /// Hessian over `z = (s, u)` (symmetric).
    pub h: DMatrix<f64>,
    /// Linear term.
    pub q: DVector<f64>,
    /// `[A B]`: the next state's map (no rows at the last stage).
    pub dynamics: DMatrix<f64>,
    /// `c`: the next state's constant.
    pub dynamics_c: DVector<f64>,
    /// `[G F]`: the stage's equality rows.
    pub eq: DMatrix<f64>,
    /// Their right-hand side `e`.
    pub eq_rhs: DVector<f64>,
    /// The stage's inequality rows `D z`.
    pub ineq: DMatrix<f64>,
    /// Lower bounds of `D z` (`-inf`: none).
    pub lo: DVector<f64>,
    /// Upper bounds of `D z` (`+inf`: none).
    pub hi: DVector<f64>,
}

impl Stage {
    /// A stage without terms: `ns` states, `nu` inputs, `ns_next` next states.
    pub fn empty(ns: usize, nu: usize, ns_next: usize) -> Self {
        let n = ns + nu;
        Self {
            ns,
            nu,
            h: DMatrix::zeros(n, n),
            q: DVector::zeros(n),
            dynamics: DMatrix::zeros(ns_next, n),
            dynamics_c: DVector::zeros(ns_next),
            eq: DMatrix::zeros(0, n),
            eq_rhs: DVector::zeros(0),
            ineq: DMatrix::zeros(0, n),
            lo: DVector::zeros(0),
            hi: DVector::zeros(0),
        }
    }

    /// Variables of the stage.
    pub fn n(&self) -> usize {
        self.ns + self.nu
    }
}

/// A row coupling stages that are not neighbours:
/// `lo <= sum_k a_k' z_k <= hi` (an equality when `lo == hi`).
#[derive(Debug, Clone)]
pub struct GlobalRow {
    /// `(stage, a_k)` terms.
    pub terms: Vec<(usize, DVector<f64>)>,
    /// Lower bound (`-inf`: none).
    pub lo: f64,
    /// Upper bound (`+inf`: none).
    pub hi: f64,
}

impl GlobalRow {
    /// `sum_k a_k' z_k`.
    pub fn value(&self, z: &[DVector<f64>]) -> f64 {
        self.terms.iter().map(|(k, a)| a.dot(&z[*k])).sum()
    }
}

/// A stage-structured QP.
#[derive(Debug, Clone)]
pub struct StageQp {
    /// Stages `0..=N`; the last has no dynamics rows.
    pub stages: Vec<Stage>,
    /// Rows coupling stages that are not neighbours.
    pub global: Vec<GlobalRow>,
}

/// One stage's blocks (column-major, packed).
struct StageFactor {
    ns: usize,
    nu: usize,
    /// Next stage's states.
    nn: usize,
    /// `M` (n x n, lower triangle); after the factorisation its `uu` block
    /// holds `L` and its `us` block `Y = L^-1 M_us`.
    m: Vec<f64>,
    /// `K` (nu x ns).
    k: Vec<f64>,
    /// The cost-to-go Hessian `P_k` (ns x ns, full).
    p: Vec<f64>,
    /// `P_{k+1} [A B]` (nn x n).
    pa: Vec<f64>,
    /// A solve's `d` (nu), `p` (ns) and scratch (n, nn).
    d: Vec<f64>,
    pv: Vec<f64>,
    mv: Vec<f64>,
    v: Vec<f64>,
}

impl StageFactor {
    fn new(st: &Stage) -> Self {
        let (ns, nu, nn) = (st.ns, st.nu, st.dynamics.nrows());
        let n = ns + nu;
        Self {
            ns,
            nu,
            nn,
            m: vec![0.0; n * n],
            k: vec![0.0; nu * ns],
            p: vec![0.0; ns * ns],
            pa: vec![0.0; nn * n],
            d: vec![0.0; nu],
            pv: vec![0.0; ns],
            mv: vec![0.0; n],
            v: vec![0.0; nn],
        }
    }

    fn n(&self) -> usize {
        self.ns + self.nu
    }

    /// Factor with `M` as filled and the next stage's `P` (none at the last).
    fn factor(&mut self, ab: &DMatrix<f64>, p_next: Option<&[f64]>) -> Result<(), String> {
        let (ns, nu, nn, n) = (self.ns, self.nu, self.nn, self.n());
        if let Some(p) = p_next {
            let ab = ab.as_slice();
            dense::gemm_nn(p, ab, &mut self.pa, nn, n, nn);
            dense::syrk_tn_lower(1.0, ab, nn, &self.pa, nn, &mut self.m, n, (nn, n));
        }
        let m = &mut self.m;
        if nu > 0 {
            factor_in_place(&mut m[ns + ns * n..], n, nu)
                .map_err(|e| format!("stage input Hessian: {e}"))?;
            let (left, right) = m.split_at_mut(ns * n);
            // Y = L^-1 M_us, in M's us block (columns 0..ns, rows ns..n)
            dense::trsm_lower(&right[ns..], n, nu, &mut left[ns..], n, ns);
            for j in 0..ns {
                self.k[j * nu..(j + 1) * nu].copy_from_slice(&left[ns + j * n..n + j * n]);
            }
            dense::trsm_lower_tr(&right[ns..], n, nu, &mut self.k, nu, ns);
            for v in &mut self.k {
                *v = -*v;
            }
        }
        for j in 0..ns {
            for i in j..ns {
                let y = dot(&m[ns + i * n..n + i * n], &m[ns + j * n..n + j * n]);
                self.p[i + j * ns] = m[i + j * n] - y;
            }
        }
        dense::mirror_lower(&mut self.p, ns, ns);
        Ok(())
    }

    /// `L` (the uu block of `M`, leading dimension n; empty without inputs).
    fn l(&self) -> &[f64] {
        let start = self.ns + self.ns * self.n();
        &self.m[start.min(self.m.len())..]
    }
}

/// The Riccati factorisation of the KKT matrix, and its workspaces.
pub struct Factor {
    stages: Vec<StageFactor>,
    /// Cholesky of `P_0` (lower triangle) when the first stage has a free state.
    p0: Vec<f64>,
    /// The Schur complement's per-stage blocks: `[a_k; [A B]' W_{k+1}]`
    /// (n x ng), `W_k` (ns x ng) of this and the next stage.
    sm: Vec<f64>,
    w: Vec<f64>,
    w_next: Vec<f64>,
}

impl Factor {
    /// The workspaces for `qp`'s stages (which must have no stage equalities).
    pub fn new(qp: &StageQp) -> Result<Self, String> {
        if qp.stages.iter().any(|s| s.eq.nrows() > 0) {
            return Err("the Riccati factorisation needs stages without equalities".into());
        }
        let ns0 = qp.stages[0].ns;
        Ok(Self {
            stages: qp.stages.iter().map(StageFactor::new).collect(),
            p0: vec![0.0; ns0 * ns0],
            sm: Vec::new(),
            w: Vec::new(),
            w_next: Vec::new(),
        })
    }

    /// Factor the KKT matrix whose stage Hessians `fill(k, m)` writes into
    /// `m` (n x n, column-major; the lower triangle is read).
    pub fn factor(
        &mut self,
        qp: &StageQp,
        mut fill: impl FnMut(usize, &mut [f64]),
    ) -> Result<(), String> {
        let n = qp.stages.len();
        for k in (0..n).rev() {
            let (done, rest) = self.stages.split_at_mut(k + 1);
            let sf = &mut done[k];
            fill(k, &mut sf.m);
            sf.factor(&qp.stages[k].dynamics, rest.first().map(|f| &f.p[..]))?;
        }
        let ns0 = qp.stages[0].ns;
        if ns0 > 0 {
            self.p0.copy_from_slice(&self.stages[0].p);
            factor_in_place(&mut self.p0, ns0, ns0)
                .map_err(|e| format!("the first stage's cost-to-go: {e}"))?;
        }
        Ok(())
    }

    /// Solve the KKT system for the right-hand side `rhs` into `sol`
    /// (its `z` and `pi`; shaped as the QP's stages).
    pub fn solve(&mut self, qp: &StageQp, rhs: &KktRhs, sol: &mut KktSolution) {
        self.backward(qp, rhs);
        let ns0 = qp.stages[0].ns;
        let n = qp.stages.len();
        // the first state: P_0 s = -p_0
        {
            let s = &mut sol.z[0].as_mut_slice()[..ns0];
            for (si, pi) in s.iter_mut().zip(&self.stages[0].pv) {
                *si = -pi;
            }
            dense::trsm_lower(&self.p0, ns0, ns0, s, ns0, 1);
            dense::trsm_lower_tr(&self.p0, ns0, ns0, s, ns0, 1);
        }
        for k in 0..n {
            let (zs, znext) = sol.z.split_at_mut(k + 1);
            let z = zs[k].as_mut_slice();
            let sf = &self.stages[k];
            let (s, u) = z.split_at_mut(sf.ns);
            u.copy_from_slice(&sf.d);
            dense::gemv_n(1.0, &sf.k, sf.nu, s, u);
            if k + 1 < n {
                let st = &qp.stages[k];
                let next = &mut znext[0].as_mut_slice()[..sf.nn];
                next.copy_from_slice(rhs.c[k].as_slice());
                dense::gemv_n(1.0, st.dynamics.as_slice(), sf.nn, z, next);
                let nf = &self.stages[k + 1];
                let pi = sol.pi[k].as_mut_slice();
                pi.copy_from_slice(&nf.pv);
                dense::gemv_n(1.0, &nf.p, nf.ns, next, pi);
            }
        }
    }

    /// The backward pass of a right-hand side: each stage's `d` and `p`.
    fn backward(&mut self, qp: &StageQp, rhs: &KktRhs) {
        let n = qp.stages.len();
        for k in (0..n).rev() {
            let (done, rest) = self.stages.split_at_mut(k + 1);
            let sf = &mut done[k];
            let st = &qp.stages[k];
            let (ns, nu) = (sf.ns, sf.nu);
            sf.mv.copy_from_slice(rhs.q[k].as_slice());
            if let Some(nf) = rest.first() {
                sf.v.copy_from_slice(&nf.pv);
                dense::gemv_n(1.0, &nf.p, nf.ns, rhs.c[k].as_slice(), &mut sf.v);
                dense::gemv_t(1.0, st.dynamics.as_slice(), sf.nn, &sf.v, &mut sf.mv);
            }
            // y = L^-1 m_u; d = -L^-T y; p = m_s - Y' y
            let (ms, mu) = sf.mv.split_at_mut(ns);
            let nn = ns + nu;
            let l = &sf.m[(ns + ns * nn).min(sf.m.len())..];
            dense::trsm_lower(l, nn, nu, mu, nu, 1);
            sf.pv.copy_from_slice(ms);
            dense::gemv_t(-1.0, &sf.m[ns..], nn, mu, &mut sf.pv);
            sf.d.copy_from_slice(mu);
            dense::trsm_lower_tr(l, nn, nu, &mut sf.d, nu, 1);
            for v in &mut sf.d {
                *v = -*v;
            }
        }
    }

    /// The Schur complement `S = G K^-1 G'` of the global rows (`G`'s rows
    /// the rows' `a` terms, `K^-1` the Riccati solution map), by one
    /// backward pass with a column per row: the value of
    /// `min 1/2 z'Kz - (G' mu)' z` is `-1/2 mu' S mu`, and its constant term
    /// gathers `-1/2 m_u' M_uu^-1 m_u = -1/2 |L^-1 m_u|^2` at each stage
    /// (`m` the stage's linear term, carried back by
    /// `W_k = m_s - Y' L^-1 m_u`, `m = a_k + [A B]' W_{k+1}`).
    pub fn schur(&mut self, qp: &StageQp) -> DMatrix<f64> {
        let ng = qp.global.len();
        let mut s = DMatrix::zeros(ng, ng);
        for k in (0..qp.stages.len()).rev() {
            let (st, sf) = (&qp.stages[k], &self.stages[k]);
            let (ns, nu, n) = (sf.ns, sf.nu, sf.n());
            self.sm.clear();
            self.sm.resize(n * ng, 0.0);
            for (r, row) in qp.global.iter().enumerate() {
                for (kk, a) in &row.terms {
                    if *kk == k {
                        dense::axpy(1.0, a.as_slice(), &mut self.sm[r * n..(r + 1) * n]);
                    }
                }
            }
            if k + 1 < qp.stages.len() {
                let ab = st.dynamics.as_slice();
                for r in 0..ng {
                    let wr = &self.w_next[r * sf.nn..(r + 1) * sf.nn];
                    dense::gemv_t(1.0, ab, sf.nn, wr, &mut self.sm[r * n..(r + 1) * n]);
                }
            }
            // the uu rows become L^-1 m_u; S += their Gram matrix
            let l = sf.l();
            dense::trsm_lower(l, n, nu, &mut self.sm[ns..], n, ng);
            let smu = &self.sm[ns..];
            dense::syrk_tn_lower(1.0, smu, n, smu, n, s.as_mut_slice(), ng, (nu, ng));
            self.w.clear();
            self.w.resize(ns * ng, 0.0);
            for r in 0..ng {
                let col = &self.sm[r * n..(r + 1) * n];
                let wr = &mut self.w[r * ns..(r + 1) * ns];
                wr.copy_from_slice(&col[..ns]);
                dense::gemv_t(-1.0, &sf.m[ns..], n, &col[ns..], wr);
            }
            std::mem::swap(&mut self.w, &mut self.w_next);
        }
        let ns0 = qp.stages[0].ns;
        if ns0 > 0 {
            // S += W_0' P_0^-1 W_0 = |L0^-1 W_0|^2
            dense::trsm_lower(&self.p0, ns0, ns0, &mut self.w_next, ns0, ng);
            let w = &self.w_next;
            dense::syrk_tn_lower(1.0, w, ns0, w, ns0, s.as_mut_slice(), ng, (ns0, ng));
        }
        dense::mirror_lower(s.as_mut_slice(), ng, ng);
        s
    }
}

/// A solution of the KKT system: primal `z_k` and multipliers `pi_k`
/// (dynamics, one per stage but the last) and `nu_k` (stage equalities).
#[derive(Debug, Clone)]
pub struct KktSolution {
    /// Stage variables.
    pub z: Vec<DVector<f64>>,
    /// Dynamics multipliers.
    pub pi: Vec<DVector<f64>>,
    /// Equality multipliers.
    pub nu: Vec<DVector<f64>>,
}

impl KktSolution {
    /// Zeros shaped as `qp`'s stages.
    pub fn zeros(qp: &StageQp) -> Self {
        let n = qp.stages.len();
        Self {
            z: qp.stages.iter().map(|s| DVector::zeros(s.n())).collect(),
            pi: qp.stages[..n - 1]
                .iter()
                .map(|s| DVector::zeros(s.dynamics.nrows()))
                .collect(),
            nu: qp
                .stages
                .iter()
                .map(|s| DVector::zeros(s.eq.nrows()))
                .collect(),
        }
    }

    /// `self += a x`.
    pub fn axpy(&mut self, a: f64, x: &KktSolution) {
        let add = |u: &mut Vec<DVector<f64>>, v: &Vec<DVector<f64>>| {
            for (ui, vi) in u.iter_mut().zip(v) {
                ui.axpy(a, vi, 1.0);
            }
        };
        add(&mut self.z, &x.z);
        add(&mut self.pi, &x.pi);
        add(&mut self.nu, &x.nu);
    }
}

/// The right-hand side of a KKT system: the QP `min 1/2 z'Hz + q'z` with
/// dynamics constants `c`.
pub struct KktRhs<'a> {
    /// Linear terms per stage.
    pub q: &'a [DVector<f64>],
    /// Dynamics constants (one per stage but the last).
    pub c: &'a [DVector<f64>],
}
