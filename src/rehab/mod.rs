//! Safe rehabilitation kicks: the pipeline from a checked rehab problem
//! (`spec::rehab`, `spec::amputee`) to its verdict. Per leg the problems
//! (`problem`), one design loop for every leg (`design`, `legs`):
//! collocation solved by the SQP, verification by re-simulation,
//! robustness under parameter uncertainty (`robust`, `scenarios`), an
//! equation-(7) schedule (`cosine`); the verdict (`verdict`) and what the
//! run reports (`record`, `trace`). `run` designs both legs.
//!
//! May import spec (the checked problem), clinic, ocp, transcription, sqp,
//! safety, record and the numerical base; never report or app.

pub mod aims;
pub mod cosine;
pub mod design;
pub mod legs;
pub mod problem;
pub mod record;
pub mod robust;
pub mod run;
pub mod scenarios;
pub mod strength;
pub mod trace;
pub mod verdict;

use crate::clinic::Role;
use thiserror::Error;

/// Why a rehab run could not finish.
#[derive(Debug, Error)]
pub enum RehabError {
    /// The nominal replay of a designed schedule failed to integrate.
    #[error("the re-simulation of the designed kick failed: {0}")]
    Integration(#[from] crate::integrate::IntegrationError),
    /// The report's replay of the prescribed schedule failed.
    #[error("the replay of the prescribed kick failed: {0}")]
    Replay(String),
    /// A leg's prescribed schedule has no equation-(7) law.
    #[error("{} leg: the prescribed schedule has no eq. (7) law", verdict::role_name(*.0))]
    NoPrescribedLaw(Role),
}
