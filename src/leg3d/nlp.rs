//! Direct collocation of the 3D leg ([`super::model`]): the planar NLP's
//! form with seven coordinates.
//!
//! Every collocation point carries `(theta, theta', theta'', tau)`, seven
//! each ([`var`]): the sagittal coordinates as the planar NLP's segment
//! angles (`theta_j = pelvis + sum_{m <= j}` of the sagittal joint angles,
//! the planar chain's absolute angles), the out-of-plane ones as joint
//! angles; with the out-of-plane axes locked this is the planar NLP in its
//! own variables, and its SQP takes the planar path (in joint angles a cold
//! solve of the kick design ends at another local optimum). The scheme's linear defects tie the points together
//! ([`crate::transcription::Scheme::defects`]) and the only nonlinear rows
//! are the inverse-dynamics residual `ID(q, q', q'') - tau = 0` at every
//! point and the cycle's mean thrust. Its first and second derivatives come
//! from dual numbers over the point's 21 state entries, in one pass each.
//! A locked coordinate keeps angle, rate and acceleration at zero (its
//! torque is the joint's reaction, free and outside the effort).

use super::model::{Coordinate, Leg3d, DOF, OUT_OF_PLANE, SAGITTAL};
use crate::ocp::{Boundary, ControlProblem, Guess};
use crate::sqp::nlp::{HessianModel, Nlp};
use crate::transcription::{scheme, var_of};
use nalgebra::DMatrix;
use nalgebra_num_dual::{Const, U1};
use num_dual::{Derivative, Dual2SVec64, DualSVec64};

/// Variables per collocation point.
pub const NV: usize = 4 * DOF;
/// Offset of the angles in a point's block.
pub const Q: usize = 0;
/// Offset of the rates.
pub const V: usize = DOF;
/// Offset of the accelerations.
pub const A: usize = 2 * DOF;
/// Offset of the torques.
pub const TAU: usize = 3 * DOF;
/// State entries of a point, `(q, q', q'')`.
const NX: usize = 3 * DOF;

/// Variable index of block `off`, coordinate `i`, point `p`.
#[inline]
pub fn var(p: usize, off: usize, i: usize) -> usize {
    var_of(DOF, p, off, i)
}

/// `sum_j lambda_j tau_j + c thrust`.
fn weighted<T: num_dual::DualNum<f64> + Copy>(
    tau: &[T; DOF],
    thrust: T,
    lambda: &[f64],
    c: f64,
) -> T {
    let mut f = thrust * c;
    for (t, &l) in tau.iter().zip(lambda) {
        f += *t * l;
    }
    f
}

/// Bounds per coordinate, infinite where absent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range3d {
    /// Least values.
    pub lower: [f64; DOF],
    /// Most values.
    pub upper: [f64; DOF],
}

impl Range3d {
    /// No bounds.
    pub fn free() -> Self {
        Self {
            lower: [f64::NEG_INFINITY; DOF],
            upper: [f64::INFINITY; DOF],
        }
    }
}

/// A linear row on one point's variables (segment angles in the sagittal
/// plane, joint angles out of it), `lower <= sum c x <= upper`.
#[derive(Debug, Clone, PartialEq)]
pub struct PointRow {
    /// The point (0 the first node; the last node is `num_points - 1`).
    pub point: usize,
    /// `(block offset, coordinate, coefficient)`.
    pub terms: Vec<(usize, usize, f64)>,
    /// Least value.
    pub lower: f64,
    /// Most value.
    pub upper: f64,
}

