//! Planar serial chain of rigid segments pinned at a fixed hip.
//!
//! Generalised coordinates are the absolute segment angles `phi_i`, measured
//! counter-clockwise from the horizontal (`phi_i = -pi/2` hangs straight down).
//! With `e_i = (cos phi_i, sin phi_i)` the joint positions are
//! `p_i = p_{i-1} + l_i e_i` and segment `i` has its centre of mass at
//! `p_{i-1} + c_i e_i`.  The kinetic energy is `T = 1/2 phi'^T M(phi) phi'` with
//!
//! ```text
//! M_jk = h_jk cos(phi_j - phi_k),
//! h_jj = I_j + m_j c_j^2 + l_j^2 sum_{i>j} m_i,
//! h_jk = l_j (m_k c_k + l_k sum_{i>k} m_i)          (j < k, symmetric),
//! ```
//!
//! and Lagrange's equations give `M phi'' + C + G = Q` with
//! `C_j = sum_k h_jk sin(phi_j - phi_k) phi_k'^2` and
//! `G_j = g cos(phi_j) (m_j c_j + l_j sum_{i>j} m_i)`.
//! For unit point masses at the distal ends (`c = l = 1`, `I = 0`) this is
//! `h_jk = 5 - max(j, k)`: exactly the paper's four equations (Model P).

use crate::model::water::terms::{self, Trig};
use crate::model::water::Water;
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// Physical parameters of one rigid segment.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    /// Length from the proximal to the distal joint (m).
    pub length: f64,
    /// Mass (kg).
    pub mass: f64,
    /// Distance of the centre of mass from the proximal joint (m).
    pub com: f64,
    /// Moment of inertia about the centre of mass, sagittal axis (kg m^2).
    pub inertia: f64,
}

/// How the torques of a schedule act on the absolute angles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum TorqueConvention {
    /// The paper's `T_i`: generalised force on `phi_i` directly, `Q_i = T_i`.
    #[default]
    Absolute,
    /// Muscle torque `tau_i` across joint `i` (between segment `i-1` and `i`,
    /// segment 0 the fixed pelvis): `Q_i = tau_i - tau_{i+1}`, `tau_{N+1} = 0`.
    Joint,
}

/// Passive viscoelastic joints: torque `-k_j q_j - c_j q_j'` across joint `j`
/// on the relative angle `q_j` (measured from `rest`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PassiveJoints<const N: usize> {
    /// Rotational stiffness per joint (N m / rad).
    pub stiffness: SVector<f64, N>,
    /// Rotational damping per joint (N m s / rad), a Rayleigh dissipation.
    pub damping: SVector<f64, N>,
    /// Relative angle at which each spring is relaxed (rad).
    pub rest: SVector<f64, N>,
}

impl<const N: usize> Default for PassiveJoints<N> {
    fn default() -> Self {
        Self {
            stiffness: SVector::zeros(),
            damping: SVector::zeros(),
            rest: SVector::zeros(),
        }
    }
}

/// End stops of passive joints (a prosthetic knee's extension and flexion
/// stops): beyond a stop the joint meets a stiff linear spring,
/// `tau_j = -k_j (q_j - upper_j)` above `upper_j` and `-k_j (q_j - lower_j)`
/// below `lower_j` (relative angle `q_j`, rad), zero in between; its
/// potential `1/2 k_j (q_j - stop)^2` makes the torque continuous.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointStops<const N: usize> {
    /// Lower stop per joint (rad), `-inf` for none.
    pub lower: SVector<f64, N>,
    /// Upper stop per joint (rad), `+inf` for none.
    pub upper: SVector<f64, N>,
    /// Stop stiffness per joint (N m / rad), zero for none.
    pub stiffness: SVector<f64, N>,
}

impl<const N: usize> JointStops<N> {
    /// `(tau_j, d tau_j / d q_j)` of every stop at the relative angles `q`.
    pub fn torque_and_slope(&self, q: &SVector<f64, N>) -> (SVector<f64, N>, SVector<f64, N>) {
        let mut tau = SVector::zeros();
        let mut slope = SVector::zeros();
        for j in 0..N {
            let k = self.stiffness[j];
            let beyond = if q[j] > self.upper[j] {
                q[j] - self.upper[j]
            } else if q[j] < self.lower[j] {
                q[j] - self.lower[j]
            } else {
                continue;
            };
            tau[j] = -k * beyond;
            slope[j] = -k;
        }
        (tau, slope)
    }

