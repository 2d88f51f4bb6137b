//! Flexible joints: viscoelastic couplings between adjacent segments (or the
//! pelvis and the thigh) that allow the small translations and off-axis
//! rotations of real joints, with the hinge rotation driven by muscle torques.
//!
//! Joint `j` joins a parent frame `P` (pelvis or the proximal segment) at its
//! attachment point `p_P` (the parent's distal end; the hip centre for the
//! pelvis) to the child segment `C` at its proximal end `p_C`:
//!
//! - translation: `d = p_C - p_P` (world), spring and damper
//!   `F_C = -k_t d - c_t d'` on the child at `p_C`, `-F_C` on the parent at
//!   `p_P` (potential `1/2 k_t |d|^2`);
//! - off-axis rotation: the hinge axes `z_P`, `z_C` are held parallel by the
//!   couple `T_C = k_r z_C x z_P` (potential `k_r (1 - z_C . z_P)`, i.e.
//!   `1/2 k_r theta^2` for a small tilt `theta`) and the damper
//!   `-c_r (omega_C - omega_P)_perp` on the relative angular velocity normal
//!   to the axis;
//! - hinge: the angle `q = atan2(x_C . y_P, x_C . x_P)` of the child's axis in
//!   the parent's sagittal plane (in the planar case `q = phi_C - phi_P`); a
//!   torque `tau` about the hinge acts as the couple `tau g` on the child and
//!   `-tau g` on the parent with `g = dq/dtheta_C = x_C x (c y_P - s x_P) / (s^2 + c^2)`,
//!   so that its power is exactly `tau q'` (in the planar case `g = z`).
//!   `tau` is the muscle torque plus the passive `-k_h (q - rest) - c_h q'`.

use super::dynamics::SEGMENTS;
use crate::model::TorqueConvention;
use crate::torque::TorqueLaw;
use nalgebra::{Matrix3, Vector3};

/// Stiffness and damping of one flexible joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coupling {
    /// Translational stiffness `k_t`, all three directions (N/m).
    pub translation_stiffness: f64,
    /// Translational damping `c_t` (N s/m).
    pub translation_damping: f64,
    /// Rotational stiffness off the hinge axis `k_r` (N m/rad).
    pub off_axis_stiffness: f64,
    /// Rotational damping off the hinge axis `c_r` (N m s/rad).
    pub off_axis_damping: f64,
    /// Passive hinge stiffness `k_h` (N m/rad).
    pub hinge_stiffness: f64,
    /// Passive hinge damping `c_h` (N m s/rad).
    pub hinge_damping: f64,
    /// Hinge angle at which the passive hinge spring is relaxed (rad).
    pub hinge_rest: f64,
}

/// The parent side of a joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Parent {
    /// The fixed (tethered) pelvis: the hip centre in the world and the
    /// pelvis axes (columns `x_P, y_P, z_P`).
    Pelvis {
        /// Hip centre (world).
        hip: Vector3<f64>,
        /// Pelvis orientation (world).
        axes: Matrix3<f64>,
    },
    /// Another segment, by body index, attached at its distal end.
    Segment(usize),
}

/// How a joint turns: the coordinates its muscles and springs act on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum JointKind {
    /// One axis, the hinge `z` (the planar joint); the off-axis coupling
    /// holds the hinge axes parallel.
    #[default]
    Hinge,
    /// Two axes, the parent's `z` then the child's `x` (the ankle's
    /// flexion and inversion): relative rotation `Rz(a) Rx(b)`; the off-axis
    /// coupling holds the third rotation (`x_C . z_P = 0`, potential
    /// `1/2 k_r (x_C . z_P)^2`).
    Universal,
    /// Three axes (the hip's flexion, adduction and rotation): relative
    /// rotation `Rz(a) Ry(b) Rx(c)`, no off-axis coupling.
    Ball,
}

impl JointKind {
    /// Number of coordinates.
    pub fn coordinates(self) -> usize {
        match self {
            JointKind::Hinge => 1,
            JointKind::Universal => 2,
            JointKind::Ball => 3,
        }
    }
}

/// A joint's coordinates and, per coordinate `k`, the vector `r_k` (world)
/// with `q_k' = r_k . (omega_C - omega_P)`: the rows of `U^-1` for the
/// coordinates' axes `U`. A couple `sum tau_k r_k` on the child (minus it on
/// the parent) then has the power `sum tau_k q_k'` exactly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointAngles {
    /// The coordinates (rad); unused entries zero.
    pub angles: [f64; 3],
    /// The rate vectors `r_k`; unused entries zero.
    pub rates: [Vector3<f64>; 3],
}

