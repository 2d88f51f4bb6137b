//! An inverse-dynamics start for fits far from any given guess: the
//! recorded angles (with unobserved joints held at their start angle) are
//! differentiated numerically, the torques that produce them are computed
//! by inverse dynamics, and each joint's torque is fitted by linear least
//! squares with `sum_k alpha_k cos(k omega t) + beta_k sin(k omega t) (+ b)`,
//! giving `A_k = hypot(alpha_k, beta_k)`, `d_k = atan2(beta_k, alpha_k) / (k omega)`.
//! This only chooses the start; the fit itself uses exact sensitivities.

use super::setup::{theta, AngleKind, FitSetup};
use crate::model::{PlanarChain, TorqueConvention, NSEG};
use nalgebra::{DMatrix, DVector, SVector};

type V4 = SVector<f64, NSEG>;

/// Numerical derivative of `y(t)`: central differences inside, one-sided at the ends.
fn gradient(t: &[f64], y: &[f64]) -> Vec<f64> {
    let n = t.len();
    (0..n)
        .map(|k| {
            let (a, b) = if k == 0 {
                (0, 1)
            } else if k == n - 1 {
                (n - 2, n - 1)
            } else {
                (k - 1, k + 1)
            };
            (y[b] - y[a]) / (t[b] - t[a])
        })
        .collect()
}

/// The recorded absolute angles of every segment per sample.
pub fn recorded_angles(setup: &FitSetup) -> Vec<V4> {
    let n = setup.times.len();
    let th = &setup.theta0;
    let pelvis = setup.chain.pelvis_angle;
    let start_q = V4::from_fn(|i, _| th[theta::Q0 + i]);
    (0..n)
        .map(|k| {
            let mut phi = V4::zeros();
            for j in 0..NSEG {
                let col = setup.columns.iter().find(|c| c.joint == j);
                let prev = if j == 0 { pelvis } else { phi[j - 1] };
                phi[j] = match col {
                    Some(c) => {
                        let v = (c.target[k] - c.offset) / c.sign;
                        match c.angle {
                            AngleKind::Absolute => v,
                            AngleKind::Relative => prev + v,
                        }
                    }
                    None => prev + start_q[j],
                };
            }
            phi
        })
        .collect()
}

/// The start `p` with torque parameters (and the initial state, when free)
/// from inverse dynamics of the recording.
pub fn inverse_dynamics_start(setup: &FitSetup) -> Vec<f64> {
    let mut p: Vec<f64> = setup.free.iter().map(|f| f.start).collect();
    let t = &setup.times;
    let n = t.len();
    let phi = recorded_angles(setup);
    let col = |j: usize, v: &[V4]| -> Vec<f64> { v.iter().map(|x| x[j]).collect() };
    let mut w = vec![V4::zeros(); n];
    let mut a = vec![V4::zeros(); n];
    for j in 0..NSEG {
        let wj = gradient(t, &col(j, &phi));
        let aj = gradient(t, &wj);
        for k in 0..n {
            w[k][j] = wj[k];
            a[k][j] = aj[k];
        }
    }
    let chain = &setup.chain;
    // torques in the problem's convention per sample
    let tau: Vec<V4> = (0..n)
        .map(|k| {
            let q = chain.residual(&phi[k], &w[k], &a[k], &V4::zeros());
            match setup.convention {
                TorqueConvention::Absolute => q,
                TorqueConvention::Joint => {
                    let mut tau = q;
                    for i in (0..NSEG - 1).rev() {
                        tau[i] = q[i] + tau[i + 1];
                    }
                    tau
                }
            }
        })
        .collect();
    for j in 0..NSEG {
        let tj: Vec<f64> = tau.iter().map(|v| v[j]).collect();
        fit_joint_harmonics(setup, j, t, &tj, &mut p);
    }
    let free_of = |i: usize| setup.free.iter().position(|f| f.indices.contains(&i));
    let clamp = |k: usize, v: f64| v.clamp(setup.free[k].lower, setup.free[k].upper);
    let q0 = chain.relative_angles(&phi[0]);
    let dq0 = PlanarChain::<NSEG>::relative_rates(&w[0]);
    for j in 0..NSEG {
        if let Some(k) = free_of(theta::Q0 + j) {
            p[k] = clamp(k, q0[j]);
        }
        if let Some(k) = free_of(theta::DQ0 + j) {
            p[k] = clamp(k, dq0[j]);
        }
    }
    p
}