    /// Elastic energy stored in the stops at the relative angles `q`.
    pub fn energy(&self, q: &SVector<f64, N>) -> f64 {
        let (tau, _) = self.torque_and_slope(q);
        (0..N)
            .filter(|&j| self.stiffness[j] > 0.0)
            .map(|j| 0.5 * tau[j] * tau[j] / self.stiffness[j])
            .sum()
    }
}

/// An N-segment planar chain hanging from a fixed hip.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanarChain<const N: usize> {
    /// The segments, proximal (thigh) first.
    pub segments: [Segment; N],
    /// Gravitational acceleration, acting in -y (m/s^2).
    pub gravity: f64,
    /// Angle of the fixed pelvis from which the hip's relative angle is
    /// measured: `q_1 = phi_1 - pelvis_angle` (Model P: `-pi/2`, hanging).
    pub pelvis_angle: f64,
    /// Passive joint stiffness and damping (zero by default).
    pub joints: PassiveJoints<N>,
    /// The water's terms (none: the dry leg of the paper's simulation).
    pub water: Option<Water<N>>,
    /// End stops of passive joints (none by default).
    pub stops: Option<JointStops<N>>,
    /// Locked joints (a rigid socket, a locked prosthetic knee): the joint's
    /// relative angle keeps its value, `q_j'' = 0`; see [`Self::accelerations_and_drag`].
    pub locked: [bool; N],
    /// Segment lengths (derived, cached).
    lengths: [f64; N],
    /// Coupling coefficients `h_jk` of the mass matrix (derived, cached).
    h: SMatrix<f64, N, N>,
    /// Gravity coefficients `g (w_j c_j + l_j sum_{i>j} w_i)` with `w` the
    /// mass less the buoyant mass (derived, cached).
    gcoef: SVector<f64, N>,
}

/// `g (w_j c_j + l_j sum_{i>j} w_i)`, `w_i = m_i - buoyant_i`: buoyancy acts
/// at the centre of mass, so it only lowers each segment's weight.
fn gravity_coefficients<const N: usize>(
    segments: &[Segment; N],
    gravity: f64,
    buoyant: &SVector<f64, N>,
) -> SVector<f64, N> {
    let w = |i: usize| segments[i].mass - buoyant[i];
    SVector::from_fn(|j, _| {
        let distal: f64 = (j + 1..N).map(w).sum();
        gravity * (w(j) * segments[j].com + segments[j].length * distal)
    })
}

/// Mass matrix, bias and their trigonometric ingredients at one configuration.
#[derive(Debug, Clone, Copy)]
pub struct Kinematics<const N: usize> {
    /// `cos(phi_j - phi_k)`.
    pub cos_d: SMatrix<f64, N, N>,
    /// `sin(phi_j - phi_k)`.
    pub sin_d: SMatrix<f64, N, N>,
    /// `cos(phi_j)`.
    pub cos: SVector<f64, N>,
    /// `sin(phi_j)`.
    pub sin: SVector<f64, N>,
}

impl<const N: usize> Kinematics<N> {
    /// Sines and cosines of all angles and angle differences.
    #[inline]
    pub fn new(phi: &SVector<f64, N>) -> Self {
        let mut cos = SVector::<f64, N>::zeros();
        let mut sin = SVector::<f64, N>::zeros();
        for i in 0..N {
            let (s, c) = phi[i].sin_cos();
            sin[i] = s;
            cos[i] = c;
        }
        let mut cos_d = SMatrix::<f64, N, N>::identity();
        let mut sin_d = SMatrix::<f64, N, N>::zeros();
        for j in 0..N {
            for k in (j + 1)..N {
                // cos(a-b) = ca cb + sa sb ; sin(a-b) = sa cb - ca sb
                let c = cos[j] * cos[k] + sin[j] * sin[k];
                let s = sin[j] * cos[k] - cos[j] * sin[k];
                cos_d[(j, k)] = c;
                cos_d[(k, j)] = c;
                sin_d[(j, k)] = s;
                sin_d[(k, j)] = -s;
            }
        }
        Self {
            cos_d,
            sin_d,
            cos,
            sin,
        }
    }
}

impl<const N: usize> Kinematics<N> {
    /// The same table in the water terms' layout.
    #[inline]
    pub fn trig(&self) -> Trig<f64, N> {
        Trig {
            c: std::array::from_fn(|i| std::array::from_fn(|j| self.cos_d[(i, j)])),
            s: std::array::from_fn(|i| std::array::from_fn(|j| self.sin_d[(i, j)])),
            sin: self.sin.into(),
            cos: self.cos.into(),
        }
    }
}

