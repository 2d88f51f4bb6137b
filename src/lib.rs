//! swimleg: leg models for swimming rehabilitation, simulation, trajectory
//! optimisation and checking.

pub mod app;
pub mod fit;
pub mod full3d;
pub mod integrate;
pub mod io;
pub mod model;
pub mod ocp;
pub mod plot;
pub mod rehab;
pub mod report;
pub mod safety;
pub mod simulate;
pub mod sqp;
pub mod torque;
pub mod transcription;
