//! The optimal-control problem as typed values: horizon and mesh, scheme,
//! boundary conditions, objective, path limits, cycle constraints, initial
//! guess and solver settings.  No serde and no paths: the spec layer builds
//! one from a problem file (`spec::ocp`), rehab builds its legs' problems
//! in code, benches and tests build theirs; `transcription::transcribe`
//! turns one into an NLP.
//!
//! May import model, torque and sqp (settings); nothing above, neither io
//! nor spec (the spec layer reads a warm start's file into
//! [`SolutionTrajectory`]).

use crate::model::{TorqueConvention, NSEG};
use crate::sqp::SqpSettings;
use nalgebra::SVector;

/// Collocation scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scheme {
    /// Trapezoidal: states linear in their rates, controls piecewise linear.
    Trapezoidal,
    /// Hermite-Simpson, separated form: midpoint states and controls,
    /// controls piecewise quadratic.
    #[default]
    HermiteSimpson,
}

impl Scheme {
    /// Every scheme, in the order of [`Scheme::NAMES`].
    pub const ALL: [Scheme; 2] = [Scheme::Trapezoidal, Scheme::HermiteSimpson];
    /// The names used in files and on the command line: the one place they
    /// are written.
    pub const NAMES: [&'static str; 2] = ["trapezoidal", "hermite-simpson"];

    /// The name used in files.
    pub fn name(self) -> &'static str {
        match self {
            Scheme::Trapezoidal => Self::NAMES[0],
            Scheme::HermiteSimpson => Self::NAMES[1],
        }
    }

    /// The scheme of a file name, if it is one.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.name() == name)
    }

    /// Fewest mesh intervals the scheme's defects make sense on.
    pub fn min_intervals(self) -> usize {
        match self {
            Scheme::Trapezoidal => 2,
            Scheme::HermiteSimpson => 1,
        }
    }
}

/// Bounds per joint with real infinities for absent ones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds<const N: usize = NSEG> {
    /// Lower bounds.
    pub lower: SVector<f64, N>,
    /// Upper bounds.
    pub upper: SVector<f64, N>,
}

impl<const N: usize> Bounds<N> {
    /// No bounds at all.
    pub fn free() -> Self {
        Self {
            lower: SVector::repeat(f64::NEG_INFINITY),
            upper: SVector::repeat(f64::INFINITY),
        }
    }
}

/// A boundary state, `(angles, rates)`, with `None` for free entries.
pub type Boundary = ([Option<f64>; NSEG], [Option<f64>; NSEG]);

/// `offset + amplitude sin(omega t + phase)`.
#[derive(Debug, Clone, PartialEq)]
pub struct SinusoidReference {
    /// Offsets.
    pub offset: SVector<f64, NSEG>,
    /// Amplitudes.
    pub amplitude: SVector<f64, NSEG>,
    /// Angular frequency.
    pub omega: f64,
    /// Phases.
    pub phase: SVector<f64, NSEG>,
}

/// A tabulated reference, linearly interpolated (rate from the slopes).
#[derive(Debug, Clone, PartialEq)]
pub struct TableReference {
    /// Times (increasing).
    pub t: Vec<f64>,
    /// Angles per time.
    pub phi: Vec<SVector<f64, NSEG>>,
}

/// A reference trajectory of absolute angles for tracking.
#[derive(Debug, Clone, PartialEq)]
pub enum Reference {
    /// A sinusoid per joint.
    Sinusoid(SinusoidReference),
    /// A table.
    Table(TableReference),
}

impl Reference {
    /// `(r(t), r'(t))`.
    pub fn eval(&self, t: f64) -> (SVector<f64, NSEG>, SVector<f64, NSEG>) {
        match self {
            Reference::Sinusoid(s) => {
                let r = SVector::from_fn(|i, _| {
                    s.offset[i] + s.amplitude[i] * (s.omega * t + s.phase[i]).sin()
                });
                let dr = SVector::from_fn(|i, _| {
                    s.amplitude[i] * s.omega * (s.omega * t + s.phase[i]).cos()
                });
                (r, dr)
            }
            Reference::Table(tab) => {
                let n = tab.t.len();
                if n == 1 {
                    return (tab.phi[0], SVector::zeros());
                }
                let k = tab.t.partition_point(|&x| x <= t).clamp(1, n - 1) - 1;
                let h = tab.t[k + 1] - tab.t[k];
                let s = ((t - tab.t[k]) / h).clamp(0.0, 1.0);
                let slope = (tab.phi[k + 1] - tab.phi[k]) / h;
                (tab.phi[k] * (1.0 - s) + tab.phi[k + 1] * s, slope)
            }
        }
    }
}

