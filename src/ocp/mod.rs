//! The optimal-control problem: objectives, constraints, bounds.

pub mod build;
pub mod spec;
