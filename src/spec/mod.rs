//! The problem file format, and only it: every section type (serde, unknown
//! fields rejected, defaults filled in), its validation in one place per
//! section, and its conversion into the library's typed values (a chain, a
//! torque law, an [`crate::ocp::ControlProblem`], a [`crate::fit::FitSetup`], a
//! [`crate::full3d::Model3d`], a rehab plan).  Errors are [`InputError`]s
//! naming the file, the field and the fix.
//!
//! - [`problem`]: the top-level file, the model, joints, torque, state and
//!   simulation sections, and the per-joint helpers;
//! - [`ocp`]: the `optimize` section;
//! - [`rehab`]: the `rehab` section;
//! - [`fit`]: the `fit` section;
//! - [`full3d`]: the `model.full3d` section;
//! - [`water`], [`legs`]: the `water` and `second_leg` sections.
//!
//! May import every library module (model, integrate, torque, ocp,
//! transcription, fit, rehab, full3d, sqp, io); only app and the binary
//! import it.

pub mod amputee;
pub mod fit;
pub mod full3d;
pub mod leg3d;
pub mod legs;
pub mod ocp;
pub mod problem;
pub mod rehab;
pub mod water;

pub use crate::io::InputError;
