//! A positive definite QP Hessian from the exact Lagrangian Hessian by the
//! augmented-Lagrangian device plus an inertia-style shift.
//!
//! Clarabel needs a positive semidefinite `P`; the Lagrangian Hessian `H` of
//! a collocation NLP is indefinite (the `M(phi) a` saddle, gravity, drag).
//! On the QP's equality set `J_E d = -c_E` the term `1/2 rho d^T J_E^T J_E d`
//! equals the constant `1/2 rho |c_E|^2`, so `P = H + rho J_E^T J_E` has the
//! QP solution of `H` itself; and if `H` is positive definite on the null
//! space of `J_E` (second-order sufficiency), `P` is positive definite for
//! `rho` large enough (Debreu's lemma). Where it is not (far from a
//! solution), a shift `delta I` is added as IPOPT's inertia correction does,
//! found by trial sparse Cholesky factorisations (faer) and carried over,
//! decreasing, to the next iteration. The QP's equality multipliers then
//! exceed those of `H` by `rho c_E`, which [`AugmentedHessian::true_multipliers`]
//! removes.

use super::nlp::Nlp;
use faer::sparse::{SparseColMat, Triplet};
use faer::Side;
use std::collections::HashMap;

/// Assembles `P = H + rho J_E^T J_E + delta I` in a fixed pattern.
pub struct AugmentedHessian {
    /// Upper-triangular pattern of `P`: the NLP's Hessian pattern plus the
    /// pattern of `J_E^T J_E`.
    pub pattern: Vec<(usize, usize)>,
    nlp_map: Vec<usize>,
    /// `(P entry, Jacobian entry a, Jacobian entry b)` products of `J_E^T J_E`.
    products: Vec<(usize, usize, usize)>,
    diag: Vec<usize>,
    eq_rows: Vec<usize>,
    n: usize,
    /// Current `rho`.
    pub rho: f64,
    /// Current shift `delta` (0 when `H + rho J^T J` was already definite).
    pub delta: f64,
    base_rho: f64,
}

impl AugmentedHessian {
    /// Patterns for `nlp`.
    pub fn new(nlp: &dyn Nlp) -> Self {
        let n = nlp.num_vars();
        let (l, u) = nlp.constraint_bounds();
        let mut index: HashMap<(usize, usize), usize> = HashMap::new();
        let mut pattern = Vec::new();
        let mut slot = |r: usize, c: usize, pattern: &mut Vec<(usize, usize)>| -> usize {
            let key = (r.min(c), r.max(c));
            *index.entry(key).or_insert_with(|| {
                pattern.push(key);
                pattern.len() - 1
            })
        };
        let nlp_map: Vec<usize> = nlp
            .hessian_pattern()
            .iter()
            .map(|&(r, c)| slot(r, c, &mut pattern))
            .collect();
        let diag: Vec<usize> = (0..n).map(|i| slot(i, i, &mut pattern)).collect();
        let eq_rows: Vec<usize> = (0..l.len()).filter(|&i| l[i] == u[i]).collect();
        let mut is_eq = vec![false; l.len()];
        for &r in &eq_rows {
            is_eq[r] = true;
        }
        let mut row_entries: Vec<Vec<(usize, usize)>> = vec![Vec::new(); l.len()];
        for (k, &(r, c)) in nlp.jacobian_pattern().iter().enumerate() {
            if is_eq[r] {
                row_entries[r].push((c, k));
            }
        }
        let mut products = Vec::new();
        for entries in &row_entries {
            for (i, &(ca, ka)) in entries.iter().enumerate() {
                for &(cb, kb) in &entries[i..] {
                    products.push((slot(ca, cb, &mut pattern), ka, kb));
                }
            }
        }
        Self {
            pattern,
            nlp_map,
            products,
            diag,
            eq_rows,
            n,
            rho: 0.0,
            delta: 0.0,
            base_rho: 0.0,
        }
    }

    fn assemble(&self, hess: &[f64], jac: &[f64], rho: f64, delta: f64, vals: &mut [f64]) {
        vals.fill(0.0);
        for (k, &p) in self.nlp_map.iter().enumerate() {
            vals[p] += hess[k];
        }
        for &(p, a, b) in &self.products {
            // off-diagonal pairs appear once in the upper triangle
            vals[p] += rho * jac[a] * jac[b];
        }
        for &p in &self.diag {
            vals[p] += delta;
        }
    }

    fn is_positive_definite(&self, vals: &[f64]) -> bool {
        let trip: Vec<Triplet<usize, usize, f64>> = self
            .pattern
            .iter()
            .zip(vals)
            .map(|(&(r, c), &v)| Triplet::new(r, c, v))
            .collect();
        match SparseColMat::<usize, f64>::try_new_from_triplets(self.n, self.n, &trip) {
            Ok(m) => m.sp_cholesky(Side::Upper).is_ok(),
            Err(_) => false,
        }
    }

    /// `P` values (in [`Self::pattern`] order) from the exact Hessian values
    /// `hess` (NLP pattern order) and Jacobian values `jac`; `Err` if no
    /// shift up to `1e10` made it positive definite.
    pub fn values(&mut self, hess: &[f64], jac: &[f64], vals: &mut [f64]) -> Result<(), String> {
        let hmax = hess.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let jmax = jac.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        // rho in units of the Hessian over the squared Jacobian scale
        self.base_rho = hmax.max(1e-8) / (jmax * jmax).max(1e-300);
        // rho does not move the QP solution: try it larger before shifting
        for mult in [1.0, 10.0, 100.0, 1e3, 1e4] {
            let rho = self.base_rho * mult;
            self.assemble(hess, jac, rho, 0.0, vals);
            if self.is_positive_definite(vals) {
                self.rho = rho;
                self.delta = 0.0;
                return Ok(());
            }
        }
        self.rho = self.base_rho * 1e4;
        let mut delta = if self.delta > 0.0 {
            (self.delta / 3.0).max(1e-8 * hmax.max(1.0))
        } else {
            1e-4 * hmax.max(1.0)
        };
        while delta <= 1e10 {
            self.assemble(hess, jac, self.rho, delta, vals);
            if self.is_positive_definite(vals) {
                self.delta = delta;
                return Ok(());
            }
            delta *= 8.0;
        }
        Err("no shift made the QP Hessian positive definite".to_string())
    }

    /// Remove the `rho (c - l)` the augmentation adds to the equality
    /// rows' multipliers.
    pub fn true_multipliers(&self, lambda: &mut [f64], c: &[f64], l: &[f64]) {
        for &r in &self.eq_rows {
            lambda[r] -= self.rho * (c[r] - l[r]);
        }
    }
}
