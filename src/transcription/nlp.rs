//! The collocation NLP: variables, objective, constraints, exact
//! derivatives of the inverse-dynamics residual (checked against automatic
//! differentiation and finite differences in tests/derivatives.rs and, for
//! legs of one to three segments, tests/amputee.rs).
//!
//! The NLP is generic in the leg's segment count `N` (1 to 4, default 4).
//! A point's `(phi, w, a)` block has `3 N` entries; its per-point
//! matrices are stored in fixed `12`-wide arrays (`3 x 4`, the most
//! segments) whose first `3 N` rows and columns are used.

// The generic layout offsets are bound to local names `PHI`, `W`, `ACC`,
// `TAU` so that the index formulas read as the four-segment ones.
#![allow(non_snake_case)]

use super::{Layout, Scheme};
use crate::model::water::terms::{
    added_mass_matrix, drag_force, water_residual, water_residual_and_force, Trig,
};
use crate::model::water::Water;
use crate::model::{Kinematics, PlanarChain, TorqueConvention};
use crate::ocp::{AngleRow, Bounds};
use crate::sqp::nlp::{HessianModel, Nlp, StageStructure};
use nalgebra::{SMatrix, SVector};
use nalgebra_num_dual::{Const, U1};
use num_dual::{Derivative, Dual2SVec64, Dual64, HyperDual64};

/// Width of the per-point `(phi, w, a)` arrays: `3 N <= 12`.
const K: usize = 12;

/// A reference trajectory `r(t)` and its rate.
pub trait Reference<const N: usize = 4>: Send + Sync {
    /// `(r(t), r'(t))`.
    fn eval(&self, t: f64) -> (SVector<f64, N>, SVector<f64, N>);
}

/// The objective: `effort * int |tau|^2 + tracking * int sum w_i (phi_i - r_i)^2`.
pub struct Objective<const N: usize = 4> {
    /// Effort weight.
    pub effort: f64,
    /// Tracking weight (0 for none).
    pub tracking: f64,
    /// Per-joint tracking weights.
    pub joint_weights: SVector<f64, N>,
    /// Reference value at each collocation point.
    pub reference: Vec<SVector<f64, N>>,
}

/// Path limits, each applied at every point (or nodes only), and rows on
/// the joint angles coupling nodes.
#[derive(Debug, Clone)]
pub struct PathLimits<const N: usize = 4> {
    /// Relative angles q.
    pub relative: Bounds<N>,
    /// Absolute angles phi.
    pub absolute: Bounds<N>,
    /// Relative rates q'.
    pub rate: Bounds<N>,
    /// Torques.
    pub torque: Bounds<N>,
    /// Apply angle and rate limits at interior (midpoint) points too.
    pub at_interior_points: bool,
    /// Rows on relative angles at mesh nodes.
    pub angle_rows: Vec<AngleRow>,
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

/// The transcribed optimal-control problem of an `N`-segment leg.
pub struct CollocationNlp<const N: usize = 4> {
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
    pub objective: Objective<N>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// Linear rows: (first constraint index, rows) after the residuals.
    linear: Vec<Vec<(usize, f64)>>,
    jac_pattern: Vec<(usize, usize)>,
    /// Start of each linear row's entries in the Jacobian value array.
    linear_offset: Vec<usize>,
    hess_pattern: Vec<(usize, usize)>,
    /// Number of residual rows (N per point).
    n_dyn: usize,
    /// What each limit row is, for reports: (kind, joint, point).
    pub limit_rows: Vec<(LimitKind, usize, usize)>,
    /// First constraint index of the limit rows.
    pub limit_start: usize,
    /// Number of angle rows (after the limit rows).
    pub angle_rows: usize,
    /// Mean-thrust and mean-power terms and rows.
    pub cycle: CycleTerms,
    /// First constraint index of the cycle rows (after every linear row).
    cycle_start: usize,
    /// Start of the cycle rows' entries in the Jacobian value array.
    cycle_offset: usize,
}

/// Horizon means as objective terms and constraint rows:
/// `mean F_x = (1/T) sum_p w_p F_x(phi_p, w_p)` (thrust, the water's drag
/// along the swimming direction) and `mean P = (1/T) sum_p w_p Q(tau_p) . w_p`
/// (the torques' mechanical power), with the scheme's quadrature weights.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CycleTerms {
    /// Objective weight on the mean thrust (subtracted).
    pub thrust_weight: f64,
    /// Objective weight on the mean power.
    pub power_weight: f64,
    /// Row `mean F_x >= min`.
    pub min_mean_thrust: Option<f64>,
    /// Row `mean P <= max`.
    pub max_mean_power: Option<f64>,
}

/// Which mean a cycle row constrains.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CycleRow {
    /// Mean thrust.
    Thrust,
    /// Mean power.
    Power,
}

impl CycleTerms {
    /// Whether the mean power enters, as a term or a row.
    pub fn has_power(&self) -> bool {
        self.power_weight != 0.0 || self.max_mean_power.is_some()
    }