/// A 3D kick-design problem: the planar one's terms per coordinate.
#[derive(Debug, Clone)]
pub struct Problem3d {
    /// The leg.
    pub leg: Leg3d,
    /// Collocation scheme.
    pub scheme: crate::ocp::Scheme,
    /// Horizon (s).
    pub duration: f64,
    /// Mesh intervals.
    pub intervals: usize,
    /// Angles and rates equal at both ends.
    pub periodic: bool,
    /// Rows on the first or last point (boundary conditions).
    pub boundary: Vec<PointRow>,
    /// Weight of the effort `int sum tau^2 dt`.
    pub effort: f64,
    /// Joint angle limits (rad, on the joint angles), at every point.
    pub angle: Range3d,
    /// Joint rate limits (rad/s), at every point.
    pub rate: Range3d,
    /// Muscle torque limits (N m), at every point.
    pub torque: Range3d,
    /// Coordinates held at zero.
    pub locked: [bool; DOF],
    /// Least mean thrust (N).
    pub min_mean_thrust: Option<f64>,
}

/// The collocation NLP of a [`Problem3d`].
pub struct Collocation3d {
    /// The problem.
    pub problem: Problem3d,
    /// Collocation point times.
    pub times: Vec<f64>,
    /// Quadrature weights per point.
    pub weights: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// Linear rows after the residual rows.
    linear: Vec<Vec<(usize, f64)>>,
    jac_pattern: Vec<(usize, usize)>,
    hess_pattern: Vec<(usize, usize)>,
    /// Residual rows (`DOF` per point).
    n_dyn: usize,
    /// The thrust row's index, if it has one (the last row).
    thrust_row: Option<usize>,
    /// Effort weight per coordinate (zero for a locked one).
    effort: [f64; DOF],
}

impl Collocation3d {
    /// Transcribe `problem`.
    pub fn new(problem: Problem3d) -> Self {
        let sch = scheme(problem.scheme);
        let (t_end, n) = (problem.duration, problem.intervals);
        let times = sch.point_times(t_end, n);
        let weights = sch.quadrature_weights(t_end, n);
        let np = times.len();
        let n_dyn = DOF * np;
        let mut rows = Rows::default();
        for row in sch.defects(t_end, n, DOF) {
            rows.push(row.terms, row.rhs, row.rhs);
        }
        rows.push_boundary(&problem, np);
        rows.push_limits(&problem, np);
        let mut lower = vec![0.0; n_dyn];
        let mut upper = vec![0.0; n_dyn];
        lower.extend(&rows.lower);
        upper.extend(&rows.upper);
        let thrust_row = problem.min_mean_thrust.map(|f| {
            lower.push(f);
            upper.push(f64::INFINITY);
            lower.len() - 1
        });
        let jac_pattern = jacobian_pattern(np, n_dyn, &rows.terms, thrust_row);
        let hess_pattern = hessian_pattern(np);
        let effort = std::array::from_fn(|k| {
            if problem.locked[k] {
                0.0
            } else {
                problem.effort
            }
        });
        Self {
            problem,
            times,
            weights,
            lower,
            upper,
            linear: rows.terms,
            jac_pattern,
            hess_pattern,
            n_dyn,
            thrust_row,
            effort,
        }
    }

    /// Number of collocation points.
    pub fn num_points(&self) -> usize {
        self.times.len()
    }

    /// The `(q, q', q'')` entries of point `p`.
    pub fn state(&self, x: &[f64], p: usize) -> [f64; NX] {
        std::array::from_fn(|i| x[p * NV + i])
    }

    /// The torques of point `p`.
    pub fn torques(&self, x: &[f64], p: usize) -> [f64; DOF] {
        std::array::from_fn(|i| x[var(p, TAU, i)])
    }

    /// Horizon (s).
    pub fn horizon(&self) -> f64 {
        self.problem.duration
    }

    /// Mean thrust over the horizon (N).
    pub fn mean_thrust(&self, x: &[f64]) -> f64 {
        let f: f64 = (0..self.num_points())
            .map(|p| self.weights[p] * self.evaluate(&self.state(x, p)).1)
            .sum();
        f / self.horizon()
    }

