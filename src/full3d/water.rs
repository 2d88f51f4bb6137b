//! Water on one segment: buoyancy and strip-theory drag per body axis
//! (Model W of benchmarks.md, extended to 3D), with closed-form integrals.
//!
//! Along the segment (`xi` from `-c` to `l - c` about the CoM) the body-frame
//! velocity components normal to the axis are affine in `xi`:
//! `u_y = v_y + omega_z xi`, `u_z = v_z - omega_y xi`.  Each gets Model W's
//! quadratic drag per unit length `f = -1/2 rho C_d (2 r) |u| u` (per body
//! axis, so the sagittal restriction is exactly Model W's), and no axial drag.

use nalgebra::Vector3;

/// Water parameters of one segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentWater {
    /// Buoyancy `rho_w V g` (N), acting in +y at the CoM (the centre of buoyancy).
    pub buoyancy: f64,
    /// Drag factor `1/2 rho_w C_d 2 r` (kg/m^2).
    pub drag: f64,
}

/// `int_{x0}^{x1} |a + b x| (a + b x) dx` and `int_{x0}^{x1} x |a + b x| (a + b x) dx`,
/// exactly: split at the root of `a + b x` if it lies inside, and integrate
/// the polynomial `sign * (a + b x)^2` (times `x`) on each piece.
#[inline]
pub fn signed_square_integrals(a: f64, b: f64, x0: f64, x1: f64) -> (f64, f64) {
    let piece = |lo: f64, hi: f64| -> (f64, f64) {
        let mid = a + b * 0.5 * (lo + hi);
        let s = if mid >= 0.0 { 1.0 } else { -1.0 };
        let d1 = hi - lo;
        let d2 = hi * hi - lo * lo;
        let d3 = hi * hi * hi - lo * lo * lo;
        let d4 = d2 * (hi * hi + lo * lo);
        let i0 = a * a * d1 + a * b * d2 + b * b * d3 / 3.0;
        let i1 = a * a * d2 / 2.0 + 2.0 * a * b * d3 / 3.0 + b * b * d4 / 4.0;
        (s * i0, s * i1)
    };
    if b != 0.0 {
        let root = -a / b;
        if root > x0 && root < x1 {
            let (p0, p1) = piece(x0, root);
            let (q0, q1) = piece(root, x1);
            return (p0 + q0, p1 + q1);
        }
    }
    piece(x0, x1)
}

/// Drag force and torque about the CoM, body frame, on a segment spanning
/// `xi` in `[-com, length - com]`.
#[inline]
pub fn drag_wrench(
    drag: f64,
    com: f64,
    length: f64,
    v: &Vector3<f64>,
    w: &Vector3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let (x0, x1) = (-com, length - com);
    let (fy0, fy1) = signed_square_integrals(v.y, w.z, x0, x1);
    let (fz0, fz1) = signed_square_integrals(v.z, -w.y, x0, x1);
    // force per length f = -drag |u| u on each transverse axis; torque of a
    // force f_y e_y at xi e_x is xi f_y e_z, of f_z e_z is -xi f_z e_y
    let force = Vector3::new(0.0, -drag * fy0, -drag * fz0);
    let torque = Vector3::new(0.0, drag * fz1, -drag * fy1);
    (force, torque)
}
