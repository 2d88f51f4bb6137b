//! Torque laws: the paper's periodic cosines, equation (7), and tabulated
//! schedules (for instance an optimised one) with interpolation.
//! The numerical base: imports nothing else of the crate.

use nalgebra::SVector;
use serde::{Deserialize, Serialize};

/// Equation (7) per joint: `T_i(t) = A_i cos(omega_i (t - d_i))`.
#[derive(Debug, Clone, PartialEq)]
pub struct CosineTorque<const N: usize> {
    /// Amplitudes `A_i` (N m, or normalised units for Model P).
    pub amplitude: SVector<f64, N>,
    /// Angular frequencies `omega_i` (rad/s).
    pub omega: SVector<f64, N>,
    /// Time delays `d_i` (s).
    pub delay: SVector<f64, N>,
    /// Constant offsets `b_i` added to the cosines (zero in equation (7)).
    pub offset: SVector<f64, N>,
}

impl<const N: usize> CosineTorque<N> {
    /// The torques at time `t`.
    #[inline]
    pub fn at(&self, t: f64) -> SVector<f64, N> {
        SVector::from_fn(|i, _| {
            self.offset[i] + self.amplitude[i] * (self.omega[i] * (t - self.delay[i])).cos()
        })
    }
}

/// How a table is read between its rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Interpolation {
    /// Piecewise linear (what trapezoidal collocation assumes).
    #[default]
    Linear,
    /// Piecewise quadratic through each (node, midpoint, node) triple: rows
    /// 0,1,2 form the first interval, 2,3,4 the next, ... (what
    /// Hermite-Simpson collocation assumes). Needs an odd number of rows.
    Quadratic,
    /// Piecewise constant, each row held until the next.
    Hold,
}

/// A tabulated schedule: torques at sorted times, held constant outside.
#[derive(Debug, Clone, PartialEq)]
pub struct TableTorque<const N: usize> {
    /// Strictly increasing times (s).
    pub times: Vec<f64>,
    /// One torque vector per time.
    pub values: Vec<SVector<f64, N>>,
    /// Interpolation between rows.
    pub interpolation: Interpolation,
}

impl<const N: usize> TableTorque<N> {
    /// The torques at time `t`.
    pub fn at(&self, t: f64) -> SVector<f64, N> {
        let ts = &self.times;
        let n = ts.len();
        if n == 1 || t <= ts[0] {
            return self.values[0];
        }
        if t >= ts[n - 1] {
            return self.values[n - 1];
        }
        // index of the row at or before t
        let k = ts.partition_point(|&x| x <= t) - 1;
        match self.interpolation {
            Interpolation::Hold => self.values[k],
            Interpolation::Linear => {
                let s = (t - ts[k]) / (ts[k + 1] - ts[k]);
                self.values[k] * (1.0 - s) + self.values[k + 1] * s
            }
            Interpolation::Quadratic => {
                let i0 = k - k % 2;
                let (t0, t1, t2) = (ts[i0], ts[i0 + 1], ts[i0 + 2]);
                let (v0, v1, v2) = (self.values[i0], self.values[i0 + 1], self.values[i0 + 2]);
                // Lagrange basis on the three rows
                let l0 = (t - t1) * (t - t2) / ((t0 - t1) * (t0 - t2));
                let l1 = (t - t0) * (t - t2) / ((t1 - t0) * (t1 - t2));
                let l2 = (t - t0) * (t - t1) / ((t2 - t0) * (t2 - t1));
                v0 * l0 + v1 * l1 + v2 * l2
            }
        }
    }
}

/// Any torque schedule the simulator can follow.
#[derive(Debug, Clone, PartialEq)]
pub enum TorqueLaw<const N: usize> {
    /// No active torque.
    Zero,
    /// Equation (7).
    Cosine(CosineTorque<N>),
    /// A table with interpolation.
    Table(TableTorque<N>),
}

impl<const N: usize> TorqueLaw<N> {
    /// The period of a cosine law whose active joints share one frequency
    /// (`2 pi / omega`); `None` otherwise.
    pub fn period(&self) -> Option<f64> {
        let TorqueLaw::Cosine(c) = self else {
            return None;
        };
        let mut omegas = (0..N)
            .filter(|&i| c.amplitude[i] != 0.0)
            .map(|i| c.omega[i]);
        let w = omegas.next()?;
        (w > 0.0 && omegas.all(|o| o == w)).then(|| 2.0 * std::f64::consts::PI / w)
    }

    /// The torques at time `t`.
    #[inline]
    pub fn at(&self, t: f64) -> SVector<f64, N> {
        match self {
            TorqueLaw::Zero => SVector::zeros(),
            TorqueLaw::Cosine(c) => c.at(t),
            TorqueLaw::Table(tab) => tab.at(t),
        }
    }
}

/// Benchmark B3's truth torques (benchmarks.md), on Model P's four links:
/// `T_i = A_i cos(pi (t - d_i))`, A = (0.3, 0.2, 0.15, 0.1),
/// d = (0, 0.1, 0.2, 0.3).  The law the B3 recordings were made with, used
/// by the fit benchmark and the simulation throughput rows.
pub fn b3_truth_law() -> TorqueLaw<4> {
    TorqueLaw::Cosine(CosineTorque {
        amplitude: SVector::from([0.30, 0.20, 0.15, 0.10]),
        omega: SVector::repeat(std::f64::consts::PI),
        delay: SVector::from([0.0, 0.1, 0.2, 0.3]),
        offset: SVector::zeros(),
    })
}
