//! Safe rehabilitation kicks: post-operative protocols as limits with a
//! margin, one collocation problem per leg, verification by re-simulation,
//! robustness under parameter uncertainty, and an equation-(7) schedule.
//! The `rehab` section itself and its legs' typed problems are in
//! `spec::rehab`.
//!
//! May import ocp, transcription, sqp, the numerical base (simulate,
//! integrate, model, torque) and io; never spec or app.

pub mod anatomy;
pub mod cosine;
pub mod protocol;
pub mod robust;
pub mod scenarios;
pub mod verdict;
