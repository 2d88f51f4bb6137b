//! Closed-form strip integrals of quadratic drag along one segment.
//!
//! Along a rigid segment the normal velocity is affine in arc length:
//! `v(s) = v0 + (v1 - v0) s / l`, `s in [0, l]`. Quadratic drag needs
//!
//! ```text
//! I0 = int_0^l |v| v ds,      I1 = int_0^l s |v| v ds,      I3 = int_0^l |v|^3 ds.
//! ```
//!
//! With `t = s / l` and no sign change (`v0 v1 >= 0`, sign `sigma`) the
//! integrands are polynomials: `int_0^1 v^2 dt = (v0^2 + v0 v1 + v1^2) / 3`,
//! `int_0^1 t v^2 dt = (v0^2 + 2 v0 v1 + 3 v1^2) / 12`.  With a sign change
//! the root `t* = v0 / (v0 - v1)` splits the segment into two pieces on
//! which `v` is linear and vanishes at one end, and each piece is again a
//! polynomial (`int_0^t* v^2 = t* v0^2 / 3`, `int_0^t* t v^2 = t*^2 v0^2 / 12`,
//! `int_t*^1 v^2 = (1 - t*) v1^2 / 3`,
//! `int_t*^1 t v^2 = (1 - t*) v1^2 (t* / 3 + (1 - t*) / 4)`).
//! Every form is free of cancellation (no division by `v1 - v0` unless the
//! signs differ, where `|v1 - v0| = |v0| + |v1|`), and the formulas are
//! generic over the scalar so that dual numbers differentiate them exactly.

use num_dual::DualNum;

/// `(I0, I1)` for `v` running linearly from `v0` at `s = 0` to `v1` at `s = l`.
#[inline]
pub fn drag_moments<T: DualNum<f64> + Copy>(v0: T, v1: T, l: f64) -> (T, T) {
    let (a, b) = (v0.re(), v1.re());
    if a * b >= 0.0 {
        // one sign on the whole segment
        let sigma = if a + b >= 0.0 { 1.0 } else { -1.0 };
        let i0 = (v0 * v0 + v0 * v1 + v1 * v1) * (sigma * l / 3.0);
        let i1 = (v0 * v0 + v0 * v1 * 2.0 + v1 * v1 * 3.0) * (sigma * l * l / 12.0);
        (i0, i1)
    } else {
        let (s0, s1) = (a.signum(), b.signum());
        let ts = v0 / (v0 - v1);
        let rest = -ts + 1.0;
        let (p0, p1) = (v0 * v0 * s0, v1 * v1 * s1);
        let i0 = (p0 * ts + p1 * rest) * (l / 3.0);
        let i1 = (p0 * ts * ts / 12.0 + p1 * rest * (ts / 3.0 + rest / 4.0)) * (l * l);
        (i0, i1)
    }
}

/// `I3 = int_0^l |v|^3 ds` (the drag's dissipated power per unit drag
/// coefficient).
pub fn abs_cube_integral(v0: f64, v1: f64, l: f64) -> f64 {
    // int_0^1 |v|^3 dt: piecewise cubic; with a sign change each piece
    // vanishes at the root, int_0^t* |v0 (1 - t/t*)|^3 = t* |v0|^3 / 4.
    if v0 * v1 >= 0.0 {
        let (a, b) = (v0.abs(), v1.abs());
        l * (a * a * a + a * a * b + a * b * b + b * b * b) / 4.0
    } else {
        let ts = v0 / (v0 - v1);
        l * (ts * v0.abs().powi(3) + (1.0 - ts) * v1.abs().powi(3)) / 4.0
    }
}