    /// The rows, in order.
    pub fn rows(&self) -> Vec<CycleRow> {
        let mut v = Vec::new();
        if self.min_mean_thrust.is_some() {
            v.push(CycleRow::Thrust);
        }
        if self.max_mean_power.is_some() {
            v.push(CycleRow::Power);
        }
        v
    }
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

/// The torque entries of residual row `j`'s Jacobian (after its `3 N`
/// `(phi, w, a)` entries).
fn torque_cols<const N: usize>(conv: TorqueConvention, j: usize) -> Vec<(usize, f64)> {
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

/// The linear constraint rows of a transcription being assembled, with their
/// bounds (after the `n_dyn` residual rows, whose bounds are zero).
struct LinearRows {
    lower: Vec<f64>,
    upper: Vec<f64>,
    linear: Vec<Vec<(usize, f64)>>,
}

impl LinearRows {
    /// One row `l <= sum(c x) <= u`.
    fn push(&mut self, terms: Vec<(usize, f64)>, l: f64, u: f64) {
        self.linear.push(terms);
        self.lower.push(l);
        self.upper.push(u);
    }

    /// The scheme's defect rows, the initial and final values, and the
    /// periodicity of angles and rates.
    fn push_dynamics_and_boundary<const N: usize>(
        &mut self,
        scheme: &dyn Scheme,
        t_end: f64,
        intervals: usize,
        bc: &BoundaryConditions,
    ) {
        let (var, PHI, W) = (Layout::<N>::var, Layout::<N>::PHI, Layout::<N>::W);
        for row in scheme.defects(t_end, intervals, N) {
            self.push(row.terms, row.rhs, row.rhs);
        }
        let last = scheme.node_point(intervals);
        for &(off, i, v) in &bc.initial {
            self.push(vec![(var(0, off, i), 1.0)], v, v);
        }
        for &(off, i, v) in &bc.last {
            self.push(vec![(var(last, off, i), 1.0)], v, v);
        }
        if bc.periodic {
            for off in [PHI, W] {
                for i in 0..N {
                    self.push(
                        vec![(var(last, off, i), 1.0), (var(0, off, i), -1.0)],
                        0.0,
                        0.0,
                    );
                }
            }
        }
    }

    /// The path limits' rows (relative and absolute angles and relative
    /// rates at the nodes, or at every point when asked; torques at every
    /// point) and what each row is: (kind, joint, point).
    fn push_path_limits<const N: usize>(
        &mut self,
        chain: &PlanarChain<N>,
        limits: &PathLimits<N>,
        is_node: &[bool],
    ) -> Vec<(LimitKind, usize, usize)> {
        let (var, PHI, W, TAU) = (
            Layout::<N>::var,
            Layout::<N>::PHI,
            Layout::<N>::W,
            Layout::<N>::TAU,
        );
        let bounded = |b: &Bounds<N>, i: usize| b.lower[i].is_finite() || b.upper[i].is_finite();
        let mut limit_rows = Vec::new();
        for (p, &node) in is_node.iter().enumerate() {
            let interior_ok = node || limits.at_interior_points;
            for i in 0..N {
                let b = &limits.relative;
                if interior_ok && bounded(b, i) {
                    let (terms, shift) = if i == 0 {
                        (vec![(var(p, PHI, 0), 1.0)], chain.pelvis_angle)
                    } else {
                        (vec![(var(p, PHI, i), 1.0), (var(p, PHI, i - 1), -1.0)], 0.0)
                    };
                    self.push(terms, b.lower[i] + shift, b.upper[i] + shift);
                    limit_rows.push((LimitKind::Relative, i, p));
                }
                let b = &limits.absolute;
                if interior_ok && bounded(b, i) {
                    self.push(vec![(var(p, PHI, i), 1.0)], b.lower[i], b.upper[i]);
                    limit_rows.push((LimitKind::Absolute, i, p));
                }
                let b = &limits.rate;
                if interior_ok && bounded(b, i) {
                    let terms = if i == 0 {
                        vec![(var(p, W, 0), 1.0)]
                    } else {
                        vec![(var(p, W, i), 1.0), (var(p, W, i - 1), -1.0)]
                    };
                    self.push(terms, b.lower[i], b.upper[i]);
                    limit_rows.push((LimitKind::Rate, i, p));
                }
                let b = &limits.torque;
                if bounded(b, i) {
                    self.push(vec![(var(p, TAU, i), 1.0)], b.lower[i], b.upper[i]);
                    limit_rows.push((LimitKind::Torque, i, p));
                }
            }
        }
        limit_rows
    }

    /// The angle rows: each relative angle `q_i(node)` as its absolute
    /// angles (`phi_0 - pelvis` for the hip), entries on one variable summed.
    fn push_angle_rows<const N: usize>(
        &mut self,
        chain: &PlanarChain<N>,
        rows: &[AngleRow],
        is_node: &[bool],
    ) {
        let (var, PHI) = (Layout::<N>::var, Layout::<N>::PHI);
        let nodes: Vec<usize> = (0..is_node.len()).filter(|&p| is_node[p]).collect();
        for row in rows {
            let (mut terms, mut shift) = (Vec::<(usize, f64)>::new(), 0.0);
            let mut add = |col: usize, c: f64| match terms.iter_mut().find(|t| t.0 == col) {
                Some(t) => t.1 += c,
                None => terms.push((col, c)),
            };
            for &(k, i, c) in &row.terms {
                let p = nodes[k];
                add(var(p, PHI, i), c);
                if i == 0 {
                    shift += c * chain.pelvis_angle;
                } else {
                    add(var(p, PHI, i - 1), -c);
                }
            }
            terms.retain(|t| t.1 != 0.0);
            self.push(terms, row.lower + shift, row.upper + shift);
        }
    }
}

impl<const N: usize> CollocationNlp<N> {
    const PHI: usize = Layout::<N>::PHI;
    const W: usize = Layout::<N>::W;
    const ACC: usize = Layout::<N>::ACC;
    const TAU: usize = Layout::<N>::TAU;
    const NV: usize = Layout::<N>::NV;

    /// Transcribe.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        chain: PlanarChain<N>,
        convention: TorqueConvention,
        scheme: &dyn Scheme,
        t_end: f64,
        intervals: usize,
        objective_weights: (f64, f64, SVector<f64, N>),
        reference: Option<&dyn Reference<N>>,
        limits: PathLimits<N>,
        bc: &BoundaryConditions,
    ) -> Self {
        assert!((1..=4).contains(&N), "legs of 1 to 4 segments, not {N}");
        // a locked joint would need reaction rows; presets merge locked
        // segments instead (model::amputee)
        assert!(
            !chain.has_locks(),
            "the collocation NLP does not take locked joints"
        );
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
        let mut rows = LinearRows {
            lower: vec![0.0; n_dyn],
            upper: vec![0.0; n_dyn],
            linear: Vec::new(),
        };
        rows.push_dynamics_and_boundary::<N>(scheme, t_end, intervals, bc);
        let limit_start = n_dyn + rows.linear.len();
        let limit_rows = rows.push_path_limits(&chain, &limits, &is_node);
        rows.push_angle_rows(&chain, &limits.angle_rows, &is_node);
        let angle_rows = limits.angle_rows.len();
        let LinearRows {
            lower,
            upper,
            linear,
        } = rows;
        let (jac_pattern, linear_offset) = Self::jacobian_pattern(convention, np, n_dyn, &linear);
        let hess_pattern = Self::hessian_pattern(np, convention, false);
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
            angle_rows,
            cycle: CycleTerms::default(),
            cycle_start: 0,
            cycle_offset: 0,
        }
        .with_cycle(CycleTerms::default())
    }

