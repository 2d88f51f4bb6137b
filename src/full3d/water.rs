//! Water on one segment: buoyancy and strip-theory drag per body axis
//! (Model W of benchmarks.md, extended to 3D), with closed-form integrals.
//!
//! Along the segment (`xi` from `-c` to `l - c` about the CoM) the body-frame
//! velocity components normal to the axis are affine in `xi`:
//! `u_y = v_y + omega_z xi`, `u_z = v_z - omega_y xi`.  Each gets Model W's
//! quadratic drag per unit length `f = -1/2 rho C_d (2 r) |u| u` (per body
//! axis, so the sagittal restriction is exactly Model W's), and no axial drag.
//! The integrals are the planar model's closed forms,
//! [`crate::model::water::strip::drag_moments`].

use crate::model::water::strip::drag_moments;
use nalgebra::{Scalar, Vector3};
use num_dual::DualNum;

/// Water parameters of one segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentWater {
    /// Buoyancy `rho_w V g` (N), acting in +y at the CoM (the centre of buoyancy).
    pub buoyancy: f64,
    /// Drag factor `1/2 rho_w C_d 2 r` (kg/m^2).
    pub drag: f64,
}

/// Drag force and torque about the CoM, body frame, on a segment spanning
/// `xi` in `[-com, length - com]`; generic over the scalar, so that dual
/// numbers differentiate it exactly (the 3D collocation, [`crate::leg3d`]).
#[inline]
pub fn drag_wrench<T: DualNum<f64> + Copy + Scalar>(
    drag: f64,
    com: f64,
    length: f64,
    v: &Vector3<T>,
    w: &Vector3<T>,
) -> (Vector3<T>, Vector3<T>) {
    // u(xi) = a + b xi runs from a - b c at the proximal end (s = 0) to
    // a + b (l - c) at the distal end; int xi |u| u = I1 - c I0 with s = xi + c
    let moments = |a: T, b: T| -> (T, T) {
        let (i0, i1) = drag_moments(a - b * com, a + b * (length - com), length);
        (i0, i1 - i0 * com)
    };
    let (fy0, fy1) = moments(v.y, w.z);
    let (fz0, fz1) = moments(v.z, -w.y);
    // force per length f = -drag |u| u on each transverse axis; torque of a
    // force f_y e_y at xi e_x is xi f_y e_z, of f_z e_z is -xi f_z e_y
    let zero = T::zero();
    let force = Vector3::new(zero, fy0 * (-drag), fz0 * (-drag));
    let torque = Vector3::new(zero, fz1 * drag, fy1 * (-drag));
    (force, torque)
}
