//! An equation-(7) schedule a person or a device can follow: per joint
//! `tau_i(t) = b_i + A_i cos(omega t - tau_i)` fitted to the optimal
//! schedule. The constant `b_i` (equation (7) has none) is the steady torque
//! that holds a joint away from its spring's rest, e.g. the knee flexed.
//!
//! With `omega` the kick's, `b + A cos(omega t - tau) = b + a cos(omega t) +
//! c sin(omega t)` with `a = A cos tau`, `c = A sin tau`: a linear
//! least-squares problem in `(b, a, c)`, solved exactly with the scheme's
//! quadrature weights (the `L2([0, T])` projection onto the mean and the
//! first harmonic).

use crate::torque::CosineTorque;
use nalgebra::{Matrix3, SVector, Vector3};

/// The first-harmonic fit of torques `tau[p]` at times `t[p]` with weights `w[p]`.
pub fn fit_mean_and_first_harmonic<const N: usize>(
    t: &[f64],
    w: &[f64],
    tau: &[SVector<f64, N>],
    omega: f64,
) -> CosineTorque<N> {
    let mut amplitude = SVector::zeros();
    let mut delay = SVector::zeros();
    let mut offset = SVector::zeros();
    for i in 0..N {
        let mut g = Matrix3::zeros();
        let mut r = Vector3::zeros();
        for p in 0..t.len() {
            let (s, c) = (omega * t[p]).sin_cos();
            let v = Vector3::new(1.0, c, s);
            g += v * v.transpose() * w[p];
            r += v * (w[p] * tau[p][i]);
        }
        let bac = g.lu().solve(&r).unwrap_or_else(Vector3::zeros);
        offset[i] = bac[0];
        amplitude[i] = bac[1].hypot(bac[2]);
        // A cos(omega (t - d)): omega d = atan2(c, a)
        delay[i] = bac[2].atan2(bac[1]) / omega;
    }
    CosineTorque {
        amplitude,
        omega: SVector::repeat(omega),
        delay,
        offset,
    }
}
