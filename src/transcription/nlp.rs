//! The collocation NLP: variables, objective, constraints, exact
//! derivatives of the inverse-dynamics residual (checked against automatic
//! differentiation and finite differences in tests/derivatives.rs).

use super::{var, Scheme, ACC, NV, PHI, TAU, W};
use crate::model::{Kinematics, PlanarChain, TorqueConvention};
use crate::ocp::spec::Bounds;
use crate::sqp::nlp::{HessianModel, Nlp};
use nalgebra::{SMatrix, SVector};

const N: usize = 4;

/// A reference trajectory `r(t)` and its rate.
pub trait Reference: Send + Sync {
    /// `(r(t), r'(t))`.
    fn eval(&self, t: f64) -> (SVector<f64, N>, SVector<f64, N>);
}

/// The objective: `effort * int |tau|^2 + tracking * int sum w_i (phi_i - r_i)^2`.
pub struct Objective {
    /// Effort weight.
    pub effort: f64,
    /// Tracking weight (0 for none).
    pub tracking: f64,
    /// Per-joint tracking weights.
    pub joint_weights: SVector<f64, N>,
    /// Reference value at each collocation point.
    pub reference: Vec<SVector<f64, N>>,
}

/// Path limits, each applied at every point (or nodes only).
#[derive(Debug, Clone, Copy)]
pub struct PathLimits {
    /// Relative angles q.
    pub relative: Bounds,
    /// Absolute angles phi.
    pub absolute: Bounds,
    /// Relative rates q'.
    pub rate: Bounds,
    /// Torques.
    pub torque: Bounds,
    /// Apply angle and rate limits at interior (midpoint) points too.
    pub at_interior_points: bool,
}

/// Fixed boundary entries `(variable, value)` and periodicity.
#[derive(Debug, Clone, Default)]
pub struct BoundaryConditions {
    /// `(block offset, joint, value)` at the first node.
    pub initial: Vec<(usize, usize, f64)>,
    /// `(block offset, joint, value)` at the last node.
    pub last: Vec<(usize, usize, f64)>,
    /// `x(T) = x(0)` for angles and rates.
    pub periodic: bool,
}

/// The transcribed optimal-control problem.
pub struct CollocationNlp {
    /// The leg.
    pub chain: PlanarChain<N>,
    /// Torque convention of the controls.
    pub convention: TorqueConvention,
    /// Collocation point times.
    pub times: Vec<f64>,
    /// Quadrature weights per point.
    pub weights: Vec<f64>,
    /// Which points are mesh nodes.
    pub is_node: Vec<bool>,
    /// Mesh intervals.
    pub intervals: usize,
    /// Objective.
    pub objective: Objective,
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// Linear rows: (first constraint index, rows) after the residuals.
    linear: Vec<Vec<(usize, f64)>>,
    jac_pattern: Vec<(usize, usize)>,
    /// Start of each linear row's entries in the Jacobian value array.
    linear_offset: Vec<usize>,
    hess_pattern: Vec<(usize, usize)>,
    /// Number of residual rows (4 per point).
    n_dyn: usize,
    /// What each limit row is, for reports: (kind, joint, point).
    pub limit_rows: Vec<(LimitKind, usize, usize)>,
    /// First constraint index of the limit rows.
    pub limit_start: usize,
}

/// Which limit a constraint row expresses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LimitKind {
    /// Relative joint angle.
    Relative,
    /// Absolute angle.
    Absolute,
    /// Relative rate.
    Rate,
    /// Torque.
    Torque,
}

/// Entries of one residual row's Jacobian: 12 (phi, w, a) then the torque ones.
fn torque_cols(conv: TorqueConvention, j: usize) -> Vec<(usize, f64)> {
    match conv {
        TorqueConvention::Absolute => vec![(j, -1.0)],
        TorqueConvention::Joint => {
            let mut v = vec![(j, -1.0)];
            if j + 1 < N {
                v.push((j + 1, 1.0));
            }
            v
        }
    }
}

