//! The optimize task's solution.json: writing is in `app::solution`; this
//! reads one back, for warm starts (the spec layer turns the record into
//! the typed problem's `ocp::SolutionTrajectory`).

use super::error::InputError;
use crate::model::NSEG;
use serde::Deserialize;
use std::path::Path;

/// The parts of a solution.json needed to start from it, as the file has them.
#[derive(Debug, Clone, Deserialize)]
pub struct SolutionRecord {
    /// Mesh points (s).
    pub time: Vec<f64>,
    /// Angles per point.
    pub phi: Vec<[f64; NSEG]>,
    /// Rates per point.
    pub dphi: Vec<[f64; NSEG]>,
    /// Torques per point.
    pub torque: Vec<[f64; NSEG]>,
    /// Accelerations per point (written by `optimize`; absent in older
    /// or hand-made files, where a warm start rebuilds them from the rates).
    #[serde(default)]
    pub ddphi: Option<Vec<[f64; NSEG]>>,
    /// The objective J (absent in hand-made files).
    #[serde(default)]
    pub objective: Option<f64>,
    /// Mesh intervals N (absent in hand-made files).
    #[serde(default)]
    pub intervals: Option<usize>,
    /// The scheme's name (absent in hand-made files).
    #[serde(default)]
    pub transcription: Option<String>,
    /// The SQP's multipliers, one per constraint row (absent in older or
    /// hand-made files).
    #[serde(default)]
    pub multipliers: Option<Vec<f64>>,
}

/// Read a previous solution (for an initial guess or a re-plan) that
/// `field` of `problem` (or the command line) names.
pub fn read_solution(
    path: &Path,
    problem: &Path,
    field: &str,
) -> Result<SolutionRecord, InputError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        InputError::new(
            problem,
            field,
            format!("cannot read {} ({e})", path.display()),
            "give the path of a solution.json `optimize` wrote (in a problem file: relative to it)",
        )
    })?;
    let s: SolutionRecord = serde_json::from_str(&text).map_err(|e| {
        InputError::new(
            path,
            "",
            format!("not a solution.json: {e}"),
            "use a file written by `optimize`",
        )
    })?;
    let n = s.time.len();
    let ddphi_ok = s.ddphi.as_ref().is_none_or(|a| a.len() == n);
    if n == 0 || s.phi.len() != n || s.dphi.len() != n || s.torque.len() != n || !ddphi_ok {
        return Err(InputError::new(
            path,
            "time",
            "time, phi, dphi, torque (and ddphi) lengths differ or are empty",
            "use a file written by `optimize`",
        ));
    }
    if s.time.windows(2).any(|w| w[1] <= w[0]) {
        return Err(InputError::new(
            path,
            "time",
            "is not strictly increasing",
            "use a file written by `optimize`",
        ));
    }
    Ok(s)
}
