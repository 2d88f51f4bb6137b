//! The leg in three dimensions for optimisation: the paper's equations
//! (8)-(9) in reduced coordinates (a three-axis hip, the knee, a two-axis
//! ankle, the toes), with the water terms of [`crate::full3d`], and its
//! direct collocation on the same SQP as the planar leg.
//!
//! - [`model`]: the 3D leg, its inverse and forward dynamics and energy;
//! - [`nlp`]: its collocation NLP (either scheme), the planar problem's
//!   terms in 3D;
//! - [`replay`]: a collocated kick replayed in the SE(3) model;
//! - [`verdict`]: the kick replayed on drawn legs against its limits.
//!
//! May import full3d (the segments' bodies and water), model, transcription
//! (the schemes), ocp and sqp.

pub mod model;
pub mod nlp;
pub mod replay;
pub mod verdict;

pub use model::{Coordinate, Leg3d, SegmentState, DOF, OUT_OF_PLANE, SAGITTAL, SEGMENTS};