impl<const N: usize> PlanarChain<N> {
    /// A chain from its segments, gravity and pelvis angle, without passive joints.
    pub fn new(segments: [Segment; N], gravity: f64, pelvis_angle: f64) -> Self {
        let mut h = SMatrix::<f64, N, N>::zeros();
        // mass distal to segment j (exclusive)
        let distal = |j: usize| -> f64 { segments[j + 1..].iter().map(|s| s.mass).sum() };
        for j in 0..N {
            let sj = segments[j];
            h[(j, j)] = sj.inertia + sj.mass * sj.com * sj.com + sj.length * sj.length * distal(j);
            for k in (j + 1)..N {
                let sk = segments[k];
                let v = sj.length * (sk.mass * sk.com + sk.length * distal(k));
                h[(j, k)] = v;
                h[(k, j)] = v;
            }
        }
        Self {
            segments,
            gravity,
            pelvis_angle,
            joints: PassiveJoints::default(),
            water: None,
            stops: None,
            locked: [false; N],
            lengths: std::array::from_fn(|i| segments[i].length),
            h,
            gcoef: gravity_coefficients(&segments, gravity, &SVector::zeros()),
        }
    }

    /// The same chain in water (buoyancy, added mass, drag as `water` says).
    pub fn with_water(mut self, water: Water<N>) -> Self {
        self.gcoef = gravity_coefficients(&self.segments, self.gravity, &water.buoyant_mass);
        self.water = Some(water);
        self
    }

    /// Segment lengths.
    pub fn lengths(&self) -> &[f64; N] {
        &self.lengths
    }

    /// The same chain with passive viscoelastic joints.
    pub fn with_joints(mut self, joints: PassiveJoints<N>) -> Self {
        self.joints = joints;
        self
    }

    /// The same chain with end stops on its joints.
    pub fn with_stops(mut self, stops: JointStops<N>) -> Self {
        self.stops = Some(stops);
        self
    }

    /// The same chain with the joints flagged in `locked` held rigid.
    pub fn with_locked(mut self, locked: [bool; N]) -> Self {
        self.locked = locked;
        self
    }

    /// Coupling coefficients `h_jk` (`M_jk = h_jk cos(phi_j - phi_k)`).
    pub fn coupling(&self) -> &SMatrix<f64, N, N> {
        &self.h
    }

    /// Gravity coefficients (`G_j = gcoef_j cos phi_j`).
    pub fn gravity_coefficients(&self) -> &SVector<f64, N> {
        &self.gcoef
    }

    /// Mass matrix `M(phi)`.
    #[inline]
    pub fn mass_matrix_k(&self, k: &Kinematics<N>) -> SMatrix<f64, N, N> {
        let mut m = self.h.component_mul(&k.cos_d);
        if let Some(w) = self.water.as_ref().filter(|w| w.has_added_mass()) {
            let ma = terms::added_mass_matrix(w, &self.lengths, &k.trig());
            m += SMatrix::from_fn(|i, j| ma[i][j]);
        }
        m
    }

    /// Mass matrix `M(phi)`.
    pub fn mass_matrix(&self, phi: &SVector<f64, N>) -> SMatrix<f64, N, N> {
        self.mass_matrix_k(&Kinematics::new(phi))
    }

    /// Velocity-product terms `C(phi, phi')`.
    #[inline]
    pub fn coriolis_k(&self, k: &Kinematics<N>, dphi: &SVector<f64, N>) -> SVector<f64, N> {
        let w2 = dphi.component_mul(dphi);
        let mut c = self.h.component_mul(&k.sin_d) * w2;
        if let Some(w) = self.water.as_ref().filter(|w| w.has_added_mass()) {
            let b = terms::added_mass_bias(w, &self.lengths, &k.trig(), &(*dphi).into());
            c += SVector::from(b);
        }
        c
    }

    /// Drag: generalised force on the absolute angles and the total force
    /// `(F_x, F_y)` of the water on the leg (zero when dry or drag is off).
    #[inline]
    pub fn drag_k(&self, k: &Kinematics<N>, dphi: &SVector<f64, N>) -> (SVector<f64, N>, [f64; 2]) {
        match self.water.as_ref().filter(|w| w.has_drag()) {
            Some(w) => {
                let (q, f) = terms::drag_forces(w, &self.lengths, &k.trig(), &(*dphi).into());
                (SVector::from(q), f)
            }
            None => (SVector::zeros(), [0.0; 2]),
        }
    }

    /// Drag: generalised force and total force `(F_x, F_y)`; see [`Self::drag_k`].
    pub fn drag(
        &self,
        phi: &SVector<f64, N>,
        dphi: &SVector<f64, N>,
    ) -> (SVector<f64, N>, [f64; 2]) {
        self.drag_k(&Kinematics::new(phi), dphi)
    }

