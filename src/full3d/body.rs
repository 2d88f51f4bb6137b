//! One leg segment as a rigid body in SE(3) with the Kirchhoff added mass of
//! a slender cylinder, and its body-frame Newton-Euler-Kirchhoff equations
//! (the paper's equation (1), with water equation (5)).
//!
//! Body frame: origin at the centre of mass, `x` along the segment from the
//! proximal to the distal joint, `z` the hinge (medio-lateral) axis, `y = z x x`
//! (in the sagittal plane, normal to the segment: Model W's `n_i`).  The
//! segment occupies `xi = s - c` in `[-c, l - c]` along `x`.
//!
//! With the generalised velocity `V = (v, omega)` in the body frame and the
//! constant 6x6 mass matrix `M6 = M_dry + M_added`, the impulses are
//! `(p, pi) = M6 V` and Kirchhoff's equations read
//!
//! ```text
//! p'  = F + p x omega
//! pi' = T + pi x omega + p x v
//! ```
//!
//! `F`, `T` are the body-frame external force and torque about the CoM
//! (gravity, buoyancy, drag, joint couplings, muscles).  For a dry body
//! (`M6 = diag(m, m, m, I)`) these are Newton's and Euler's equations; the
//! `p x v` term with an anisotropic added mass is the Munk moment.

use nalgebra::{Matrix3, Matrix6, Quaternion, UnitQuaternion, Vector3, Vector6};

/// Mass properties of one segment.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyProps {
    /// Length, proximal to distal joint (m).
    pub length: f64,
    /// Mass (kg).
    pub mass: f64,
    /// Distance of the CoM from the proximal joint along the segment (m).
    pub com: f64,
    /// Principal moments of inertia about the CoM in body axes
    /// (longitudinal `x`, antero-posterior `y`, hinge `z`) (kg m^2).
    pub inertia: Vector3<f64>,
    /// Added-mass matrix in body axes about the CoM (zero in air).
    pub added: Matrix6<f64>,
    /// Total generalised mass `M_dry + M_added`.
    pub m6: Matrix6<f64>,
    /// Its inverse.
    pub m6_inv: Matrix6<f64>,
}

impl BodyProps {
    /// A dry body; `None` if its mass matrix is not positive definite.
    pub fn new(length: f64, mass: f64, com: f64, inertia: Vector3<f64>) -> Option<Self> {
        Self::with_added_mass(length, mass, com, inertia, Matrix6::zeros())
    }

    /// A body with an added-mass matrix; `None` if `M6` is not positive definite.
    pub fn with_added_mass(
        length: f64,
        mass: f64,
        com: f64,
        inertia: Vector3<f64>,
        added: Matrix6<f64>,
    ) -> Option<Self> {
        let mut m6 = added;
        for i in 0..3 {
            m6[(i, i)] += mass;
            m6[(i + 3, i + 3)] += inertia[i];
        }
        let m6_inv = m6.cholesky()?.inverse();
        Some(Self {
            length,
            mass,
            com,
            inertia,
            added,
            m6,
            m6_inv,
        })
    }

    /// Offset of the proximal joint from the CoM, body frame.
    pub fn proximal(&self) -> Vector3<f64> {
        Vector3::new(-self.com, 0.0, 0.0)
    }

    /// Offset of the distal joint from the CoM, body frame.
    pub fn distal(&self) -> Vector3<f64> {
        Vector3::new(self.length - self.com, 0.0, 0.0)
    }