/// Tracking term `weight * integral sum_i w_i (phi_i - r_i)^2 dt`.
#[derive(Debug, Clone, PartialEq)]
pub struct Tracking {
    /// Overall weight.
    pub weight: f64,
    /// Per-joint weights.
    pub joint_weights: SVector<f64, NSEG>,
    /// The reference.
    pub reference: Reference,
}

/// Objective terms.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ObjectiveWeights {
    /// Weight of the effort term `integral sum tau_i^2 dt`.
    pub effort: f64,
    /// Tracking term.
    pub tracking: Option<Tracking>,
    /// Weight on the mean thrust (N), subtracted.
    pub thrust: f64,
    /// Weight on the mean mechanical power of the torques (W).
    pub power: f64,
}

/// Path limits (radians, rad/s, N m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// On relative joint angles `q`.
    pub relative: Bounds,
    /// On absolute angles `phi`.
    pub absolute: Bounds,
    /// On relative joint rates `q'`.
    pub rate: Bounds,
    /// On the torques (in the problem's convention).
    pub torque: Bounds,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            relative: Bounds::free(),
            absolute: Bounds::free(),
            rate: Bounds::free(),
            torque: Bounds::free(),
        }
    }
}

/// A linear row on relative joint angles at mesh nodes,
/// `lower <= sum c q_joint(node) <= upper` (rad): a shape asked of the whole
/// cycle, such as the technique aims of a rehab kick (`rehab::aims`), which
/// couples nodes where a path limit holds at each.
#[derive(Debug, Clone, PartialEq)]
pub struct AngleRow {
    /// `(mesh node, joint, coefficient)`; node 0 is the first.
    pub terms: Vec<(usize, usize, f64)>,
    /// Least value (rad; may be minus infinity).
    pub lower: f64,
    /// Most value (rad; may be infinity).
    pub upper: f64,
}

/// Constraints on the horizon's means.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Cycle {
    /// Least mean thrust (N).
    pub min_mean_thrust: Option<f64>,
    /// Most mean mechanical power of the torques (W).
    pub max_mean_power: Option<f64>,
}

/// Initial guess of the SQP.
#[derive(Debug, Clone, Default)]
pub enum Guess {
    /// Linear between the boundary states (free entries: the other end's,
    /// else hanging / rest), torques zero.
    #[default]
    Linear,
    /// The tracking reference and its rate, torques zero.
    Reference,
    /// A previous solution, interpolated at the points.
    Solution(SolutionTrajectory),
}

/// A previous solution's trajectory at its collocation points, a warm start.
#[derive(Debug, Clone)]
pub struct SolutionTrajectory {
    /// Mesh points (s).
    pub time: Vec<f64>,
    /// Angles per point.
    pub phi: Vec<[f64; NSEG]>,
    /// Rates per point.
    pub dphi: Vec<[f64; NSEG]>,
    /// Torques per point.
    pub torque: Vec<[f64; NSEG]>,
    /// Accelerations per point (absent in older or hand-made files, where a
    /// warm start rebuilds them from the rates).
    pub ddphi: Option<Vec<[f64; NSEG]>>,
}

impl SolutionTrajectory {
    /// Linear interpolation at `t` (held constant outside).
    pub fn interpolate(
        &self,
        t: f64,
    ) -> (SVector<f64, NSEG>, SVector<f64, NSEG>, SVector<f64, NSEG>) {
        (
            self.interpolated(&self.phi, t),
            self.interpolated(&self.dphi, t),
            self.interpolated(&self.torque, t),
        )
    }

