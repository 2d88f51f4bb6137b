//! Time integration of first-order systems `x' = f(t, x)`: one Dormand-Prince
//! stepper over a state of any size (the simulator's fixed-size states and the
//! fit's state-plus-sensitivities), and a fixed-step RK4.
//! The numerical base: imports nothing else of the crate.

pub mod dopri5;
pub mod rk4;

use nalgebra::SVector;

pub use dopri5::{AcceptedStep, Dopri5, Dopri5Settings, IntegrationError, StepStats};
pub use rk4::rk4_step;

/// A first-order ODE `x' = f(t, x)` with a state of dimension `D`.
pub trait Ode<const D: usize> {
    /// The right-hand side `f(t, x)`.
    fn rhs(&self, t: f64, x: &SVector<f64, D>) -> SVector<f64, D>;
}
