//! Forward simulation of the leg under a torque schedule.

use crate::integrate::{
    dopri5::Dopri5Settings, rk4::rk4_solve, Dopri5, IntegrationError, Ode, StepStats,
};
use crate::model::{PlanarChain, TorqueConvention};
use crate::torque::TorqueLaw;
use nalgebra::{SVector, SVector as V};

/// The leg under a torque law as a first-order system in `x = (phi, phi')`.
/// `D` must equal `2 N`.
pub struct LegOde<'a, const N: usize, const D: usize> {
    /// The chain.
    pub chain: &'a PlanarChain<N>,
    /// The torque schedule.
    pub law: &'a TorqueLaw<N>,
    /// How the schedule's torques act.
    pub convention: TorqueConvention,
}

impl<'a, const N: usize, const D: usize> LegOde<'a, N, D> {
    /// Wrap a chain and a law; panics at construction if `D != 2 N`.
    pub fn new(
        chain: &'a PlanarChain<N>,
        law: &'a TorqueLaw<N>,
        convention: TorqueConvention,
    ) -> Self {
        assert_eq!(D, 2 * N, "state dimension must be twice the segment count");
        Self {
            chain,
            law,
            convention,
        }
    }
}

/// Split a state into angles and rates.
#[inline]
pub fn split<const N: usize, const D: usize>(
    x: &SVector<f64, D>,
) -> (SVector<f64, N>, SVector<f64, N>) {
    (
        SVector::from_fn(|i, _| x[i]),
        SVector::from_fn(|i, _| x[N + i]),
    )
}

/// Join angles and rates into a state.
#[inline]
pub fn join<const N: usize, const D: usize>(
    phi: &SVector<f64, N>,
    dphi: &SVector<f64, N>,
) -> SVector<f64, D> {
    SVector::from_fn(|i, _| if i < N { phi[i] } else { dphi[i - N] })
}

impl<const N: usize, const D: usize> Ode<D> for LegOde<'_, N, D> {
    #[inline]
    fn rhs(&self, t: f64, x: &V<f64, D>) -> V<f64, D> {
        let (phi, dphi) = split::<N, D>(x);
        let q = PlanarChain::<N>::generalized_force(&self.law.at(t), self.convention);
        let acc = self
            .chain
            .accelerations(&phi, &dphi, &q)
            .unwrap_or_else(|| SVector::repeat(f64::NAN));
        join(&dphi, &acc)
    }
}

/// Which integrator a simulation uses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// Fixed-step RK4 with step `h` (s).
    Rk4 {
        /// Step size.
        step: f64,
    },
    /// Adaptive Dormand-Prince 5(4).
    Adaptive(Dopri5Settings),
}

/// A sampled trajectory.
#[derive(Debug, Clone)]
pub struct Trajectory<const N: usize> {
    /// Sample times (s).
    pub t: Vec<f64>,
    /// Absolute angles per sample (rad).
    pub phi: Vec<[f64; N]>,
    /// Angular rates per sample (rad/s).
    pub dphi: Vec<[f64; N]>,
    /// Torques of the schedule per sample, in its convention.
    pub torque: Vec<[f64; N]>,
    /// Integrator work (adaptive only).
    pub stats: StepStats,
}

/// Simulate from `(phi0, dphi0)` at `t = t_out[0]`... through the sorted
/// output times (the first output time may equal the start time).
#[allow(clippy::too_many_arguments)]
pub fn simulate<const N: usize, const D: usize>(
    chain: &PlanarChain<N>,
    law: &TorqueLaw<N>,
    convention: TorqueConvention,
    t0: f64,
    phi0: SVector<f64, N>,
    dphi0: SVector<f64, N>,
    t_out: &[f64],
    method: Method,
) -> Result<Trajectory<N>, IntegrationError> {
    let ode = LegOde::<N, D>::new(chain, law, convention);
    let x0 = join::<N, D>(&phi0, &dphi0);
    let (xs, stats) = match method {
        Method::Rk4 { step } => (rk4_solve(&ode, t0, x0, step, t_out), StepStats::default()),
        Method::Adaptive(s) => Dopri5::new(s).solve(&ode, t0, x0, t_out, |_| {})?,
    };
    if let Some(k) = xs.iter().position(|x| x.iter().any(|v| !v.is_finite())) {
        return Err(IntegrationError::NotFinite { t: t_out[k] });
    }
    let mut tr = Trajectory {
        t: t_out.to_vec(),
        phi: Vec::with_capacity(xs.len()),
        dphi: Vec::with_capacity(xs.len()),
        torque: Vec::with_capacity(xs.len()),
        stats,
    };
    for (x, &t) in xs.iter().zip(t_out) {
        let (p, d) = split::<N, D>(x);
        tr.phi.push(p.into());
        tr.dphi.push(d.into());
        tr.torque.push(law.at(t).into());
    }
    Ok(tr)
}

/// Evenly spaced output times `t0, t0 + dt, ...` up to and including
/// `t_end` (a last, shorter spacing ends exactly at `t_end`).
pub fn output_times(t0: f64, t_end: f64, dt: f64) -> Vec<f64> {
    let span = t_end - t0;
    // whole spacings that fit, allowing for round-off in span / dt
    let n = (span / dt + 1e-9).floor() as usize;
    let mut v: Vec<f64> = (0..=n).map(|k| t0 + k as f64 * dt).collect();
    if let Some(last) = v.last_mut() {
        if (*last - t_end).abs() <= 1e-9 * dt {
            *last = t_end;
        } else if *last < t_end {
            v.push(t_end);
        }
    }
    v
}

/// Most output samples a simulate problem may ask for.
pub const MAX_OUTPUT_SAMPLES: f64 = 1e7;