    /// The same motion run `factor` times slower (at `factor` times the
    /// period): times stretched, rates divided by `factor`, accelerations
    /// by its square, torques kept.
    pub fn time_scaled(&self, factor: f64) -> Self {
        let scale = |v: &[[f64; NSEG]], k: f64| v.iter().map(|r| r.map(|x| x * k)).collect();
        Self {
            time: self.time.iter().map(|t| t * factor).collect(),
            phi: self.phi.clone(),
            dphi: scale(&self.dphi, 1.0 / factor),
            torque: self.torque.clone(),
            ddphi: self
                .ddphi
                .as_ref()
                .map(|a| scale(a, 1.0 / (factor * factor))),
        }
    }

    /// A periodic motion (its times from 0 to the period) started
    /// `fraction` of a period later, at the same times: at `t` it is where
    /// this one is at `t + fraction T` (modulo the period T), linearly
    /// interpolated between the points; exact where that time is a point
    /// (a shift by whole mesh intervals).
    pub fn shifted(&self, fraction: f64) -> Self {
        let period = self.time[self.time.len() - 1] - self.time[0];
        let t0 = self.time[0];
        let at = |t: f64| t0 + (t - t0 + fraction * period).rem_euclid(period);
        let rows = |v: &Vec<[f64; NSEG]>| -> Vec<[f64; NSEG]> {
            let row = |t: f64| self.interpolated(v, at(t)).into();
            self.time.iter().map(|&t| row(t)).collect()
        };
        Self {
            time: self.time.clone(),
            phi: rows(&self.phi),
            dphi: rows(&self.dphi),
            torque: rows(&self.torque),
            ddphi: self.ddphi.as_ref().map(rows),
        }
    }

    /// The rows `v` (one per point) linearly interpolated at `t`, held
    /// constant outside the times.
    fn interpolated(&self, v: &[[f64; NSEG]], t: f64) -> SVector<f64, NSEG> {
        let n = self.time.len();
        if n == 1 || t <= self.time[0] {
            return v[0].into();
        }
        if t >= self.time[n - 1] {
            return v[n - 1].into();
        }
        let k = self.time.partition_point(|&x| x <= t) - 1;
        let s = (t - self.time[k]) / (self.time[k + 1] - self.time[k]);
        SVector::<f64, NSEG>::from(v[k]) * (1.0 - s) + SVector::<f64, NSEG>::from(v[k + 1]) * s
    }

    /// The accelerations at `t` (as [`Self::interpolate`]), if the file has them.
    pub fn acceleration(&self, t: f64) -> Option<SVector<f64, NSEG>> {
        Some(self.interpolated(self.ddphi.as_ref()?, t))
    }
}

/// How the optimal schedule is verified.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VerificationSettings {
    /// Largest limit crossing of the re-simulated motion still counted as
    /// inside the limits (rad).
    pub tolerance: f64,
}

/// An optimal-control problem for a leg, ready to transcribe.
#[derive(Debug, Clone)]
pub struct ControlProblem {
    /// Torque convention of the controls.
    pub torque_convention: TorqueConvention,
    /// Horizon T (s).
    pub duration: f64,
    /// Mesh intervals N.
    pub intervals: usize,
    /// Collocation scheme.
    pub transcription: Scheme,
    /// Initial-state constraints.
    pub initial_state: Boundary,
    /// Final-state constraints.
    pub final_state: Boundary,
    /// Periodicity `x(T) = x(0)`.
    pub periodic: bool,
    /// Objective.
    pub objective: ObjectiveWeights,
    /// Path limits.
    pub limits: Limits,
    /// Rows on joint angles coupling mesh nodes.
    pub angle_rows: Vec<AngleRow>,
    /// Constraints on the horizon's mean thrust and power.
    pub cycle: Cycle,
    /// Restrict every torque not held at zero to `b + A cos(omega t - tau)`
    /// at this angular frequency (rad/s).
    pub harmonic_torques: Option<f64>,
    /// Initial guess.
    pub initial_guess: Guess,
    /// SQP settings.
    pub solver: SqpSettings,
    /// Verification by re-simulation.
    pub verification: VerificationSettings,
}