    /// The joint angles, rates and accelerations of a point's state entries.
    pub fn joint_state<T: num_dual::DualNum<f64> + Copy>(&self, s: &[T; NX]) -> [T; NX] {
        let mut out = *s;
        for o in [Q, V, A] {
            for j in 0..SAGITTAL.len() {
                out[o + SAGITTAL[j]] = match j {
                    0 if o == Q => s[o + SAGITTAL[0]] - self.problem.leg.pelvis_angle,
                    0 => s[o + SAGITTAL[0]],
                    _ => s[o + SAGITTAL[j]] - s[o + SAGITTAL[j - 1]],
                };
            }
        }
        out
    }

    /// The knee's moments off its hinge axis at point `p` (N m; see
    /// [`super::model::InverseDynamics::knee_off_axis`]).
    pub fn knee_off_axis(&self, x: &[f64], p: usize) -> [f64; 2] {
        self.inverse_dynamics(&self.state(x, p)).knee_off_axis
    }

    /// The joint angles at point `p` (rad).
    pub fn joint_angles(&self, x: &[f64], p: usize) -> [f64; DOF] {
        let s = self.joint_state(&self.state(x, p));
        std::array::from_fn(|k| s[Q + k])
    }

    /// The inverse-dynamics torques and the thrust at one point's state entries.
    fn evaluate<T: num_dual::DualNum<f64> + Copy>(&self, s: &[T; NX]) -> ([T; DOF], T) {
        let id = self.inverse_dynamics(s);
        (id.torque, id.drag[0])
    }

    /// The leg's inverse dynamics at one point's state entries.
    fn inverse_dynamics<T: num_dual::DualNum<f64> + Copy>(
        &self,
        s: &[T; NX],
    ) -> super::model::InverseDynamics<T> {
        let s = self.joint_state(s);
        let part = |o: usize| std::array::from_fn(|i| s[o + i]);
        self.problem
            .leg
            .inverse_dynamics(&part(Q), &part(V), &part(A))
    }

    /// Jacobian of the torques and the thrust in the state entries, one pass.
    fn state_jacobian(&self, s: &[f64; NX]) -> ([[f64; NX]; DOF], [f64; NX]) {
        let d: [DualSVec64<NX>; NX] = std::array::from_fn(|i| {
            DualSVec64::new(s[i], Derivative::derivative_generic(Const::<NX>, U1, i))
        });
        let (tau, thrust) = self.evaluate(&d);
        let grad = |x: &DualSVec64<NX>| -> [f64; NX] {
            let g = x.eps.unwrap_generic(Const::<NX>, U1);
            std::array::from_fn(|i| g[i])
        };
        (std::array::from_fn(|j| grad(&tau[j])), grad(&thrust))
    }

    /// Hessian of `sum_j lambda_j ID_j + c F_x` in the state entries. The
    /// function is linear in the accelerations: its `(q, q')` block comes
    /// from one pass of second-order duals over those 14 entries, its
    /// `(q, q'')` block from the angle gradients of `f(q'' + e_k) - f(q'')`
    /// (exact for a linear function), its `(q', q'')` and `(q'', q'')`
    /// blocks are zero (the mass matrix depends on the angles only).
    fn state_hessian(&self, s: &[f64; NX], lambda: &[f64], c: f64) -> DMatrix<f64> {
        const NQV: usize = 2 * DOF;
        let d: [Dual2SVec64<NQV>; NX] = std::array::from_fn(|i| match i {
            i if i < NQV => Dual2SVec64::new(
                s[i],
                Derivative::derivative_generic(U1, Const::<NQV>, i),
                Derivative::none(),
            ),
            _ => Dual2SVec64::from(s[i]),
        });
        let (tau, thrust) = self.evaluate(&d);
        let h = weighted(&tau, thrust, lambda, c)
            .v2
            .unwrap_generic(Const::<NQV>, Const::<NQV>);
        let mut out = DMatrix::zeros(NX, NX);
        for i in 0..NQV {
            for j in 0..NQV {
                out[(i, j)] = 0.5 * (h[(i, j)] + h[(j, i)]);
            }
        }
        // angle gradient of f with the accelerations shifted by e_k
        let angle_gradient = |shift: Option<usize>| -> [f64; DOF] {
            let d: [DualSVec64<DOF>; NX] = std::array::from_fn(|i| match i {
                i if i < DOF => {
                    DualSVec64::new(s[i], Derivative::derivative_generic(Const::<DOF>, U1, i))
                }
                i => DualSVec64::from(s[i] + if Some(i - A) == shift { 1.0 } else { 0.0 }),
            });
            let (tau, thrust) = self.evaluate(&d);
            let g = weighted(&tau, thrust, lambda, c)
                .eps
                .unwrap_generic(Const::<DOF>, U1);
            std::array::from_fn(|i| g[i])
        };
        let g0 = angle_gradient(None);
        for k in 0..DOF {
            let gk = angle_gradient(Some(k));
            for i in 0..DOF {
                let v = gk[i] - g0[i];
                out[(Q + i, A + k)] = v;
                out[(A + k, Q + i)] = v;
            }
        }
        out
    }

