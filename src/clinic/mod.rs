//! Clinical data shared by the file format and the rehab pipeline:
//! post-operative protocols (`protocol`), anatomical ranges and rest
//! angles (`anatomy`), the dose of a pool session (`dose`), the operated
//! leg's strength per muscle group (`strength`), a programme's load per stage
//! (`progression`), the flutter kick's technique aims (`technique`), which
//! leg is which (`Side`, `Role`).
//!
//! May import io, model and ocp; never spec, rehab or app.

pub mod anatomy;
pub mod dose;
pub mod precautions;
pub mod progression;
pub mod protocol;
pub mod strength;
pub mod technique;

use serde::{Deserialize, Serialize};

/// A leg: the operated one of a rehab problem, the recorded one of a fit
/// (an OpenSim file's `_l` or `_r` columns).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// The left leg.
    Left,
    /// The right leg.
    Right,
}

impl Side {
    /// As a sentence says it: "left", "right".
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }

    /// The other leg.
    pub fn other(self) -> Self {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }
}

/// One leg's role.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// The operated leg, under the protocol.
    Operated,
    /// The other leg, under the healthy ranges.
    Healthy,
}