impl CollocationNlp {
    /// Transcribe.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        chain: PlanarChain<N>,
        convention: TorqueConvention,
        scheme: &dyn Scheme,
        t_end: f64,
        intervals: usize,
        objective_weights: (f64, f64, SVector<f64, N>),
        reference: Option<&dyn Reference>,
        limits: PathLimits,
        bc: &BoundaryConditions,
    ) -> Self {
        let times = scheme.point_times(t_end, intervals);
        let weights = scheme.quadrature_weights(t_end, intervals);
        let np = times.len();
        let is_node: Vec<bool> = (0..np).map(|p| scheme.is_node(p)).collect();
        let reference_vals = times
            .iter()
            .map(|&t| {
                reference
                    .map(|r| r.eval(t).0)
                    .unwrap_or_else(SVector::zeros)
            })
            .collect();
        let n_dyn = N * np;
        let mut lower = vec![0.0; n_dyn];
        let mut upper = vec![0.0; n_dyn];
        let mut linear: Vec<Vec<(usize, f64)>> = Vec::new();
        let mut push =
            |terms: Vec<(usize, f64)>, l: f64, u: f64, linear: &mut Vec<Vec<(usize, f64)>>| {
                linear.push(terms);
                lower.push(l);
                upper.push(u);
            };
        for row in scheme.defects(t_end, intervals) {
            push(row.terms, row.rhs, row.rhs, &mut linear);
        }
        let last = scheme.node_point(intervals);
        for &(off, i, v) in &bc.initial {
            push(vec![(var(0, off, i), 1.0)], v, v, &mut linear);
        }
        for &(off, i, v) in &bc.last {
            push(vec![(var(last, off, i), 1.0)], v, v, &mut linear);
        }
        if bc.periodic {
            for off in [PHI, W] {
                for i in 0..N {
                    push(
                        vec![(var(last, off, i), 1.0), (var(0, off, i), -1.0)],
                        0.0,
                        0.0,
                        &mut linear,
                    );
                }
            }
        }
        let limit_start = n_dyn + linear.len();
        let mut limit_rows = Vec::new();
        for (p, &node) in is_node.iter().enumerate() {
            let interior_ok = node || limits.at_interior_points;
            for i in 0..N {
                let b = &limits.relative;
                if interior_ok && (b.lower[i].is_finite() || b.upper[i].is_finite()) {
                    let (terms, shift) = if i == 0 {
                        (vec![(var(p, PHI, 0), 1.0)], chain.pelvis_angle)
                    } else {
                        (vec![(var(p, PHI, i), 1.0), (var(p, PHI, i - 1), -1.0)], 0.0)
                    };
                    push(terms, b.lower[i] + shift, b.upper[i] + shift, &mut linear);
                    limit_rows.push((LimitKind::Relative, i, p));
                }
                let b = &limits.absolute;
                if interior_ok && (b.lower[i].is_finite() || b.upper[i].is_finite()) {
                    push(
                        vec![(var(p, PHI, i), 1.0)],
                        b.lower[i],
                        b.upper[i],
                        &mut linear,
                    );
                    limit_rows.push((LimitKind::Absolute, i, p));
                }
                let b = &limits.rate;
                if interior_ok && (b.lower[i].is_finite() || b.upper[i].is_finite()) {
                    let terms = if i == 0 {
                        vec![(var(p, W, 0), 1.0)]
                    } else {
                        vec![(var(p, W, i), 1.0), (var(p, W, i - 1), -1.0)]
                    };
                    push(terms, b.lower[i], b.upper[i], &mut linear);
                    limit_rows.push((LimitKind::Rate, i, p));
                }
                let b = &limits.torque;
                if b.lower[i].is_finite() || b.upper[i].is_finite() {
                    push(
                        vec![(var(p, TAU, i), 1.0)],
                        b.lower[i],
                        b.upper[i],
                        &mut linear,
                    );
                    limit_rows.push((LimitKind::Torque, i, p));
                }
            }
        }
        // Jacobian pattern: residual rows first (12 state entries + torque entries)
        let mut jac_pattern = Vec::new();
        for p in 0..np {
            for j in 0..N {
                let row = p * N + j;
                for c in 0..12 {
                    jac_pattern.push((row, p * NV + c));
                }
                for (tc, _) in torque_cols(convention, j) {
                    jac_pattern.push((row, var(p, TAU, tc)));
                }
            }
        }
        let mut linear_offset = Vec::with_capacity(linear.len());
        for (r, terms) in linear.iter().enumerate() {
            linear_offset.push(jac_pattern.len());
            for &(c, _) in terms {
                jac_pattern.push((n_dyn + r, c));
            }
        }
        // Hessian pattern: per point the upper triangle of the (phi, w, a)
        // block, plus the torque diagonal
        let mut hess_pattern = Vec::with_capacity(np * 82);
        for p in 0..np {
            for c in 0..12 {
                for r in 0..=c {
                    hess_pattern.push((p * NV + r, p * NV + c));
                }
            }
            for i in 0..N {
                let v = var(p, TAU, i);
                hess_pattern.push((v, v));
            }
        }
        Self {
            chain,
            convention,
            times,
            weights,
            is_node,
            intervals,
            objective: Objective {
                effort: objective_weights.0,
                tracking: objective_weights.1,
                joint_weights: objective_weights.2,
                reference: reference_vals,
            },
            lower,
            upper,
            linear,
            jac_pattern,
            linear_offset,
            hess_pattern,
            n_dyn,
            limit_rows,
            limit_start,
        }
    }

    /// Number of collocation points.
    pub fn num_points(&self) -> usize {
        self.times.len()
    }

    /// The 16 variables of point `p`.
    #[inline]
    pub fn point<'a>(&self, x: &'a [f64], p: usize) -> PointVars<'a> {
        PointVars(&x[p * NV..(p + 1) * NV])
    }

    /// Residual of point `p`: `M a + C + G - Q_passive - Q(tau)`.
    pub fn residual(&self, v: &PointVars) -> SVector<f64, N> {
        let q = PlanarChain::<N>::generalized_force(&v.block(TAU), self.convention);
        self.chain
            .residual(&v.block(PHI), &v.block(W), &v.block(ACC), &q)
    }

    /// Jacobian of the residual w.r.t. `(phi, w, a)` (4 x 12); the torque
    /// part is constant (`-dQ/dtau`).
    pub fn residual_jacobian(&self, v: &PointVars) -> SMatrix<f64, N, 12> {
        dynamics_jacobian(&self.chain, &v.block(PHI), &v.block(W), &v.block(ACC))
    }

    /// `sum_j lambda_j d^2 r_j / d(phi, w, a)^2` (12 x 12, symmetric).
    pub fn residual_hessian(
        &self,
        v: &PointVars,
        lambda: &SVector<f64, N>,
    ) -> SMatrix<f64, 12, 12> {
        let (phi, w, a) = (v.block(PHI), v.block(W), v.block(ACC));
        let k = Kinematics::new(&phi);
        let h = self.chain.coupling();
        let g = self.chain.gravity_coefficients();
        let mut hs = SMatrix::<f64, 12, 12>::zeros();
        for j in 0..N {
            hs[(PHI + j, PHI + j)] -= lambda[j] * g[j] * k.cos[j];
            for m in 0..N {
                if m == j {
                    continue;
                }
                let (c, s) = (k.cos_d[(j, m)], k.sin_d[(j, m)]);
                let lh = lambda[j] * h[(j, m)];
                // F(delta) = lh (cos(delta) a_m + sin(delta) w_m^2), delta = phi_j - phi_m
                let u = lh * (c * a[m] + s * w[m] * w[m]);
                hs[(PHI + j, PHI + j)] -= u;
                hs[(PHI + m, PHI + m)] -= u;
                hs[(PHI + j, PHI + m)] += u;
                hs[(PHI + m, PHI + j)] += u;
                // d/da_m: lh cos(delta) -> d/dphi_j: -lh s, d/dphi_m: +lh s
                for (pi, sg) in [(j, -1.0), (m, 1.0)] {
                    hs[(ACC + m, PHI + pi)] += sg * lh * s;
                    hs[(PHI + pi, ACC + m)] += sg * lh * s;
                }
                // d/dw_m: 2 lh sin(delta) w_m -> d/dphi_j: 2 lh c w_m, d/dphi_m: -2 lh c w_m
                for (pi, sg) in [(j, 1.0), (m, -1.0)] {
                    hs[(W + m, PHI + pi)] += sg * 2.0 * lh * c * w[m];
                    hs[(PHI + pi, W + m)] += sg * 2.0 * lh * c * w[m];
                }
                hs[(W + m, W + m)] += 2.0 * lh * s;
            }
        }
        hs
    }
}