    /// The Lagrangian's weight on the mean thrust: its row's multiplier.
    fn thrust_multiplier(&self, lambda: &[f64]) -> f64 {
        self.thrust_row.map_or(0.0, |r| lambda[r])
    }

    /// The initial guess for the planar problem `planar` transcribed here:
    /// its reference (absolute angles, the segment angles here) or else the
    /// straight leg at rest; out of the plane, accelerations and torques zero.
    pub fn guess(&self, planar: &ControlProblem) -> Vec<f64> {
        let mut x = vec![0.0; self.num_points() * NV];
        let reference = planar.objective.tracking.as_ref().map(|t| &t.reference);
        for p in 0..self.num_points() {
            let (phi, dphi) = match (&planar.initial_guess, reference) {
                (Guess::Reference, Some(r)) => {
                    let (a, b) = r.eval(self.times[p]);
                    (a.into(), b.into())
                }
                _ => ([self.problem.leg.pelvis_angle; 4], [0.0; 4]),
            };
            for (j, &k) in SAGITTAL.iter().enumerate() {
                x[var(p, Q, k)] = phi[j];
                x[var(p, V, k)] = dphi[j];
            }
        }
        x
    }
}

/// The linear rows as they are built.
#[derive(Default)]
struct Rows {
    terms: Vec<Vec<(usize, f64)>>,
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl Rows {
    fn push(&mut self, terms: Vec<(usize, f64)>, l: f64, u: f64) {
        self.terms.push(terms);
        self.lower.push(l);
        self.upper.push(u);
    }

    /// The boundary rows and the periodicity of angles and rates.
    fn push_boundary(&mut self, problem: &Problem3d, np: usize) {
        for row in &problem.boundary {
            let terms = row.terms.iter();
            let terms = terms.map(|&(o, k, c)| (var(row.point, o, k), c)).collect();
            self.push(terms, row.lower, row.upper);
        }
        if problem.periodic {
            for off in [Q, V] {
                for k in (0..DOF).filter(|&k| !problem.locked[k]) {
                    let terms = vec![(var(np - 1, off, k), 1.0), (var(0, off, k), -1.0)];
                    self.push(terms, 0.0, 0.0);
                }
            }
        }
    }

    /// Locks, angle and rate limits and torque limits at every point.
    fn push_limits(&mut self, problem: &Problem3d, np: usize) {
        let pelvis = problem.leg.pelvis_angle;
        for p in 0..np {
            for k in 0..DOF {
                let joint = |off: usize| joint_terms(p, off, k, pelvis);
                if problem.locked[k] {
                    for off in [Q, V, A] {
                        let (terms, shift) = joint(off);
                        self.push(terms, shift, shift);
                    }
                    continue;
                }
                for (off, r) in [(Q, &problem.angle), (V, &problem.rate)] {
                    if r.lower[k].is_finite() || r.upper[k].is_finite() {
                        let (terms, shift) = joint(off);
                        self.push(terms, r.lower[k] + shift, r.upper[k] + shift);
                    }
                }
                let r = &problem.torque;
                if r.lower[k].is_finite() || r.upper[k].is_finite() {
                    self.push(vec![(var(p, TAU, k), 1.0)], r.lower[k], r.upper[k]);
                }
            }
        }
    }
}

/// Coordinate `k`'s joint angle (`off` = [`Q`]), rate or acceleration at
/// point `p` as `sum c x - shift` on the NLP's variables ([`joint_coefficients`]).
fn joint_terms(p: usize, off: usize, k: usize, pelvis: f64) -> (Vec<(usize, f64)>, f64) {
    let (coefficients, shift) = joint_coefficients(off, k, pelvis);
    let terms = coefficients.into_iter().map(|(c, a)| (var(p, off, c), a));
    (terms.collect(), shift)
}

/// Coordinate `k`'s joint angle (`off` = [`Q`]), rate or acceleration as
/// `sum a theta_c - shift` over one point's block `off`, `(c, a)` pairs:
/// one variable out of the plane, the difference of two segment angles in
/// it (the hip's from the pelvis).
pub fn joint_coefficients(off: usize, k: usize, pelvis: f64) -> (Vec<(usize, f64)>, f64) {
    match SAGITTAL.iter().position(|&s| s == k) {
        Some(0) => (vec![(k, 1.0)], if off == Q { pelvis } else { 0.0 }),
        Some(j) => (vec![(k, 1.0), (SAGITTAL[j - 1], -1.0)], 0.0),
        None => (vec![(k, 1.0)], 0.0),
    }
}

/// Residual rows (state entries and the row's torque), linear rows, the
/// thrust row (every point's angles and rates).
fn jacobian_pattern(
    np: usize,
    n_dyn: usize,
    linear: &[Vec<(usize, f64)>],
    thrust_row: Option<usize>,
) -> Vec<(usize, usize)> {
    let mut pattern = Vec::new();
    for p in 0..np {
        for j in 0..DOF {
            pattern.extend((0..NX).map(|c| (p * DOF + j, p * NV + c)));
            pattern.push((p * DOF + j, var(p, TAU, j)));
        }
    }
    for (r, terms) in linear.iter().enumerate() {
        pattern.extend(terms.iter().map(|&(c, _)| (n_dyn + r, c)));
    }
    if let Some(row) = thrust_row {
        for p in 0..np {
            pattern.extend((0..2 * DOF).map(|c| (row, p * NV + c)));
        }
    }
    pattern
}

/// Per point the upper triangle of the state block and the torque diagonal.
fn hessian_pattern(np: usize) -> Vec<(usize, usize)> {
    let mut pattern = Vec::with_capacity(np * (NX * (NX + 1) / 2 + DOF));
    for p in 0..np {
        for c in 0..NX {
            pattern.extend((0..=c).map(|r| (p * NV + r, p * NV + c)));
        }
        pattern.extend((0..DOF).map(|i| (var(p, TAU, i), var(p, TAU, i))));
    }
    pattern
}

/// The nearest positive semidefinite matrix (eigenvalues clipped at zero).
fn convexified(m: DMatrix<f64>) -> DMatrix<f64> {
    let eig = m.clone().symmetric_eigen();
    if eig.eigenvalues.iter().all(|&l| l >= 0.0) {
        return m;
    }
    let d = DMatrix::from_diagonal(&eig.eigenvalues.map(|l| l.max(0.0)));
    &eig.eigenvectors * d * eig.eigenvectors.transpose()
}

impl Nlp for Collocation3d {
    fn num_vars(&self) -> usize {
        self.num_points() * NV
    }
    fn constraint_bounds(&self) -> (&[f64], &[f64]) {
        (&self.lower, &self.upper)
    }
    fn objective(&self, x: &[f64]) -> f64 {
        (0..self.num_points())
            .map(|p| {
                let tau = self.torques(x, p);
                let e: f64 = (0..DOF).map(|k| self.effort[k] * tau[k] * tau[k]).sum();
                self.weights[p] * e
            })
            .sum()
    }
    fn gradient(&self, x: &[f64], g: &mut [f64]) {
        g.fill(0.0);
        for p in 0..self.num_points() {
            for k in 0..DOF {
                g[var(p, TAU, k)] = 2.0 * self.weights[p] * self.effort[k] * x[var(p, TAU, k)];
            }
        }
    }
    fn constraints(&self, x: &[f64], c: &mut [f64]) {
        for p in 0..self.num_points() {
            let tau = self.evaluate(&self.state(x, p)).0;
            for j in 0..DOF {
                c[p * DOF + j] = tau[j] - x[var(p, TAU, j)];
            }
        }
        for (r, terms) in self.linear.iter().enumerate() {
            c[self.n_dyn + r] = terms.iter().map(|&(j, a)| a * x[j]).sum();
        }
        if let Some(row) = self.thrust_row {
            c[row] = self.mean_thrust(x);
        }
    }
    fn jacobian_pattern(&self) -> &[(usize, usize)] {
        &self.jac_pattern
    }
    fn jacobian_values(&self, x: &[f64], vals: &mut [f64]) {
        let np = self.num_points();
        let mut k = 0;
        let mut thrust = Vec::with_capacity(np);
        for p in 0..np {
            let (jac, jt) = self.state_jacobian(&self.state(x, p));
            for row in &jac {
                vals[k..k + NX].copy_from_slice(row);
                vals[k + NX] = -1.0;
                k += NX + 1;
            }
            thrust.push(jt);
        }
        for terms in &self.linear {
            for &(_, a) in terms {
                vals[k] = a;
                k += 1;
            }
        }
        if self.thrust_row.is_some() {
            let scale = |p: usize| self.weights[p] / self.horizon();
            for (p, jt) in thrust.iter().enumerate() {
                for g in &jt[..2 * DOF] {
                    vals[k] = scale(p) * g;
                    k += 1;
                }
            }
        }
    }
    fn hessian_pattern(&self) -> &[(usize, usize)] {
        &self.hess_pattern
    }
    fn hessian_values(&self, x: &[f64], lambda: &[f64], model: HessianModel, vals: &mut [f64]) {
        use rayon::prelude::*;
        let mu = self.thrust_multiplier(lambda);
        // the points' blocks are independent: one task each
        let blocks: Vec<DMatrix<f64>> = (0..self.num_points())
            .into_par_iter()
            .map(|p| match model {
                HessianModel::GaussNewton => DMatrix::zeros(NX, NX),
                _ => {
                    let lam = &lambda[p * DOF..(p + 1) * DOF];
                    let c = mu * self.weights[p] / self.horizon();
                    let h = self.state_hessian(&self.state(x, p), lam, c);
                    match model {
                        HessianModel::ExactConvexified => convexified(h),
                        _ => h,
                    }
                }
            })
            .collect();
        let mut k = 0;
        for (p, block) in blocks.iter().enumerate() {
            for c in 0..NX {
                for r in 0..=c {
                    vals[k] = block[(r, c)];
                    k += 1;
                }
            }
            for j in 0..DOF {
                vals[k] = 2.0 * self.weights[p] * self.effort[j];
                k += 1;
            }
        }
    }
    fn hessian_support(&self, model: HessianModel) -> Vec<usize> {
        match model {
            HessianModel::GaussNewton => {
                let diagonal = |(_, &(r, c)): &(usize, &(usize, usize))| r == c;
                let pattern = self.hess_pattern.iter().enumerate();
                pattern.filter(diagonal).map(|(k, _)| k).collect()
            }
            _ => (0..self.hess_pattern.len()).collect(),
        }
    }
    fn is_linear_row(&self, i: usize) -> bool {
        i >= self.n_dyn && Some(i) != self.thrust_row
    }
}

/// Why a planar problem has no 3D transcription here.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Unsupported(pub &'static str);

impl Problem3d {
    /// The planar `problem` on the 3D `leg`, with the coordinates of
    /// `locked` held at zero: the same horizon, mesh, scheme, periodicity,
    /// boundary values, effort, limits (relative angles and rates, joint
    /// torques; a joint's out-of-plane torques within its sagittal torque's
    /// limits, none out of the plane for angles and rates) and least mean
    /// thrust. The terms the 3D NLP does not have
    /// yet (tracking, absolute-angle limits, thrust or power in the
    /// objective, a power ceiling, angle rows, harmonic torques, torques on
    /// absolute angles) are refused.
    pub fn from_planar(
        problem: &ControlProblem,
        leg: Leg3d,
        locked: [bool; DOF],
    ) -> Result<Self, Unsupported> {
        check_planar_terms(problem)?;
        let l = &problem.limits;
        let sagittal = |b: &crate::ocp::Bounds| {
            let mut r = Range3d::free();
            for (j, &k) in SAGITTAL.iter().enumerate() {
                r.lower[k] = b.lower[j];
                r.upper[k] = b.upper[j];
            }
            r
        };
        // a joint's out-of-plane muscles as strong as its sagittal ones
        // (none where the joint is passive, as the ankle of the kick design)
        let mut torque = sagittal(&l.torque);
        for &k in &OUT_OF_PLANE {
            let segment = Coordinate::ALL[k].segment();
            let first = SAGITTAL[segment];
            torque.lower[k] = torque.lower[first];
            torque.upper[k] = torque.upper[first];
        }
        let last = scheme(problem.transcription).node_point(problem.intervals);
        let mut boundary = boundary_rows(&problem.initial_state, 0);
        boundary.extend(boundary_rows(&problem.final_state, last));
        Ok(Self {
            leg,
            scheme: problem.transcription,
            duration: problem.duration,
            intervals: problem.intervals,
            periodic: problem.periodic,
            boundary,
            effort: problem.objective.effort,
            angle: sagittal(&l.relative),
            rate: sagittal(&l.rate),
            torque,
            locked,
            min_mean_thrust: problem.cycle.min_mean_thrust,
        })
    }
}

/// Refuse the planar terms the 3D NLP does not have.
fn check_planar_terms(problem: &ControlProblem) -> Result<(), Unsupported> {
    use crate::model::TorqueConvention;
    let o = &problem.objective;
    let free = |b: &crate::ocp::Bounds| {
        b.lower.iter().all(|v| v.is_infinite()) && b.upper.iter().all(|v| v.is_infinite())
    };
    let checks = [
        (
            problem.torque_convention == TorqueConvention::Joint,
            "torques on absolute angles",
        ),
        (
            o.tracking.as_ref().is_none_or(|t| t.weight == 0.0),
            "a tracking term",
        ),
        (
            o.thrust == 0.0 && o.power == 0.0,
            "thrust or power in the objective",
        ),
        (
            problem.cycle.max_mean_power.is_none(),
            "a mean-power ceiling",
        ),
        (free(&problem.limits.absolute), "absolute-angle limits"),
        (problem.angle_rows.is_empty(), "angle rows"),
        (problem.harmonic_torques.is_none(), "harmonic torques"),
    ];
    match checks.iter().find(|(ok, _)| !ok) {
        Some(&(_, what)) => Err(Unsupported(what)),
        None => Ok(()),
    }
}

/// A planar boundary's entries (absolute angles and rates, the segment
/// angles here) as rows at `point`.
fn boundary_rows(b: &Boundary, point: usize) -> Vec<PointRow> {
    let mut rows = Vec::new();
    for (off, values) in [(Q, &b.0), (V, &b.1)] {
        for (j, v) in values.iter().enumerate() {
            let Some(v) = *v else { continue };
            rows.push(PointRow {
                point,
                terms: vec![(off, SAGITTAL[j], 1.0)],
                lower: v,
                upper: v,
            });
        }
    }
    rows
}