    /// Jacobian pattern: the residual rows first (the `3 N` state entries
    /// and the torque entries of each point), then every linear row; also the
    /// start of each linear row's entries in the value array.
    fn jacobian_pattern(
        convention: TorqueConvention,
        np: usize,
        n_dyn: usize,
        linear: &[Vec<(usize, f64)>],
    ) -> (Vec<(usize, usize)>, Vec<usize>) {
        let (var, TAU) = (Layout::<N>::var, Self::TAU);
        let mut jac_pattern = Vec::new();
        for p in 0..np {
            for j in 0..N {
                let row = p * N + j;
                for c in 0..3 * N {
                    jac_pattern.push((row, p * Self::NV + c));
                }
                for (tc, _) in torque_cols::<N>(convention, j) {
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
        (jac_pattern, linear_offset)
    }

    /// Hessian pattern: per point the upper triangle of the `(phi, w, a)`
    /// block, the torque diagonal and, when the NLP has a mean-power term
    /// or row (`power`), the `(w, tau)` entries of its curvature
    /// ([`Self::power_cross_terms`]).
    fn hessian_pattern(
        np: usize,
        convention: TorqueConvention,
        power: bool,
    ) -> Vec<(usize, usize)> {
        let (var, W, TAU) = (Layout::<N>::var, Self::W, Self::TAU);
        let mut hess_pattern = Vec::with_capacity(np * (9 * N * N + 5 * N) / 2);
        for p in 0..np {
            for c in 0..3 * N {
                for r in 0..=c {
                    hess_pattern.push((p * Self::NV + r, p * Self::NV + c));
                }
            }
            for i in 0..N {
                let v = var(p, TAU, i);
                hess_pattern.push((v, v));
            }
            if power {
                for (j, i, _) in Self::power_cross_terms(convention) {
                    hess_pattern.push((var(p, W, j), var(p, TAU, i)));
                }
            }
        }
        hess_pattern
    }

    /// The nonzero second derivatives `d^2 (Q(tau) . w) / (d w_j d tau_i) =
    /// B_ji` as `(j, i, B_ji)`, `Q = B tau`: the negated torque entries of
    /// residual row `j` ([`torque_cols`]). The mean power is bilinear in
    /// `(tau, w)`: this is all its curvature.
    fn power_cross_terms(convention: TorqueConvention) -> Vec<(usize, usize, f64)> {
        (0..N)
            .flat_map(|j| {
                torque_cols::<N>(convention, j)
                    .into_iter()
                    .map(move |(i, s)| (j, i, -s))
            })
            .collect()
    }

    /// The same NLP with the torques of `joints` restricted to
    /// `b + A cos(omega t - tau)` (equation (7) with an offset) at every
    /// point. Points are equally spaced (`dt`), and a sequence
    /// `x_k = b + a cos(omega t_k) + c sin(omega t_k)` is exactly a solution
    /// of the linear recurrence
    /// `x_{k+2} - (1 + 2 cos(omega dt)) (x_{k+1} - x_k) - x_{k-1} = 0`
    /// (its characteristic roots are 1 and `exp(+-i omega dt)`), so the
    /// restriction is `n - 3` sparse linear rows per joint.
    pub fn with_harmonic_torques(mut self, omega: f64, joints: [bool; N]) -> Self {
        let (var, TAU) = (Layout::<N>::var, Self::TAU);
        let cycle = self.cycle;
        let keep = self.n_dyn + self.linear.len();
        self.lower.truncate(keep);
        self.upper.truncate(keep);
        let lin_entries: usize = self.linear.iter().map(|t| t.len()).sum();
        let first = self
            .linear_offset
            .first()
            .copied()
            .unwrap_or(self.cycle_offset);
        self.jac_pattern.truncate(first + lin_entries);
        let np = self.num_points();
        let dt = self.times[1] - self.times[0];
        debug_assert!(self
            .times
            .windows(2)
            .all(|w| ((w[1] - w[0]) - dt).abs() < 1e-9 * dt));
        let c = 1.0 + 2.0 * (omega * dt).cos();
        for (i, &on) in joints.iter().enumerate() {
            if !on {
                continue;
            }
            for k in 1..np.saturating_sub(2) {
                let terms = vec![
                    (var(k + 2, TAU, i), 1.0),
                    (var(k + 1, TAU, i), -c),
                    (var(k, TAU, i), c),
                    (var(k - 1, TAU, i), -1.0),
                ];
                self.linear_offset.push(self.jac_pattern.len());
                let row = self.n_dyn + self.linear.len();
                for &(col, _) in &terms {
                    self.jac_pattern.push((row, col));
                }
                self.linear.push(terms);
                self.lower.push(0.0);
                self.upper.push(0.0);
            }
        }
        self.with_cycle(cycle)
    }

    /// The same NLP with mean-thrust and mean-power terms (replacing any).
    pub fn with_cycle(mut self, cycle: CycleTerms) -> Self {
        let (var, PHI, W, TAU) = (Layout::<N>::var, Self::PHI, Self::W, Self::TAU);
        let n_lin = self.linear.len();
        self.cycle_start = self.n_dyn + n_lin;
        self.lower.truncate(self.cycle_start);
        self.upper.truncate(self.cycle_start);
        let lin_entries: usize = self.linear.iter().map(|t| t.len()).sum();
        let first_linear = self
            .linear_offset
            .first()
            .copied()
            .unwrap_or(self.jac_pattern.len());
        self.jac_pattern.truncate(first_linear + lin_entries);
        self.cycle_offset = self.jac_pattern.len();
        for (k, row) in cycle.rows().into_iter().enumerate() {
            let r = self.cycle_start + k;
            let (lo, hi, cols): (f64, f64, [usize; 2]) = match row {
                CycleRow::Thrust => (cycle.min_mean_thrust.unwrap(), f64::INFINITY, [PHI, W]),
                CycleRow::Power => (f64::NEG_INFINITY, cycle.max_mean_power.unwrap(), [W, TAU]),
            };
            self.lower.push(lo);
            self.upper.push(hi);
            for p in 0..self.num_points() {
                for off in cols {
                    for i in 0..N {
                        self.jac_pattern.push((r, var(p, off, i)));
                    }
                }
            }
        }
        self.hess_pattern =
            Self::hessian_pattern(self.num_points(), self.convention, cycle.has_power());
        self.cycle = cycle;
        self
    }

    /// Number of harmonic torque rows ([`Self::with_harmonic_torques`]).
    pub fn harmonic_rows(&self) -> usize {
        self.cycle_start - self.limit_start - self.limit_rows.len() - self.angle_rows
    }

    /// Whether row `r` is a Hermite-Simpson interpolation (Hermite) row:
    /// the defects come first among the linear rows, Hermite and Simpson
    /// alternating ([`super::HermiteSimpson`]).
    pub fn is_hermite_row(&self, r: usize) -> bool {
        let hs = self.num_points() == 2 * self.intervals + 1;
        let defects = 4 * N * self.intervals;
        hs && r >= self.n_dyn && r < self.n_dyn + defects && (r - self.n_dyn).is_multiple_of(2)
    }

    /// Horizon length `T`.
    fn horizon(&self) -> f64 {
        self.weights.iter().sum()
    }

    /// Mean thrust over the horizon (N); zero when dry.
    pub fn mean_thrust(&self, x: &[f64]) -> f64 {
        let Some(water) = &self.chain.water else {
            return 0.0;
        };
        let mut f = 0.0;
        for p in 0..self.num_points() {
            let v = self.point(x, p);
            let phi: [f64; N] = v.block(Self::PHI).into();
            let w: [f64; N] = v.block(Self::W).into();
            f += self.weights[p] * drag_force(water, self.chain.lengths(), &phi, &w)[0];
        }
        f / self.horizon()
    }

    /// The Lagrangian's weight on a horizon mean (`L = f + lambda^T c`): its
    /// objective weight (the thrust's enters subtracted) plus the
    /// multiplier of its row, if it has one.
    fn lagrangian_weight(&self, mean: CycleRow, lambda: &[f64]) -> f64 {
        let objective = match mean {
            CycleRow::Thrust => -self.cycle.thrust_weight,
            CycleRow::Power => self.cycle.power_weight,
        };
        let rows = self.cycle.rows().into_iter().enumerate();
        rows.filter(|&(_, row)| row == mean)
            .fold(objective, |w, (r, _)| w + lambda[self.cycle_start + r])
    }

    /// Mean mechanical power of the torques over the horizon (W).
    pub fn mean_power(&self, x: &[f64]) -> f64 {
        let mut f = 0.0;
        for p in 0..self.num_points() {
            let v = self.point(x, p);
            let q = PlanarChain::<N>::generalized_force(&v.block(Self::TAU), self.convention);
            f += self.weights[p] * q.dot(&v.block(Self::W));
        }
        f / self.horizon()
    }

    /// `d(w_p F_x / T) / d(phi_p, w_p)` at point `p` (the first `2 N` of
    /// 8 entries), by dual numbers.
    fn thrust_gradient_at(&self, x: &[f64], p: usize) -> [f64; 8] {
        let Some(water) = &self.chain.water else {
            return [0.0; 8];
        };
        let v = self.point(x, p);
        let scale = self.weights[p] / self.horizon();
        std::array::from_fn(|c| {
            if c >= 2 * N {
                return 0.0;
            }
            let d: [Dual64; 8] = seeded(&v.0[..2 * N], c);
            let (phi, w) = (
                block_of::<_, N>(&d, Self::PHI),
                block_of::<_, N>(&d, Self::W),
            );
            scale * drag_force(water, self.chain.lengths(), &phi, &w)[0].eps
        })
    }

    /// `d(w_p Q . w_p / T)` w.r.t. `(w_p, tau_p)` at point `p` (the first
    /// `2 N` of 8 entries).
    fn power_gradient_at(&self, x: &[f64], p: usize) -> [f64; 8] {
        let v = self.point(x, p);
        let scale = self.weights[p] / self.horizon();
        let q = PlanarChain::<N>::generalized_force(&v.block(Self::TAU), self.convention);
        // Q = B tau, so d(Q . w)/d tau = B^T w
        let btw = match self.convention {
            TorqueConvention::Absolute => v.block(Self::W),
            TorqueConvention::Joint => PlanarChain::<N>::relative_rates(&v.block(Self::W)),
        };
        std::array::from_fn(|c| match c {
            c if c < N => scale * q[c],
            c if c < 2 * N => scale * btw[c - N],
            _ => 0.0,
        })
    }

    /// Number of collocation points.
    pub fn num_points(&self) -> usize {
        self.times.len()
    }

    /// The `4 N` variables of point `p`.
    #[inline]
    pub fn point<'a>(&self, x: &'a [f64], p: usize) -> PointVars<'a, N> {
        PointVars(&x[p * Self::NV..(p + 1) * Self::NV])
    }

    /// Residual of point `p`: `M a + C + G - Q_passive - Q(tau)`.
    pub fn residual(&self, v: &PointVars<N>) -> SVector<f64, N> {
        let q = PlanarChain::<N>::generalized_force(&v.block(Self::TAU), self.convention);
        self.chain.residual(
            &v.block(Self::PHI),
            &v.block(Self::W),
            &v.block(Self::ACC),
            &q,
        )
    }

    /// Jacobian of the residual w.r.t. `(phi, w, a)` (N x 12, the first
    /// `3 N` columns used); the torque part is constant (`-dQ/dtau`).
    pub fn residual_jacobian(&self, v: &PointVars<N>) -> SMatrix<f64, N, 12> {
        dynamics_jacobian(
            &self.chain,
            &v.block(Self::PHI),
            &v.block(Self::W),
            &v.block(Self::ACC),
        )
    }

    /// `sum_j lambda_j d^2 r_j / d(phi, w, a)^2` (12 x 12, symmetric, the
    /// leading `3 N` block used).
    pub fn residual_hessian(
        &self,
        v: &PointVars<N>,
        lambda: &SVector<f64, N>,
    ) -> SMatrix<f64, 12, 12> {
        self.residual_and_thrust_hessian(v, lambda, 0.0)
    }

    /// [`Self::residual_hessian`] plus `thrust d^2 F_x / d(phi, w)^2` (the
    /// drag force's `x` component at the point), the force's curvature
    /// from the same second-order dual pass as the water residual's.
    fn residual_and_thrust_hessian(
        &self,
        v: &PointVars<N>,
        lambda: &SVector<f64, N>,
        thrust: f64,
    ) -> SMatrix<f64, 12, 12> {
        let (PHI, W, ACC) = (Self::PHI, Self::W, Self::ACC);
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
        if let Some(water) = &self.chain.water {
            hs += water_hessian(water, self.chain.lengths(), v, lambda, thrust);
        }
        hs
    }
}

/// Jacobian of the water's residual w.r.t. `(phi, w, a)` by forward-mode
/// automatic differentiation (one dual pass per angle and rate; the
/// accelerations' columns are the added-mass matrix itself).
fn water_jacobian<const N: usize>(
    water: &Water<N>,
    lengths: &[f64; N],
    x: &[f64; K],
) -> SMatrix<f64, N, 12> {
    let (PHI, W, ACC) = (Layout::<N>::PHI, Layout::<N>::W, Layout::<N>::ACC);
    let mut jm = SMatrix::<f64, N, 12>::zeros();
    for c in 0..ACC {
        let d: [Dual64; K] = seeded(x, c);
        let (phi, w, a) = (block_of(&d, PHI), block_of(&d, W), block_of(&d, ACC));
        let r = water_residual(water, lengths, &phi, &w, &a);
        for j in 0..N {
            jm[(j, c)] = r[j].eps;
        }
    }
    let phi: [f64; N] = std::array::from_fn(|i| x[PHI + i]);
    let ma = added_mass_matrix(water, lengths, &Trig::new(&phi));
    for j in 0..N {
        for m in 0..N {
            jm[(j, ACC + m)] = ma[j][m];
        }
    }
    jm
}

/// `sum_j lambda_j d^2 r_water_j / d(phi, w, a)^2 + thrust d^2 F_x / d(phi, w)^2`
/// (`F_x`: the drag force's `x` component) by hyper-dual numbers.
/// The residual `M_a(phi) a + bias(phi, w) - Q(phi, w)` is linear in `a`
/// with the angles' added-mass matrix as coefficients: the `(a, a)` and
/// `(w, a)` blocks are zero, and the `(phi, a)` block comes from `M_a a`
/// alone (the other terms add exact zeros there).
fn water_hessian<const N: usize>(
    water: &Water<N>,
    lengths: &[f64; N],
    v: &PointVars<N>,
    lambda: &SVector<f64, N>,
    thrust: f64,
) -> SMatrix<f64, 12, 12> {
    let (PHI, W, ACC) = (Layout::<N>::PHI, Layout::<N>::W, Layout::<N>::ACC);
    let z: [f64; K] = padded(&v.0[..3 * N]);
    let weighted = |r: [HyperDual64; N]| -> f64 { (0..N).map(|j| lambda[j] * r[j].eps1eps2).sum() };
    // the (phi, w) block in one pass (the accelerations enter linearly),
    // the thrust's from the same drag evaluation
    let zw: [f64; 8] = padded(&v.0[..2 * N]);
    let hw = dual2_hessian(&zw, |d| {
        let (phi, w) = (block_of::<_, N>(d, PHI), block_of::<_, N>(d, W));
        let a: [Dual2SVec64<8>; N] = std::array::from_fn(|i| Dual2SVec64::from_re(z[ACC + i]));
        let (r, force) = water_residual_and_force(water, lengths, &phi, &w, &a);
        let sum = (0..N).fold(Dual2SVec64::from_re(0.0), |acc, j| acc + r[j] * lambda[j]);
        if thrust == 0.0 {
            sum
        } else {
            sum + force[0] * thrust
        }
    });
    let mut h = SMatrix::<f64, K, K>::zeros();
    h.fixed_view_mut::<8, 8>(0, 0).copy_from(&hw);
    if water.has_added_mass() {
        h += hyper_hessian(
            &z,
            N,
            |_| ACC..3 * N,
            |d: &[HyperDual64; K]| {
                let (phi, a) = (block_of::<_, N>(d, PHI), block_of::<_, N>(d, ACC));
                let m = added_mass_matrix(water, lengths, &Trig::new(&phi));
                let zero = HyperDual64::from(0.0);
                weighted(std::array::from_fn(|i| {
                    (0..N).fold(zero, |acc, j| acc + m[i][j] * a[j])
                }))
            },
        );
    }
    h
}

/// `x` as `L` dual numbers seeded in direction `c` (zero past `x`'s end).
fn seeded<const L: usize>(x: &[f64], c: usize) -> [Dual64; L] {
    std::array::from_fn(|i| {
        let v = x.get(i).copied().unwrap_or(0.0);
        Dual64::new(v, if i == c { 1.0 } else { 0.0 })
    })
}

/// `x` padded with zeros to `L` entries.
fn padded<const L: usize>(x: &[f64]) -> [f64; L] {
    std::array::from_fn(|i| x.get(i).copied().unwrap_or(0.0))
}

/// `f`'s Hessian in the 8 entries of `x`, in one pass of second-order
/// vector dual numbers (entries `f` does not use get zero rows and columns):
/// one pass where [`hyper_hessian`] takes one per entry.
fn dual2_hessian(
    x: &[f64; 8],
    f: impl Fn(&[Dual2SVec64<8>; 8]) -> Dual2SVec64<8>,
) -> SMatrix<f64, 8, 8> {
    let d: [Dual2SVec64<8>; 8] = std::array::from_fn(|i| {
        Dual2SVec64::new(
            x[i],
            Derivative::derivative_generic(U1, Const::<8>, i),
            Derivative::none(),
        )
    });
    let h = f(&d).v2.unwrap_generic(Const::<8>, Const::<8>);
    // symmetric to the last bit (the duals' products round each side apart)
    SMatrix::from_fn(|i, j| 0.5 * (h[(i, j)] + h[(j, i)]))
}

/// `f`'s symmetric Hessian in the entries of `x` by hyper-dual numbers
/// (`f` returns the `eps1 eps2` part), for the entries `(c1, c2)` with
/// `c1 < rows`, `c2` in `cols(c1)` (`c2 >= c1`) and their mirror images;
/// the rest is zero (the caller knows it is: one dual pass per entry).
fn hyper_hessian<const L: usize>(
    x: &[f64; L],
    rows: usize,
    cols: impl Fn(usize) -> std::ops::Range<usize>,
    f: impl Fn(&[HyperDual64; L]) -> f64,
) -> SMatrix<f64, L, L> {
    let mut h = SMatrix::<f64, L, L>::zeros();
    for c1 in 0..rows {
        for c2 in cols(c1) {
            let d: [HyperDual64; L] = std::array::from_fn(|i| {
                let e1 = if i == c1 { 1.0 } else { 0.0 };
                let e2 = if i == c2 { 1.0 } else { 0.0 };
                HyperDual64::new(x[i], e1, e2, 0.0)
            });
            let v = f(&d);
            h[(c1, c2)] = v;
            h[(c2, c1)] = v;
        }
    }
    h
}

/// The N-vector block at `off` of a point's variables.
fn block_of<T: Copy, const N: usize>(x: &[T], off: usize) -> [T; N] {
    std::array::from_fn(|i| x[off + i])
}

/// The `4 N` variables of one point.
pub struct PointVars<'a, const N: usize = 4>(pub &'a [f64]);