/// The 16 variables of one point.
pub struct PointVars<'a>(pub &'a [f64]);

impl PointVars<'_> {
    /// A 4-vector block at `off`.
    #[inline]
    pub fn block(&self, off: usize) -> SVector<f64, N> {
        SVector::from_fn(|i, _| self.0[off + i])
    }
}

impl Nlp for CollocationNlp {
    fn num_vars(&self) -> usize {
        self.num_points() * NV
    }
    fn constraint_bounds(&self) -> (&[f64], &[f64]) {
        (&self.lower, &self.upper)
    }
    fn objective(&self, x: &[f64]) -> f64 {
        let o = &self.objective;
        let mut f = 0.0;
        for p in 0..self.num_points() {
            let v = self.point(x, p);
            let tau = v.block(TAU);
            let e = v.block(PHI) - o.reference[p];
            f += self.weights[p]
                * (o.effort * tau.norm_squared()
                    + o.tracking * o.joint_weights.dot(&e.component_mul(&e)));
        }
        f
    }
    fn gradient(&self, x: &[f64], g: &mut [f64]) {
        g.fill(0.0);
        let o = &self.objective;
        for p in 0..self.num_points() {
            let v = self.point(x, p);
            let tau = v.block(TAU);
            let e = v.block(PHI) - o.reference[p];
            for i in 0..N {
                g[var(p, TAU, i)] = 2.0 * self.weights[p] * o.effort * tau[i];
                g[var(p, PHI, i)] = 2.0 * self.weights[p] * o.tracking * o.joint_weights[i] * e[i];
            }
        }
    }
    fn constraints(&self, x: &[f64], c: &mut [f64]) {
        for p in 0..self.num_points() {
            let r = self.residual(&self.point(x, p));
            c[p * N..(p + 1) * N].copy_from_slice(r.as_slice());
        }
        for (r, terms) in self.linear.iter().enumerate() {
            c[self.n_dyn + r] = terms.iter().map(|&(j, a)| a * x[j]).sum();
        }
    }
    fn jacobian_pattern(&self) -> &[(usize, usize)] {
        &self.jac_pattern
    }
    fn jacobian_values(&self, x: &[f64], vals: &mut [f64]) {
        let mut k = 0;
        for p in 0..self.num_points() {
            let jm = self.residual_jacobian(&self.point(x, p));
            for j in 0..N {
                for c in 0..12 {
                    vals[k] = jm[(j, c)];
                    k += 1;
                }
                for (_, s) in torque_cols(self.convention, j) {
                    vals[k] = s;
                    k += 1;
                }
            }
        }
        for (r, terms) in self.linear.iter().enumerate() {
            let off = self.linear_offset[r];
            for (t, &(_, a)) in terms.iter().enumerate() {
                vals[off + t] = a;
            }
        }
    }
    fn hessian_pattern(&self) -> &[(usize, usize)] {
        &self.hess_pattern
    }
    fn hessian_values(&self, x: &[f64], lambda: &[f64], model: HessianModel, vals: &mut [f64]) {
        let o = &self.objective;
        let mut k = 0;
        for p in 0..self.num_points() {
            let v = self.point(x, p);
            let mut blk = SMatrix::<f64, 12, 12>::zeros();
            for i in 0..N {
                blk[(PHI + i, PHI + i)] = 2.0 * self.weights[p] * o.tracking * o.joint_weights[i];
            }
            if model == HessianModel::ExactConvexified {
                let lam = SVector::<f64, N>::from_fn(|i, _| lambda[p * N + i]);
                blk += self.residual_hessian(&v, &lam);
                blk = convexify(&blk);
            }
            for c in 0..12 {
                for r in 0..=c {
                    vals[k] = blk[(r, c)];
                    k += 1;
                }
            }
            for _ in 0..N {
                vals[k] = 2.0 * self.weights[p] * o.effort;
                k += 1;
            }
        }
    }
    fn is_linear_row(&self, i: usize) -> bool {
        i >= self.n_dyn
    }
}

