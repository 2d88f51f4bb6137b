//! swimleg: leg models for swimming rehabilitation, simulation, trajectory
//! optimisation and checking.
//!
//! Layers, each importing only those below it (docs/layout.md; checked by
//! tests/layout.rs): app on top; report (formats what a run found); rehab
//! (the rehab pipeline, from a checked problem to its verdict); spec (the
//! file format, checked before any solve); fit, full3d, record (the
//! solution record), safety; transcription; clinic (protocols, anatomy);
//! ocp (the typed problem); io (formats); simulate; model, integrate,
//! torque, sqp, plot at the base.

pub mod app;
pub mod clinic;
pub mod cohort;
pub mod fit;
pub mod full3d;
pub mod integrate;
pub mod io;
pub mod leg3d;
pub mod model;
pub mod ocp;
pub mod plot;
pub mod record;
pub mod rehab;
pub mod report;
pub mod safety;
pub mod simulate;
pub mod spec;
pub mod sqp;
pub mod torque;
pub mod transcription;