    /// Impulses `(p, pi) = M6 (v, omega)` (body frame).
    #[inline]
    pub fn impulses(&self, v: &Vector3<f64>, w: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
        let pv = self.m6 * Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z);
        (pv.fixed_rows::<3>(0).into(), pv.fixed_rows::<3>(3).into())
    }

    /// Kirchhoff right-hand sides `(p', pi')` for body-frame velocities and
    /// external force and torque (body frame, torque about the CoM).
    #[inline]
    pub fn impulse_rates(
        &self,
        v: &Vector3<f64>,
        w: &Vector3<f64>,
        force: &Vector3<f64>,
        torque: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let (p, pi) = self.impulses(v, w);
        (force + p.cross(w), torque + pi.cross(w) + p.cross(v))
    }

    /// Body-frame accelerations `(v', omega') = M6^-1 (p', pi')`.
    #[inline]
    pub fn accelerations(
        &self,
        v: &Vector3<f64>,
        w: &Vector3<f64>,
        force: &Vector3<f64>,
        torque: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let (dp, dpi) = self.impulse_rates(v, w, force, torque);
        let a = self.m6_inv * Vector6::new(dp.x, dp.y, dp.z, dpi.x, dpi.y, dpi.z);
        (a.fixed_rows::<3>(0).into(), a.fixed_rows::<3>(3).into())
    }

    /// Kinetic energy of body and entrained fluid, `1/2 V^T M6 V`.
    pub fn kinetic_energy(&self, v: &Vector3<f64>, w: &Vector3<f64>) -> f64 {
        let (p, pi) = self.impulses(v, w);
        0.5 * (p.dot(v) + pi.dot(w))
    }
}

/// Added-mass matrix of a slender circular cylinder along the body `x` axis
/// from `xi = -com` to `xi = length - com`, by strip theory: transverse added
/// mass `mu` per unit length (`C_a rho pi r^2`) on the normal velocity
/// `u(xi) = v + omega x (xi e_x)`, i.e. the kinetic energy
/// `T_a = 1/2 mu int [(v_y + omega_z xi)^2 + (v_z - omega_y xi)^2] dxi`,
/// plus an axial added mass `axial` (kg) on `v_x` (zero for the slender body
/// of Model W).  A circular section entrains no fluid in roll.
pub fn cylinder_added_mass(length: f64, com: f64, mu: f64, axial: f64) -> Matrix6<f64> {
    let (a, b) = (-com, length - com);
    let l0 = b - a;
    let l1 = (b * b - a * a) / 2.0;
    let l2 = (b * b * b - a * a * a) / 3.0;
    let mut m = Matrix6::zeros();
    // indices: 0 vx, 1 vy, 2 vz, 3 wx, 4 wy, 5 wz
    m[(0, 0)] = axial;
    m[(1, 1)] = mu * l0;
    m[(2, 2)] = mu * l0;
    m[(1, 5)] = mu * l1;
    m[(5, 1)] = mu * l1;
    m[(2, 4)] = -mu * l1;
    m[(4, 2)] = -mu * l1;
    m[(4, 4)] = mu * l2;
    m[(5, 5)] = mu * l2;
    m
}

/// Pose and body-frame velocities of one segment: a point of SE(3) x se(3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyState {
    /// CoM position in the world frame.
    pub x: Vector3<f64>,
    /// Orientation, body to world (unit up to integration round-off;
    /// renormalised after every step).
    pub q: Quaternion<f64>,
    /// CoM velocity in body axes.
    pub v: Vector3<f64>,
    /// Angular velocity in body axes.
    pub w: Vector3<f64>,
}

impl BodyState {
    /// The rotation matrix of the normalised orientation.
    #[inline]
    pub fn rotation(&self) -> Matrix3<f64> {
        UnitQuaternion::new_normalize(self.q)
            .to_rotation_matrix()
            .into_inner()
    }
}

/// Time derivative of a [`BodyState`] (the quaternion part is `1/2 q (0, omega)`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyRate {
    /// `x' = R v`.
    pub dx: Vector3<f64>,
    /// `q' = 1/2 q (0, omega)`.
    pub dq: Quaternion<f64>,
    /// `v'`.
    pub dv: Vector3<f64>,
    /// `omega'`.
    pub dw: Vector3<f64>,
}

impl Default for BodyRate {
    fn default() -> Self {
        Self {
            dx: Vector3::zeros(),
            dq: Quaternion::new(0.0, 0.0, 0.0, 0.0),
            dv: Vector3::zeros(),
            dw: Vector3::zeros(),
        }
    }
}

/// Quaternion kinematics `q' = 1/2 q (0, omega_body)`.
#[inline]
pub fn quaternion_rate(q: &Quaternion<f64>, w: &Vector3<f64>) -> Quaternion<f64> {
    q * Quaternion::from_imag(*w) * 0.5
}
