//! The solution record of a transcribed, solved problem: solution.json's
//! contract fields (status, J, the mesh trajectory, the re-simulation
//! check) and what the optimize and rehab runs add to them.

use crate::model::NSEG;
use crate::safety::{self, Verification};
use crate::sqp::{self, IterationRecord, QpUse, SqpResult, SqpStatus};
use crate::transcription::Transcribed;
use crate::transcription::{var, ACC, PHI, TAU, W};
use serde::Serialize;

/// solution.json (contracts.md), with extra fields after the contract's.
#[derive(Debug, Clone, Serialize)]
pub struct Solution {
    /// converged | max_iterations | infeasible | failed.
    pub status: SqpStatus,
    /// J.
    pub objective: f64,
    /// Scheme name.
    pub transcription: String,
    /// N.
    pub intervals: usize,
    /// SQP iterations.
    pub iterations: usize,
    /// Solve wall time (s).
    pub solve_seconds: f64,
    /// Largest constraint violation on the mesh.
    pub max_constraint_violation: f64,
    /// Collocation point times (nodes and, for Hermite-Simpson, midpoints).
    pub time: Vec<f64>,
    /// Angles per point.
    pub phi: Vec<[f64; NSEG]>,
    /// Rates per point.
    pub dphi: Vec<[f64; NSEG]>,
    /// Torques per point, in the problem's convention.
    pub torque: Vec<[f64; NSEG]>,
    /// Re-simulation check.
    pub verification: Verification,
    /// Accelerations per point.
    pub ddphi: Vec<[f64; NSEG]>,
    /// Whether each point is a mesh node (false: an interval midpoint).
    pub is_node: Vec<bool>,
    /// Torque convention.
    pub torque_convention: String,
    /// Scaled dual residual at the solution.
    pub dual_residual: f64,
    /// Why the solver stopped, when not converged.
    pub message: String,
    /// Mean thrust over the horizon (N), in water.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_thrust: Option<f64>,
    /// Mean mechanical power of the torques over the horizon (W).
    pub mean_power: f64,
    /// Which QP solvers the SQP used (the structured Riccati QP or
    /// Clarabel) and how many QPs each solved.
    pub qp: QpUse,
    /// Iteration history.
    pub history: Vec<IterationRecord>,
    /// The SQP's multipliers at the solution, one per constraint row of
    /// the transcribed NLP: what `optimize replan` warm-starts from.
    pub multipliers: Vec<f64>,
}

/// Solve a transcribed problem.
pub fn solve(t: &Transcribed) -> SqpResult {
    sqp::solve(&t.nlp, t.x0.clone(), &t.settings)
}

/// Re-plan a transcribed problem whose initial guess is a previous
/// solution ([`crate::ocp::Guess::Solution`], mapped onto this problem's
/// mesh): the real-time iteration ([`sqp::realtime`]), at most `max_qps`
/// full SQP steps from it and its `multipliers` (none: the first QP finds
/// them).
pub fn replan(t: &Transcribed, multipliers: Option<Vec<f64>>, max_qps: usize) -> SqpResult {
    sqp::realtime::real_time_iteration(&t.nlp, t.x0.clone(), multipliers, &t.settings, max_qps)
}

/// The rows of one variable block (`off`) at every point.
fn rows(x: &[f64], np: usize, off: usize) -> Vec<[f64; NSEG]> {
    (0..np)
        .map(|p| std::array::from_fn(|i| x[var(p, off, i)]))
        .collect()
}

/// A point `x` of a transcribed problem as rows, one per collocation point.
pub struct MeshRows {
    /// Angles.
    pub phi: Vec<[f64; NSEG]>,
    /// Rates.
    pub dphi: Vec<[f64; NSEG]>,
    /// Torques.
    pub torque: Vec<[f64; NSEG]>,
    /// Accelerations.
    pub ddphi: Vec<[f64; NSEG]>,
}

/// The rows of the point `x` of `t`.
pub fn mesh_rows(t: &Transcribed, x: &[f64]) -> MeshRows {
    let np = t.nlp.num_points();
    MeshRows {
        phi: rows(x, np, PHI),
        dphi: rows(x, np, W),
        torque: rows(x, np, TAU),
        ddphi: rows(x, np, ACC),
    }
}

/// Build the solution record.
pub fn solution_record(t: &Transcribed, r: &SqpResult, tolerance: f64) -> Solution {
    let m = mesh_rows(t, &r.x);
    let verification = safety::verify(
        &t.nlp,
        t.scheme.as_ref(),
        &r.x,
        &t.limits,
        &t.bc,
        r.status == SqpStatus::Converged,
        tolerance,
    );
    Solution {
        status: r.status,
        objective: r.objective,
        transcription: t.scheme.name().to_string(),
        intervals: t.nlp.intervals,
        iterations: r.iterations,
        solve_seconds: r.seconds,
        max_constraint_violation: r.violation,
        time: t.nlp.times.clone(),
        phi: m.phi,
        dphi: m.dphi,
        torque: m.torque,
        verification,
        ddphi: m.ddphi,
        is_node: t.nlp.is_node.clone(),
        torque_convention: format!("{:?}", t.nlp.convention).to_lowercase(),
        dual_residual: r.dual_residual,
        message: r.message.clone(),
        mean_thrust: t.nlp.chain.water.is_some().then(|| t.nlp.mean_thrust(&r.x)),
        mean_power: t.nlp.mean_power(&r.x),
        qp: r.qp,
        history: r.history.clone(),
        multipliers: r.lambda.clone(),
    }
}
