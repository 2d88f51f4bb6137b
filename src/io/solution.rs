//! The optimize task's solution.json (see ../shared/contracts.md): writing
//! is in `app::optimize_task`; this reads one back, for warm starts.

use super::error::InputError;
use crate::model::NSEG;
use nalgebra::SVector;
use serde::Deserialize;
use std::path::Path;

/// The parts of a solution.json needed to start from it.
#[derive(Debug, Clone, Deserialize)]
pub struct SolutionTrajectory {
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
}

impl SolutionTrajectory {
    /// Linear interpolation at `t` (held constant outside).
    pub fn interpolate(
        &self,
        t: f64,
    ) -> (SVector<f64, NSEG>, SVector<f64, NSEG>, SVector<f64, NSEG>) {
        let n = self.time.len();
        let at = |v: &Vec<[f64; NSEG]>| -> SVector<f64, NSEG> {
            if n == 1 || t <= self.time[0] {
                return v[0].into();
            }
            if t >= self.time[n - 1] {
                return v[n - 1].into();
            }
            let k = self.time.partition_point(|&x| x <= t) - 1;
            let s = (t - self.time[k]) / (self.time[k + 1] - self.time[k]);
            SVector::<f64, NSEG>::from(v[k]) * (1.0 - s) + SVector::<f64, NSEG>::from(v[k + 1]) * s
        };
        (at(&self.phi), at(&self.dphi), at(&self.torque))
    }

    /// The accelerations at `t` (as [`Self::interpolate`]), if the file has them.
    pub fn acceleration(&self, t: f64) -> Option<SVector<f64, NSEG>> {
        let a = self.ddphi.as_ref()?;
        let view = Self {
            time: self.time.clone(),
            phi: a.clone(),
            dphi: a.clone(),
            torque: a.clone(),
            ddphi: None,
        };
        Some(view.interpolate(t).0)
    }
}

/// Read a previous solution for an initial guess.
pub fn read_solution(path: &Path, problem: &Path) -> Result<SolutionTrajectory, InputError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        InputError::new(
            problem,
            "optimize.initial_guess.solution",
            format!("cannot read {} ({e})", path.display()),
            "give the path of a solution.json (relative to the problem file)",
        )
    })?;
    let s: SolutionTrajectory = serde_json::from_str(&text).map_err(|e| {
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
