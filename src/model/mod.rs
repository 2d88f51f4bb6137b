//! The leg: planar chain dynamics and parameter presets.

pub mod chain;
pub mod presets;

pub use chain::{
    joint_to_generalized, Kinematics, PassiveJoints, PlanarChain, Segment, TorqueConvention,
};
