//! The paper's general model, equations (1)-(9): two legs of four segments,
//! each segment a rigid body in SE(3) (48 degrees of freedom), coupled by
//! flexible joints, with Newton-Euler-Kirchhoff dynamics in water.
//!
//! - [`body`]: one segment, its added-mass tensor and Kirchhoff equations;
//! - [`joint`]: viscoelastic joint couplings and the hinge;
//! - [`water`]: buoyancy and strip-theory drag per body axis;
//! - [`dynamics`]: the assembled model;
//! - [`integrate`]: RK4 on the group with quaternion renormalisation;
//! - [`run`]: a simulation run, checked and summarised;
//! - [`outputs`]: its trajectory table and figures as files.
//!
//! The sagittal restriction (planar initial state, planar torques, stiff
//! joints) converges to the planar chain of [`crate::model`].
//!
//! May import model and torque (the legs' torque laws), io and plot (the
//! run's files); the `model.full3d` section of a problem file and its
//! validation are in `spec::full3d`.

pub mod body;
pub mod build;
pub mod dynamics;
pub mod integrate;
pub mod joint;
pub mod outputs;
pub mod run;
pub mod water;

pub use body::{BodyProps, BodyRate, BodyState};
pub use dynamics::{Integrands, Model3d, PelvisRoll, Workspace, MAX_LEGS, SEGMENTS};
pub use integrate::{simulate, stable_step, Rk4Group, Trajectory3d};
pub use joint::{hinge_torques, joint_angles, Coupling, Joint, JointAngles, JointKind, Parent};
pub use run::{sagittal_angles, Full3dRun, Full3dSummary, LegInputs, WaterSummary};
