//! Safe rehabilitation kicks: post-operative protocols as limits with a
//! margin, one collocation problem per leg, verification by re-simulation,
//! robustness under parameter uncertainty, and an equation-(7) schedule.

pub mod anatomy;
pub mod cosine;
pub mod protocol;
pub mod robust;
pub mod scenarios;
pub mod spec;
pub mod verdict;