/// Fit joint `j`'s torque samples `tau` by linear least squares with
/// `b + sum_k alpha_k cos(k omega t) + beta_k sin(k omega t)` and set the
/// free fundamental amplitude `hypot(alpha_1, beta_1)`, its delay
/// `atan2(beta_1, alpha_1) / omega` (moved into its bounds by whole
/// periods), the higher harmonics' coefficients and the offset in `p`.
fn fit_joint_harmonics(setup: &FitSetup, j: usize, t: &[f64], tau: &[f64], p: &mut [f64]) {
    let th = &setup.theta0;
    let free_of = |i: usize| setup.free.iter().position(|f| f.indices.contains(&i));
    let clamp = |i: usize, v: f64| v.clamp(setup.free[i].lower, setup.free[i].upper);
    let om = th[theta::OMEGA + j];
    let kh = setup.harmonics;
    if free_of(theta::AMP + j).is_none() || om == 0.0 {
        return;
    }
    let off = free_of(theta::OFFSET + j);
    let fixed_b = th[theta::OFFSET + j];
    // columns [cos(k w t), sin(k w t)] for k = 1..K, then the constant if free
    let nc = 2 * kh + usize::from(off.is_some());
    let a = DMatrix::from_fn(t.len(), nc, |r, c| {
        if c == 2 * kh {
            1.0
        } else {
            let (s, co) = ((c / 2 + 1) as f64 * om * t[r]).sin_cos();
            if c % 2 == 0 {
                co
            } else {
                s
            }
        }
    });
    let b = DVector::from_fn(t.len(), |r, _| {
        tau[r] - if off.is_some() { 0.0 } else { fixed_b }
    });
    let Ok(sol) = a.svd(true, true).solve(&b, 1e-12) else {
        return;
    };
    let (al, be) = (sol[0], sol[1]);
    if let Some(i) = free_of(theta::AMP + j) {
        p[i] = clamp(i, al.hypot(be));
    }
    if let Some(i) = free_of(theta::DELAY + j) {
        let f = &setup.free[i];
        let period = 2.0 * std::f64::consts::PI / om.abs();
        let mut d = be.atan2(al) / om;
        while d < f.lower && d + period <= f.upper {
            d += period;
        }
        while d > f.upper && d - period >= f.lower {
            d -= period;
        }
        p[i] = clamp(i, d);
    }
    for k in 2..=kh {
        for (at, v) in [
            (theta::cosine(k, j), sol[2 * (k - 1)]),
            (theta::sine(k, j), sol[2 * (k - 1) + 1]),
        ] {
            if let Some(i) = free_of(at) {
                p[i] = clamp(i, v);
            }
        }
    }
    if let Some(i) = off {
        p[i] = clamp(i, sol[2 * kh]);
    }
}

/// First guesses of the multiple-shooting start states (8 per interval
/// after the first): the recorded angles at each interval's first sample
/// and their numerical rates.
pub fn shooting_states(setup: &FitSetup) -> Vec<f64> {
    if setup.shooting.len() < 2 {
        return Vec::new();
    }
    let phi = recorded_angles(setup);
    let t = &setup.times;
    let mut w = vec![V4::zeros(); t.len()];
    for j in 0..NSEG {
        let col: Vec<f64> = phi.iter().map(|x| x[j]).collect();
        for (k, v) in gradient(t, &col).into_iter().enumerate() {
            w[k][j] = v;
        }
    }
    let mut out = Vec::new();
    for &(a, _) in &setup.shooting[1..] {
        out.extend(phi[a].iter());
        out.extend(w[a].iter());
    }
    out
}
