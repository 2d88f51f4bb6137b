//! Dormand-Prince 5(4): an embedded explicit Runge-Kutta pair with error
//! control (Hairer, Norsett & Wanner, Solving ODEs I, II.5) and its
//! fourth-order continuous extension for dense output.

use super::Ode;
use nalgebra::SVector;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Tolerances and step limits of the adaptive integrator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dopri5Settings {
    /// Relative tolerance (default 1e-10).
    #[serde(default = "default_tol")]
    pub rtol: f64,
    /// Absolute tolerance (default 1e-10).
    #[serde(default = "default_tol")]
    pub atol: f64,
    /// Largest step (s); default unlimited.
    #[serde(default = "default_hmax", skip_serializing_if = "is_unlimited")]
    pub max_step: f64,
    /// Step budget (default 10 million).
    #[serde(default = "default_max_steps")]
    pub max_steps: u64,
}

fn default_tol() -> f64 {
    1e-10
}
fn default_hmax() -> f64 {
    f64::INFINITY
}
/// An unlimited step is left out of written files (JSON has no infinity).
fn is_unlimited(h: &f64) -> bool {
    h.is_infinite()
}

fn default_max_steps() -> u64 {
    10_000_000
}

impl Default for Dopri5Settings {
    fn default() -> Self {
        Self {
            rtol: default_tol(),
            atol: default_tol(),
            max_step: default_hmax(),
            max_steps: default_max_steps(),
        }
    }
}

/// Why an adaptive integration stopped early.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum IntegrationError {
    /// The step size fell below round-off (a singularity or a stiff blow-up).
    #[error("step size underflow at t = {t}")]
    StepUnderflow {
        /// Time reached.
        t: f64,
    },
    /// The step budget was exhausted.
    #[error("more than {max_steps} steps needed (reached t = {t})")]
    TooManySteps {
        /// Time reached.
        t: f64,
        /// The budget.
        max_steps: u64,
    },
    /// The state became NaN or infinite.
    #[error("state not finite at t = {t}")]
    NotFinite {
        /// Time reached.
        t: f64,
    },
}

/// Work counters of an adaptive run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct StepStats {
    /// Accepted steps.
    pub accepted: u64,
    /// Rejected steps.
    pub rejected: u64,
    /// Right-hand-side evaluations.
    pub evaluations: u64,
}

/// One accepted step's continuous extension (dense output).
#[derive(Debug, Clone, Copy)]
pub struct DenseStep<const D: usize> {
    /// Start of the step.
    pub t0: f64,
    /// Step size.
    pub h: f64,
    r: [SVector<f64, D>; 5],
}

impl<const D: usize> DenseStep<D> {
    /// The interpolated state at `t` in `[t0, t0 + h]` (fourth order).
    pub fn eval(&self, t: f64) -> SVector<f64, D> {
        let th = (t - self.t0) / self.h;
        let th1 = 1.0 - th;
        let r = &self.r;
        r[0] + (r[1] + (r[2] + (r[3] + r[4] * th1) * th) * th1) * th
    }
}

// Butcher tableau of Dormand & Prince (1980).
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// error coefficients: fifth-order weights minus embedded fourth-order weights
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// dense output coefficients (Hairer's DOPRI5 code)
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// The adaptive integrator.
#[derive(Debug, Clone, Copy, Default)]
pub struct Dopri5 {
    /// Tolerances and limits.
    pub settings: Dopri5Settings,
}

impl Dopri5 {
    /// An integrator with the given settings.
    pub fn new(settings: Dopri5Settings) -> Self {
        Self { settings }
    }