/// The nearest positive semidefinite matrix (eigenvalues clipped at zero).
///
/// Why convexify per point block rather than drop the constraint curvature
/// (Gauss-Newton): the inverse-dynamics residual couples `a` and `phi`
/// bilinearly, and its multipliers are large on B1 (tens to hundreds), so
/// the curvature it contributes is of the same size as the objective's.
/// Keeping its positive part keeps most of Newton's local model; `optimize
/// bench` measures both (see README).
pub fn convexify(m: &SMatrix<f64, 12, 12>) -> SMatrix<f64, 12, 12> {
    let sym = (m + m.transpose()) * 0.5;
    let eig = sym.symmetric_eigen();
    if eig.eigenvalues.iter().all(|&l| l >= 0.0) {
        return sym;
    }
    let d = eig.eigenvalues.map(|l| l.max(0.0));
    let q = &eig.eigenvectors;
    q * SMatrix::<f64, 12, 12>::from_diagonal(&d) * q.transpose()
}

/// Jacobian of the inverse-dynamics residual
/// `M(phi) a + C(phi, w) + G(phi) - Q_passive(phi, w)` of `chain` with
/// respect to `(phi, w, a)` (4 x 12: columns `PHI..PHI+4`, `W..W+4`,
/// `ACC..ACC+4`). Shared by the collocation NLP and the forward
/// sensitivities of the fit.
pub fn dynamics_jacobian(
    chain: &PlanarChain<N>,
    phi: &SVector<f64, N>,
    w: &SVector<f64, N>,
    a: &SVector<f64, N>,
) -> SMatrix<f64, N, 12> {
    let k = Kinematics::new(phi);
    let h = chain.coupling();
    let g = chain.gravity_coefficients();
    let mut jm = SMatrix::<f64, N, 12>::zeros();
    for j in 0..N {
        let mut djj = -g[j] * k.sin[j];
        for m in 0..N {
            let (c, s) = (k.cos_d[(j, m)], k.sin_d[(j, m)]);
            jm[(j, ACC + m)] = h[(j, m)] * c;
            jm[(j, W + m)] = 2.0 * h[(j, m)] * s * w[m];
            if m != j {
                jm[(j, PHI + m)] = h[(j, m)] * (s * a[m] - c * w[m] * w[m]);
                djj += h[(j, m)] * (-s * a[m] + c * w[m] * w[m]);
            }
        }
        jm[(j, PHI + j)] = djj;
    }
    // passive joints: -Q_passive = B^T (K (q - rest) + C q'), linear
    let jt = &chain.joints;
    for jj in 0..N {
        // joint jj torque tau_p = -(k (q_jj) + c q_jj'); Q = B^T tau_p:
        // Q_jj += tau_p, Q_{jj-1} -= tau_p. q_jj = phi_jj - phi_{jj-1}.
        let (kk, cc) = (jt.stiffness[jj], jt.damping[jj]);
        if kk == 0.0 && cc == 0.0 {
            continue;
        }
        let mut rows = vec![(jj, 1.0)];
        if jj > 0 {
            rows.push((jj - 1, -1.0));
        }
        let mut cols = vec![(jj, 1.0)];
        if jj > 0 {
            cols.push((jj - 1, -1.0));
        }
        for &(r, sr) in &rows {
            for &(c, sc) in &cols {
                // residual has -Q_passive = +B^T (K q + C q')
                jm[(r, PHI + c)] += sr * sc * kk;
                jm[(r, W + c)] += sr * sc * cc;
            }
        }
    }
    jm
}
