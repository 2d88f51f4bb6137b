//! The leg: planar chain dynamics and parameter presets.
//! The numerical base: imports nothing else of the crate.

/// Segments of the planar leg (thigh, shank, foot, toes): the one definition
/// of the segment count every module uses.
pub const NSEG: usize = 4;

pub mod amputee;
pub mod chain;
pub mod presets;
pub mod uncertainty;
pub mod water;

pub use chain::{
    joint_to_generalized, JointStops, Kinematics, PassiveJoints, PlanarChain, Segment,
    TorqueConvention,
};