    /// Velocity-product terms `C(phi, phi')`.
    pub fn coriolis(&self, phi: &SVector<f64, N>, dphi: &SVector<f64, N>) -> SVector<f64, N> {
        self.coriolis_k(&Kinematics::new(phi), dphi)
    }

    /// Gravity terms `G(phi) = dV/dphi`.
    #[inline]
    pub fn gravity_k(&self, k: &Kinematics<N>) -> SVector<f64, N> {
        self.gcoef.component_mul(&k.cos)
    }

    /// Gravity terms `G(phi) = dV/dphi`.
    pub fn gravity_terms(&self, phi: &SVector<f64, N>) -> SVector<f64, N> {
        self.gravity_k(&Kinematics::new(phi))
    }

    /// Relative joint angles `q_1 = phi_1 - pelvis, q_i = phi_i - phi_{i-1}`.
    #[inline]
    pub fn relative_angles(&self, phi: &SVector<f64, N>) -> SVector<f64, N> {
        let mut q = *phi;
        q[0] -= self.pelvis_angle;
        for i in 1..N {
            q[i] = phi[i] - phi[i - 1];
        }
        q
    }

    /// Relative joint rates `q_i'`.
    #[inline]
    pub fn relative_rates(dphi: &SVector<f64, N>) -> SVector<f64, N> {
        let mut dq = *dphi;
        for i in 1..N {
            dq[i] = dphi[i] - dphi[i - 1];
        }
        dq
    }

    /// Generalised force on the absolute angles from torques in a convention.
    #[inline]
    pub fn generalized_force(torque: &SVector<f64, N>, conv: TorqueConvention) -> SVector<f64, N> {
        match conv {
            TorqueConvention::Absolute => *torque,
            TorqueConvention::Joint => joint_to_generalized(torque),
        }
    }

    /// Generalised force of the passive joints (`Q = B^T tau_passive`).
    #[inline]
    pub fn passive_force(&self, phi: &SVector<f64, N>, dphi: &SVector<f64, N>) -> SVector<f64, N> {
        let j = &self.joints;
        let q = self.relative_angles(phi) - j.rest;
        let dq = Self::relative_rates(dphi);
        let mut tau = -(j.stiffness.component_mul(&q) + j.damping.component_mul(&dq));
        if let Some(stops) = &self.stops {
            tau += stops.torque_and_slope(&self.relative_angles(phi)).0;
        }
        joint_to_generalized(&tau)
    }

    /// Whether any passive joint term (spring, damper, stop) is non-zero.
    pub fn has_passive_joints(&self) -> bool {
        self.joints.stiffness.iter().any(|v| *v != 0.0)
            || self.joints.damping.iter().any(|v| *v != 0.0)
            || self
                .stops
                .is_some_and(|s| s.stiffness.iter().any(|v| *v != 0.0))
    }

    /// Whether any joint is locked.
    pub fn has_locks(&self) -> bool {
        self.locked.iter().any(|&l| l)
    }

    /// The map `E` from the free rates `psi'` to the absolute rates,
    /// `phi' = E psi'` (N x free): a locked joint `j` copies the row of
    /// segment `j - 1` (`phi_j' = phi_{j-1}'`, a locked hip `phi_1' = 0`),
    /// a free joint starts a new column.
    pub fn lock_map(&self) -> nalgebra::DMatrix<f64> {
        let free = self.locked.iter().filter(|&&l| !l).count();
        let mut e = nalgebra::DMatrix::zeros(N, free);
        let mut col = 0;
        for i in 0..N {
            if self.locked[i] {
                if i > 0 {
                    let prev = e.row(i - 1).clone_owned();
                    e.set_row(i, &prev);
                }
            } else {
                e[(i, col)] = 1.0;
                col += 1;
            }
        }
        e
    }

    /// Forward dynamics: `phi'' = M^{-1} (Q + Q_passive - C - G)` by Cholesky.
    /// Returns `None` if the mass matrix is not positive definite.
    #[inline]
    pub fn accelerations(
        &self,
        phi: &SVector<f64, N>,
        dphi: &SVector<f64, N>,
        q_applied: &SVector<f64, N>,
    ) -> Option<SVector<f64, N>> {
        self.accelerations_and_drag(phi, dphi, q_applied)
            .map(|(a, _)| a)
    }