impl<const N: usize> PointVars<'_, N> {
    /// The N-vector block at `off`.
    #[inline]
    pub fn block(&self, off: usize) -> SVector<f64, N> {
        SVector::from_fn(|i, _| self.0[off + i])
    }
}

impl<const N: usize> Nlp for CollocationNlp<N> {
    fn num_vars(&self) -> usize {
        self.num_points() * Self::NV
    }
    fn constraint_bounds(&self) -> (&[f64], &[f64]) {
        (&self.lower, &self.upper)
    }
    fn objective(&self, x: &[f64]) -> f64 {
        let (PHI, TAU) = (Self::PHI, Self::TAU);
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
        let c = &self.cycle;
        if c.thrust_weight != 0.0 {
            f -= c.thrust_weight * self.mean_thrust(x);
        }
        if c.power_weight != 0.0 {
            f += c.power_weight * self.mean_power(x);
        }
        f
    }
    fn gradient(&self, x: &[f64], g: &mut [f64]) {
        let (var, PHI, W, TAU) = (Layout::<N>::var, Self::PHI, Self::W, Self::TAU);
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
            let c = &self.cycle;
            if c.thrust_weight != 0.0 {
                let gt = self.thrust_gradient_at(x, p);
                for (k, &off) in [PHI, W].iter().enumerate() {
                    for i in 0..N {
                        g[var(p, off, i)] -= c.thrust_weight * gt[k * N + i];
                    }
                }
            }
            if c.power_weight != 0.0 {
                let gp = self.power_gradient_at(x, p);
                for (k, &off) in [W, TAU].iter().enumerate() {
                    for i in 0..N {
                        g[var(p, off, i)] += c.power_weight * gp[k * N + i];
                    }
                }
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
        for (k, row) in self.cycle.rows().into_iter().enumerate() {
            c[self.cycle_start + k] = match row {
                CycleRow::Thrust => self.mean_thrust(x),
                CycleRow::Power => self.mean_power(x),
            };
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
                for c in 0..3 * N {
                    vals[k] = jm[(j, c)];
                    k += 1;
                }
                for (_, s) in torque_cols::<N>(self.convention, j) {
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
        let mut k = self.cycle_offset;
        for row in self.cycle.rows() {
            for p in 0..self.num_points() {
                let g = match row {
                    CycleRow::Thrust => self.thrust_gradient_at(x, p),
                    CycleRow::Power => self.power_gradient_at(x, p),
                };
                vals[k..k + 2 * N].copy_from_slice(&g[..2 * N]);
                k += 2 * N;
            }
        }
    }
    fn hessian_pattern(&self) -> &[(usize, usize)] {
        &self.hess_pattern
    }
    fn hessian_values(&self, x: &[f64], lambda: &[f64], model: HessianModel, vals: &mut [f64]) {
        let o = &self.objective;
        let mut k = 0;
        let thrust_weight = self.lagrangian_weight(CycleRow::Thrust, lambda);
        // the mean power's curvature is a (w, tau) cross term, indefinite,
        // so only the exact model has it (the convexified one clips per
        // (phi, w, a) block)
        let power_terms = if self.cycle.has_power() {
            Self::power_cross_terms(self.convention)
        } else {
            Vec::new()
        };
        let power_weight = match model {
            HessianModel::Exact => self.lagrangian_weight(CycleRow::Power, lambda),
            _ => 0.0,
        };
        let horizon = self.horizon();
        for p in 0..self.num_points() {
            let v = self.point(x, p);
            let mut blk = SMatrix::<f64, 12, 12>::zeros();
            for i in 0..N {
                blk[(Self::PHI + i, Self::PHI + i)] =
                    2.0 * self.weights[p] * o.tracking * o.joint_weights[i];
            }
            if matches!(model, HessianModel::ExactConvexified | HessianModel::Exact) {
                let lam = SVector::<f64, N>::from_fn(|i, _| lambda[p * N + i]);
                // with the thrust's curvature (objective term and row):
                // `d^2(w_p F_x / T) / d(phi_p, w_p)^2` times its weight
                let thrust = thrust_weight * self.weights[p] / horizon;
                blk += self.residual_and_thrust_hessian(&v, &lam, thrust);
                if model == HessianModel::ExactConvexified {
                    blk = convexify(&blk);
                }
            }
            let effort = 2.0 * self.weights[p] * o.effort;
            for c in 0..3 * N {
                for r in 0..=c {
                    vals[k] = blk[(r, c)];
                    k += 1;
                }
            }
            for _ in 0..N {
                vals[k] = effort;
                k += 1;
            }
            let scale = power_weight * self.weights[p] / horizon;
            for &(_, _, b) in &power_terms {
                vals[k] = scale * b;
                k += 1;
            }
        }
    }
    fn is_linear_row(&self, i: usize) -> bool {
        i >= self.n_dyn && i < self.cycle_start
    }
    fn stage_structure(&self) -> Option<StageStructure> {
        self.stages(super::stages::Midpoint::default())
    }
    fn hessian_support(&self, model: HessianModel) -> Vec<usize> {
        match model {
            // the objective's Hessian: diagonal (tracking on phi, effort on
            // tau); the thrust and power terms enter only the exact models
            HessianModel::GaussNewton => self
                .hess_pattern
                .iter()
                .enumerate()
                .filter(|(_, &(r, c))| r == c)
                .map(|(k, _)| k)
                .collect(),
            HessianModel::Exact | HessianModel::ExactConvexified => {
                (0..self.hess_pattern.len()).collect()
            }
        }
    }
}

/// The nearest positive semidefinite matrix (eigenvalues clipped at zero).
///
/// Why convexify per point block rather than drop the constraint curvature
/// (Gauss-Newton): the inverse-dynamics residual couples `a` and `phi`
/// bilinearly, and its multipliers are large on B1 (tens to hundreds), so
/// the curvature it contributes is of the same size as the objective's.
/// Keeping its positive part keeps most of Newton's local model; `optimize
/// bench` measures both (see docs/optimiser.md).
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
/// `M(phi) a + C(phi, w) + G(phi) - Q_passive(phi, w) - Q_drag(phi, w)`
/// (with the added mass in `M` and `C` in water) of `chain` with
/// respect to `(phi, w, a)` (N x 12: columns `0..N` for `phi`, `N..2N`
/// for `w`, `2N..3N` for `a`, the rest zero). Shared by the collocation NLP and the forward
/// sensitivities of the fit.
pub fn dynamics_jacobian<const N: usize>(
    chain: &PlanarChain<N>,
    phi: &SVector<f64, N>,
    w: &SVector<f64, N>,
    a: &SVector<f64, N>,
) -> SMatrix<f64, N, 12> {
    dynamics_jacobian_k(chain, &Kinematics::new(phi), phi, w, a)
}

/// Row `jj` of the incidence `B` of joint angles on absolute angles,
/// `q_jj = phi_jj - phi_{jj-1}` (`q_1 = phi_1 - pelvis`): its nonzeros
/// `(column, sign)`.
fn joint_incidence(jj: usize) -> impl Iterator<Item = (usize, f64)> + Clone {
    std::iter::once((jj, 1.0)).chain((jj > 0).then(|| (jj - 1, -1.0)))
}

/// [`dynamics_jacobian`] with the kinematics `k` of `phi` already computed
/// (the fit's sensitivities have them from the state's right-hand side).
pub fn dynamics_jacobian_k<const N: usize>(
    chain: &PlanarChain<N>,
    k: &Kinematics<N>,
    phi: &SVector<f64, N>,
    w: &SVector<f64, N>,
    a: &SVector<f64, N>,
) -> SMatrix<f64, N, 12> {
    let h = chain.coupling();
    let g = chain.gravity_coefficients();
    let (PHI, W, ACC) = (Layout::<N>::PHI, Layout::<N>::W, Layout::<N>::ACC);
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
        let b = joint_incidence(jj);
        for (r, sr) in b.clone() {
            for (c, sc) in b.clone() {
                // residual has -Q_passive = +B^T (K q + C q')
                jm[(r, PHI + c)] += sr * sc * kk;
                jm[(r, W + c)] += sr * sc * cc;
            }
        }
    }
    if let Some(stops) = &chain.stops {
        // -Q_stop = -B^T tau_stop(q): d/dphi = -B^T diag(slope) B
        let (_, slope) = stops.torque_and_slope(&chain.relative_angles(phi));
        for jj in (0..N).filter(|&j| slope[j] != 0.0) {
            let b = joint_incidence(jj);
            for (r, sr) in b.clone() {
                for (c, sc) in b.clone() {
                    jm[(r, PHI + c)] -= sr * sc * slope[jj];
                }
            }
        }
    }
    if let Some(water) = &chain.water {
        let x: [f64; K] = std::array::from_fn(|i| match i / N {
            0 => phi[i],
            1 => w[i - N],
            2 => a[i - 2 * N],
            _ => 0.0,
        });
        jm += water_jacobian(water, chain.lengths(), &x);
    }
    jm
}