    /// Integrate from `(t0, x0)` through the sorted output times `t_out`,
    /// landing on each exactly (steps are shortened, not interpolated).
    /// `on_step` sees every accepted step's dense output.
    pub fn solve<const D: usize, F: Ode<D> + ?Sized>(
        &self,
        f: &F,
        t0: f64,
        x0: SVector<f64, D>,
        t_out: &[f64],
        mut on_step: impl FnMut(&DenseStep<D>),
    ) -> Result<(Vec<SVector<f64, D>>, StepStats), IntegrationError> {
        let s = &self.settings;
        let mut stats = StepStats::default();
        let mut out = Vec::with_capacity(t_out.len());
        let (mut t, mut x) = (t0, x0);
        let mut k1 = f.rhs(t, &x);
        stats.evaluations += 1;
        let t_end = t_out.last().copied().unwrap_or(t0);
        let mut h = self.initial_step(f, t, &x, &k1, t_end - t0, &mut stats);
        let mut err_old: f64 = 1e-4;
        for &to in t_out {
            while to - t > 1e-13 * (1.0 + to.abs()) {
                if stats.accepted + stats.rejected >= s.max_steps {
                    return Err(IntegrationError::TooManySteps {
                        t,
                        max_steps: s.max_steps,
                    });
                }
                let mut hs = h.min(s.max_step);
                let hits = hs >= to - t;
                if hits {
                    hs = to - t;
                }
                if hs < 1e-14 * (1.0 + t.abs()) {
                    return Err(IntegrationError::StepUnderflow { t });
                }
                let k2 = f.rhs(t + C2 * hs, &(x + k1 * (A21 * hs)));
                let k3 = f.rhs(t + C3 * hs, &(x + (k1 * A31 + k2 * A32) * hs));
                let k4 = f.rhs(t + C4 * hs, &(x + (k1 * A41 + k2 * A42 + k3 * A43) * hs));
                let k5 = f.rhs(
                    t + C5 * hs,
                    &(x + (k1 * A51 + k2 * A52 + k3 * A53 + k4 * A54) * hs),
                );
                let k6 = f.rhs(
                    t + hs,
                    &(x + (k1 * A61 + k2 * A62 + k3 * A63 + k4 * A64 + k5 * A65) * hs),
                );
                let x1 = x + (k1 * A71 + k3 * A73 + k4 * A74 + k5 * A75 + k6 * A76) * hs;
                let k7 = f.rhs(t + hs, &x1);
                stats.evaluations += 6;
                let e = (k1 * E1 + k3 * E3 + k4 * E4 + k5 * E5 + k6 * E6 + k7 * E7) * hs;
                let mut acc = 0.0;
                for i in 0..D {
                    let sc = s.atol + s.rtol * x[i].abs().max(x1[i].abs());
                    acc += (e[i] / sc).powi(2);
                }
                let err = (acc / D as f64).sqrt();
                if !err.is_finite() {
                    if x1.iter().all(|v| v.is_finite()) {
                        h = hs * 0.2;
                        stats.rejected += 1;
                        continue;
                    }
                    // shrink and retry; give up only when the step vanishes
                    h = hs * 0.1;
                    stats.rejected += 1;
                    if h < 1e-14 * (1.0 + t.abs()) {
                        return Err(IntegrationError::NotFinite { t });
                    }
                    continue;
                }
                if err <= 1.0 {
                    // PI step-size control (Gustafsson), as in Hairer's code
                    let fac = 0.9 * err.max(1e-10).powf(-0.7 / 5.0) * err_old.powf(0.4 / 5.0);
                    let fac = fac.clamp(0.2, 10.0);
                    err_old = err.max(1e-4);
                    let dense = DenseStep {
                        t0: t,
                        h: hs,
                        r: {
                            let r2 = x1 - x;
                            let r3 = k1 * hs - r2;
                            let r4 = r2 - k7 * hs - r3;
                            let r5 =
                                (k1 * D1 + k3 * D3 + k4 * D4 + k5 * D5 + k6 * D6 + k7 * D7) * hs;
                            [x, r2, r3, r4, r5]
                        },
                    };
                    on_step(&dense);
                    stats.accepted += 1;
                    t = if hits { to } else { t + hs };
                    x = x1;
                    k1 = k7; // first-same-as-last
                             // a step shortened to hit an output keeps the proposed size
                    let proposal = hs * fac;
                    h = if hits { h.max(proposal) } else { proposal };
                } else {
                    let fac = (0.9 * err.powf(-0.2)).clamp(0.2, 1.0);
                    h = hs * fac;
                    stats.rejected += 1;
                }
            }
            out.push(x);
        }
        Ok((out, stats))
    }

    /// Hairer's initial step-size heuristic.
    fn initial_step<const D: usize, F: Ode<D> + ?Sized>(
        &self,
        f: &F,
        t: f64,
        x: &SVector<f64, D>,
        f0: &SVector<f64, D>,
        span: f64,
        stats: &mut StepStats,
    ) -> f64 {
        let s = &self.settings;
        let sc: SVector<f64, D> = x.map(|v| s.atol + s.rtol * v.abs());
        let d0 = (x.component_div(&sc).norm_squared() / D as f64).sqrt();
        let d1 = (f0.component_div(&sc).norm_squared() / D as f64).sqrt();
        let mut h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        };
        h0 = h0.min(span.abs().max(1e-12));
        let f1 = f.rhs(t + h0, &(x + f0 * h0));
        stats.evaluations += 1;
        let d2 = ((f1 - f0).component_div(&sc).norm_squared() / D as f64).sqrt() / h0;
        let h1 = if d1.max(d2) <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / d1.max(d2)).powf(1.0 / 5.0)
        };
        (100.0 * h0)
            .min(h1)
            .min(s.max_step)
            .min(span.abs().max(1e-12))
    }
}