/// The coordinates of a joint of `kind` between parent and child frames
/// (columns are the body axes in world coordinates).
pub fn joint_angles(kind: JointKind, parent: &Matrix3<f64>, child: &Matrix3<f64>) -> JointAngles {
    let zero = Vector3::zeros();
    let col = |m: &Matrix3<f64>, i: usize| -> Vector3<f64> { m.column(i).into() };
    let (angles, axes) = match kind {
        JointKind::Hinge => {
            let (q, g) = hinge(parent, child);
            return JointAngles {
                angles: [q, 0.0, 0.0],
                rates: [g, zero, zero],
            };
        }
        JointKind::Universal => {
            let (xc, zc, zp) = (col(child, 0), col(child, 2), col(parent, 2));
            let a = xc.dot(&col(parent, 1)).atan2(xc.dot(&col(parent, 0)));
            let y1 = col(parent, 1) * a.cos() - col(parent, 0) * a.sin();
            let b = (-zc.dot(&y1)).atan2(zc.dot(&zp));
            let n = zp.cross(&xc).try_normalize(1e-12).unwrap_or(y1.cross(&zp));
            ([a, b, 0.0], [zp, xc, n])
        }
        JointKind::Ball => {
            let r = parent.transpose() * child;
            let a = r[(1, 0)].atan2(r[(0, 0)]);
            let b = (-r[(2, 0)]).clamp(-1.0, 1.0).asin();
            let c = r[(2, 1)].atan2(r[(2, 2)]);
            let y2 = col(parent, 1) * a.cos() - col(parent, 0) * a.sin();
            ([a, b, c], [col(parent, 2), y2, col(child, 0)])
        }
    };
    let u = Matrix3::from_columns(&axes);
    let inv = u.try_inverse().unwrap_or_else(Matrix3::zeros);
    let rows: [Vector3<f64>; 3] = std::array::from_fn(|k| inv.row(k).transpose());
    let mut rates = [zero; 3];
    rates[..kind.coordinates()].copy_from_slice(&rows[..kind.coordinates()]);
    JointAngles { angles, rates }
}

/// One joint of the model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Joint {
    /// The parent.
    pub parent: Parent,
    /// Child body index.
    pub child: usize,
    /// Parent attachment offset from the parent's CoM, parent body frame
    /// (unused for the pelvis).
    pub parent_offset: Vector3<f64>,
    /// Child attachment offset from the child's CoM, child body frame.
    pub child_offset: Vector3<f64>,
    /// Stiffness and damping.
    pub coupling: Coupling,
    /// Its axes.
    pub kind: JointKind,
    /// Passive `(stiffness, damping)` of the second and third coordinates
    /// (relaxed at zero; the first one's are the coupling's hinge terms).
    pub extra_springs: [(f64, f64); 2],
}

/// Hinge angle `q` and hinge couple axis `g` of a child frame relative to a
/// parent frame (columns are the body axes in world coordinates).
#[inline]
pub fn hinge(parent: &Matrix3<f64>, child: &Matrix3<f64>) -> (f64, Vector3<f64>) {
    let xp = parent.column(0);
    let yp = parent.column(1);
    let xc: Vector3<f64> = child.column(0).into();
    let s = xc.dot(&yp);
    let c = xc.dot(&xp);
    let q = s.atan2(c);
    let rho2 = s * s + c * c;
    let g = xc.cross(&(yp * c - xp * s)) / rho2;
    (q, g)
}

/// Off-plane angles of a segment frame relative to the world sagittal plane
/// (`x`-`y`): the tilt of the long axis out of the plane, `asin(x_b . z)`,
/// and the roll of the hinge axis about the long axis, `atan2(y_b . z, z_b . z)`.
#[inline]
pub fn off_plane_angles(r: &Matrix3<f64>) -> (f64, f64) {
    let tilt = r[(2, 0)].clamp(-1.0, 1.0).asin();
    let roll = r[(2, 1)].atan2(r[(2, 2)]);
    (tilt, roll)
}

/// Hinge torques (joint convention) of every leg at time `t`, leg `k`
/// following `laws[k]` in convention `conv`.
pub fn hinge_torques(
    laws: &[TorqueLaw<SEGMENTS>],
    conv: TorqueConvention,
    t: f64,
    tau: &mut [f64],
) {
    for (leg, law) in laws.iter().enumerate() {
        let tl = law.at(t);
        for j in 0..SEGMENTS {
            tau[SEGMENTS * leg + j] = match conv {
                TorqueConvention::Joint => tl[j],
                // absolute T_i: tau_j = sum_{k >= j} T_k, so that Q_i = tau_i - tau_{i+1} = T_i
                TorqueConvention::Absolute => (j..SEGMENTS).map(|k| tl[k]).sum(),
            };
        }
    }
}
