//! swimleg: leg models for swimming rehabilitation, simulation, trajectory
//! optimisation and checking.

pub mod integrate;
pub mod model;
pub mod plot;
pub mod simulate;
pub mod torque;
pub mod io;
pub mod ocp;
pub mod sqp;
pub mod transcription;
pub mod safety;
pub mod app;