    /// [`Self::accelerations`] together with the drag force `(F_x, F_y)` on
    /// the leg that went into them (zero when dry), computed once.
    #[inline]
    pub fn accelerations_and_drag(
        &self,
        phi: &SVector<f64, N>,
        dphi: &SVector<f64, N>,
        q_applied: &SVector<f64, N>,
    ) -> Option<(SVector<f64, N>, [f64; 2])> {
        let k = Kinematics::new(phi);
        let mut rhs = q_applied - self.coriolis_k(&k, dphi) - self.gravity_k(&k);
        if self.has_passive_joints() {
            rhs += self.passive_force(phi, dphi);
        }
        let mut force = [0.0; 2];
        if self.water.is_some() {
            let (q_drag, f) = self.drag_k(&k, dphi);
            rhs += q_drag;
            force = f;
        }
        let m = self.mass_matrix_k(&k);
        if self.has_locks() {
            return Some((self.locked_accelerations(&m, &rhs)?, force));
        }
        let chol = m.cholesky()?;
        Some((chol.solve(&rhs), force))
    }

    /// Accelerations with locked joints: with `phi' = E psi'` the reaction
    /// torques of the locks do no virtual work, so Lagrange's equations in
    /// the free coordinates are `E^T M E psi'' = E^T rhs` (`E` constant),
    /// and `phi'' = E psi''`.
    fn locked_accelerations(
        &self,
        m: &SMatrix<f64, N, N>,
        rhs: &SVector<f64, N>,
    ) -> Option<SVector<f64, N>> {
        let e = self.lock_map();
        if e.ncols() == 0 {
            return Some(SVector::zeros());
        }
        let md = nalgebra::DMatrix::from_fn(N, N, |i, j| m[(i, j)]);
        let rd = nalgebra::DVector::from_fn(N, |i, _| rhs[i]);
        let et = e.transpose();
        let psi = (&et * &md * &e).cholesky()?.solve(&(&et * rd));
        let acc = e * psi;
        Some(SVector::from_fn(|i, _| acc[i]))
    }

    /// Inverse dynamics residual `M a + C + G - Q_passive - Q_drag - Q`.
    pub fn residual(
        &self,
        phi: &SVector<f64, N>,
        dphi: &SVector<f64, N>,
        acc: &SVector<f64, N>,
        q_applied: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        let k = Kinematics::new(phi);
        self.mass_matrix_k(&k) * acc + self.coriolis_k(&k, dphi) + self.gravity_k(&k)
            - self.passive_force(phi, dphi)
            - self.drag_k(&k, dphi).0
            - q_applied
    }

    /// Kinetic energy `1/2 phi'^T M phi'` (with the added mass's in water).
    pub fn kinetic_energy(&self, phi: &SVector<f64, N>, dphi: &SVector<f64, N>) -> f64 {
        0.5 * dphi.dot(&(self.mass_matrix(phi) * dphi))
    }

    /// Gravitational (less buoyancy) plus elastic potential energy (zero
    /// with every segment horizontal and every spring relaxed).
    pub fn potential_energy(&self, phi: &SVector<f64, N>) -> f64 {
        let grav: f64 = (0..N).map(|j| self.gcoef[j] * phi[j].sin()).sum();
        let q = self.relative_angles(phi) - self.joints.rest;
        let elastic: f64 = (0..N)
            .map(|j| 0.5 * self.joints.stiffness[j] * q[j] * q[j])
            .sum();
        let stops = self
            .stops
            .map_or(0.0, |s| s.energy(&self.relative_angles(phi)));
        grav + elastic + stops
    }

    /// Total mechanical energy.
    pub fn energy(&self, phi: &SVector<f64, N>, dphi: &SVector<f64, N>) -> f64 {
        self.kinetic_energy(phi, dphi) + self.potential_energy(phi)
    }

    /// Joint positions `p_0 = hip (origin), p_1, ..., p_N` in metres.
    pub fn joint_positions(&self, phi: &SVector<f64, N>) -> Vec<(f64, f64)> {
        let mut p = vec![(0.0, 0.0)];
        let (mut x, mut y) = (0.0, 0.0);
        for i in 0..N {
            x += self.segments[i].length * phi[i].cos();
            y += self.segments[i].length * phi[i].sin();
            p.push((x, y));
        }
        p
    }
}

/// `Q_i = tau_i - tau_{i+1}` (joint torques to generalised forces on absolute angles).
#[inline]
pub fn joint_to_generalized<const N: usize>(tau: &SVector<f64, N>) -> SVector<f64, N> {
    let mut q = *tau;
    for i in 0..N - 1 {
        q[i] -= tau[i + 1];
    }
    q
}
