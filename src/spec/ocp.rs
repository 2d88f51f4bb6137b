//! The optimal-control problem as written in a problem file (`"optimize"`),
//! its load-time checks (all in [`OcpSpec::validate`]) and its conversion
//! into the typed [`crate::ocp::ControlProblem`] ([`OcpSpec::problem`], which reads
//! the data files it names).

use crate::io::error::{finite, positive, InputError};
use crate::io::results::read_csv;
use crate::io::solution::{read_solution, SolutionRecord};
use crate::model::{PlanarChain, TorqueConvention};
use crate::ocp::{AngleRow, Boundary, Bounds, Scheme};
use crate::spec::problem::{per_joint, resolve, vector, PerJoint, NSEG};
use crate::sqp::nlp::HessianModel;
use crate::sqp::{QpSolver, SqpSettings};
use crate::transcription::Transcribed;
use nalgebra::SVector;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A boundary state; any entry may be `null` (free).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct BoundarySpec {
    /// Absolute angles (rad), `null` = free.
    #[serde(default)]
    pub phi: Option<Vec<Option<f64>>>,
    /// Rates (rad/s), `null` = free.
    #[serde(default)]
    pub dphi: Option<Vec<Option<f64>>>,
}

/// Lower and upper bounds per joint; `null` = unbounded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundsSpec {
    /// Lower bounds.
    pub lower: Vec<Option<f64>>,
    /// Upper bounds.
    pub upper: Vec<Option<f64>>,
}

/// Path limits (radians, rad/s, N m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct LimitsSpec {
    /// On relative joint angles `q` (the rehabilitation limits).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relative: Option<BoundsSpec>,
    /// On absolute angles `phi`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub absolute: Option<BoundsSpec>,
    /// On relative joint rates `q'`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate: Option<BoundsSpec>,
    /// On the torques (in the problem's convention).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torque: Option<BoundsSpec>,
}

/// A reference trajectory for tracking.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", deny_unknown_fields)]
pub enum ReferenceSpec {
    /// `r_i(t) = offset_i + amplitude_i sin(omega t + phase_i)` (absolute angles).
    Sinusoid {
        /// Offsets (rad).
        offset: PerJoint,
        /// Amplitudes (rad).
        amplitude: PerJoint,
        /// Angular frequency (rad/s).
        omega: f64,
        /// Phases (rad).
        phase: PerJoint,
    },
    /// A CSV table `time,phi1..phi4` (radians), linearly interpolated;
    /// path relative to the problem file.
    Table(PathBuf),
}

/// Tracking term `weight * integral sum_i w_i (phi_i - r_i)^2 dt`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackingSpec {
    /// Overall weight.
    pub weight: f64,
    /// Per-joint weights (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint_weights: Option<Vec<f64>>,
    /// The reference.
    pub reference: ReferenceSpec,
}

/// Objective terms.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ObjectiveSpec {
    /// Weight of the effort term `integral sum tau_i^2 dt` (default 0).
    #[serde(default)]
    pub effort: f64,
    /// Tracking term.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tracking: Option<TrackingSpec>,
    /// Weight on the mean thrust (N), subtracted: a positive weight rewards
    /// thrust (needs water with drag). Default 0.
    #[serde(default)]
    pub thrust: f64,
    /// Weight on the mean mechanical power of the torques (W). Default 0.
    #[serde(default)]
    pub power: f64,
}

/// A row on relative joint angles at mesh nodes (`ocp::AngleRow`), such as
/// the technique aims a taught rehab design writes back:
/// `lower <= sum c q_joint(node) <= upper` (rad).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AngleRowSpec {
    /// `[node, joint, coefficient]` terms; node 0 is the first mesh node,
    /// joint 0 the hip.
    pub terms: Vec<(usize, usize, f64)>,
    /// Least value (rad); absent: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lower: Option<f64>,
    /// Most value (rad); absent: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub upper: Option<f64>,
}

impl AngleRowSpec {
    /// The typed row, each term checked against the mesh's `intervals`.
    fn row(&self, file: &Path, k: usize, intervals: usize) -> Result<AngleRow, InputError> {
        let field = format!("optimize.angle_rows[{k}]");
        let bad_term = self
            .terms
            .iter()
            .any(|&(n, j, c)| n >= intervals || j >= NSEG || !c.is_finite());
        let bad_bound = [self.lower, self.upper]
            .iter()
            .flatten()
            .any(|v| !v.is_finite());
        if self.terms.is_empty() || bad_term || bad_bound {
            return Err(InputError::new(
                file,
                &field,
                "has an empty, out-of-range or non-finite entry",
                format!("give [node, joint, coefficient] terms with node below {intervals} and joint below {NSEG}, and finite bounds"),
            ));
        }
        Ok(AngleRow {
            terms: self.terms.clone(),
            lower: self.lower.unwrap_or(f64::NEG_INFINITY),
            upper: self.upper.unwrap_or(f64::INFINITY),
        })
    }

    /// The spec of a typed row.
    fn of(r: &AngleRow) -> Self {
        Self {
            terms: r.terms.clone(),
            lower: r.lower.is_finite().then_some(r.lower),
            upper: r.upper.is_finite().then_some(r.upper),
        }
    }
}

/// Constraints on cycle means over the horizon `[0, T]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct CycleSpec {
    /// Least mean thrust: mean x-force of the water on the leg (N).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_mean_thrust: Option<f64>,
    /// Most mean mechanical power of the torques, `mean tau . q'` (W).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_mean_power: Option<f64>,
}

/// Initial guess.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase", deny_unknown_fields)]
pub enum GuessSpec {
    /// Linear interpolation between boundary states (free entries: the
    /// other end's or zero), rates from the finite difference, torques zero.
    #[default]
    Linear,
    /// The tracking reference and its derivative, torques zero.
    Reference,
    /// A previous solution.json (path relative to the problem file).
    Solution(PathBuf),
}

/// Hessian model of the SQP (measurements: docs/tuning.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum HessianKind {
    /// Exact Lagrangian Hessian, each point's block convexified by clipping
    /// its eigenvalues.
    ExactClipped,
    /// Exact Lagrangian Hessian made positive definite for the QP by
    /// `rho J_E^T J_E` of the equality rows (sqp/augmented.rs), which keeps
    /// the QP's solution; Gauss-Newton in the iterations where no `rho`
    /// makes it definite (far from a solution).
    Exact,
    /// Objective Hessian only (Gauss-Newton for these least-squares costs); the default.
    GaussNewton,
}

impl Default for HessianKind {
    /// The SQP's default model (`SqpSettings::default`).
    fn default() -> Self {
        Self::of(SqpSettings::default().hessian)
    }
}

/// SQP settings; every default is documented here (measurements: docs/tuning.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverSpec {
    /// Iteration limit (default 200).
    #[serde(default = "d_maxit")]
    pub max_iterations: usize,
    /// Scaled primal feasibility tolerance (default 1e-8).
    #[serde(default = "d_tolp")]
    pub tol_primal: f64,
    /// Scaled dual (stationarity) tolerance (default 1e-6).
    #[serde(default = "d_told")]
    pub tol_dual: f64,
    /// Hessian model (default Gauss-Newton).
    #[serde(default)]
    pub hessian: HessianKind,
    /// Solver of the plain QPs: `clarabel` (the default) or `structured`
    /// (the stage-structured Riccati interior point, sqp/stage, where the
    /// NLP has a stage structure; Clarabel for the rest).
    #[serde(default, skip_serializing_if = "is_default_qp_solver")]
    pub qp_solver: QpSolver,
}

fn is_default_qp_solver(s: &QpSolver) -> bool {
    *s == QpSolver::default()
}

// the defaults are the SQP's own (`SqpSettings::default`), in one place
fn d_maxit() -> usize {
    SqpSettings::default().max_iterations
}
fn d_tolp() -> f64 {
    SqpSettings::default().tol_primal
}
fn d_told() -> f64 {
    SqpSettings::default().tol_dual
}

impl SolverSpec {
    /// The SQP settings these give (the rest at the SQP's defaults).
    pub fn settings(&self) -> SqpSettings {
        SqpSettings {
            max_iterations: self.max_iterations,
            tol_primal: self.tol_primal,
            tol_dual: self.tol_dual,
            hessian: self.hessian.model(),
            qp_solver: self.qp_solver,
            ..Default::default()
        }
    }
}

impl HessianKind {
    /// The SQP's Hessian model of this name.
    pub fn model(self) -> HessianModel {
        match self {
            HessianKind::ExactClipped => HessianModel::ExactConvexified,
            HessianKind::Exact => HessianModel::Exact,
            HessianKind::GaussNewton => HessianModel::GaussNewton,
        }
    }
}

impl Default for SolverSpec {
    fn default() -> Self {
        Self {
            max_iterations: d_maxit(),
            tol_primal: d_tolp(),
            tol_dual: d_told(),
            hessian: HessianKind::default(),
            qp_solver: QpSolver::default(),
        }
    }
}

/// The optimal-control problem.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OcpSpec {
    /// Torque convention of the controls.
    pub torque_convention: TorqueConvention,
    /// Horizon T (s).
    pub duration: f64,
    /// Mesh intervals N.
    pub intervals: usize,
    /// Collocation scheme.
    #[serde(default, with = "scheme_name")]
    pub transcription: Scheme,
    /// Initial-state constraints.
    #[serde(default)]
    pub initial_state: BoundarySpec,
    /// Final-state constraints.
    #[serde(default)]
    pub final_state: BoundarySpec,
    /// Periodicity `x(T) = x(0)`.
    #[serde(default)]
    pub periodic: bool,
    /// Objective.
    pub objective: ObjectiveSpec,
    /// Path limits.
    #[serde(default)]
    pub limits: LimitsSpec,
    /// Constraints on the horizon's mean thrust and power.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cycle: Option<CycleSpec>,
    /// Restrict every torque that is not held at zero to `b + A cos(omega t -
    /// tau)` (equation (7) with an offset) at this angular frequency (rad/s):
    /// a schedule a person or a device can follow.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub harmonic_torques: Option<f64>,
    /// Rows on the joint angles coupling mesh nodes.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub angle_rows: Vec<AngleRowSpec>,
    /// Initial guess.
    #[serde(default)]
    pub initial_guess: GuessSpec,
    /// SQP settings.
    #[serde(default)]
    pub solver: SolverSpec,
    /// Verification by re-simulation.
    #[serde(default)]
    pub verification: VerificationSpec,
}

/// How the optimal schedule is verified.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VerificationSpec {
    /// Largest limit crossing of the re-simulated motion still counted as
    /// inside the limits (rad; default 1e-3 rad = 0.057 degrees).
    #[serde(default = "d_vtol")]
    pub tolerance: f64,
}

fn d_vtol() -> f64 {
    1e-3
}

impl Default for VerificationSpec {
    fn default() -> Self {
        Self {
            tolerance: d_vtol(),
        }
    }
}

fn opt_vec(
    file: &Path,
    field: &str,
    v: &[Option<f64>],
    absent: f64,
) -> Result<SVector<f64, NSEG>, InputError> {
    let filled: Vec<f64> = v.iter().map(|x| x.unwrap_or(absent)).collect();
    if filled.len() != NSEG {
        return Err(InputError::new(
            file,
            field,
            format!("has {} values", filled.len()),
            "give one per joint (hip, knee, ankle, toes); null for none",
        ));
    }
    Ok(SVector::from_fn(|i, _| filled[i]))
}

/// Parse bounds, checking lower <= upper and that numbers are not NaN.
pub fn bounds(file: &Path, field: &str, b: &Option<BoundsSpec>) -> Result<Bounds, InputError> {
    let Some(b) = b else {
        return Ok(Bounds::free());
    };
    let lower = opt_vec(file, &format!("{field}.lower"), &b.lower, f64::NEG_INFINITY)?;
    let upper = opt_vec(file, &format!("{field}.upper"), &b.upper, f64::INFINITY)?;
    for i in 0..NSEG {
        if lower[i] > upper[i] {
            return Err(InputError::new(
                file,
                format!("{field}.lower[{i}]"),
                format!(
                    "lower bound {} is above the upper bound {}",
                    lower[i], upper[i]
                ),
                "make lower <= upper",
            ));
        }
    }
    Ok(Bounds { lower, upper })
}

fn boundary(file: &Path, field: &str, b: &BoundarySpec) -> Result<Boundary, InputError> {
    let mut out: Boundary = ([None; NSEG], [None; NSEG]);
    for (name, src, dst) in [("phi", &b.phi, &mut out.0), ("dphi", &b.dphi, &mut out.1)] {
        if let Some(v) = src {
            if v.len() != NSEG {
                return Err(InputError::new(
                    file,
                    format!("{field}.{name}"),
                    format!("has {} values", v.len()),
                    "give one per joint; null for free",
                ));
            }
            for (i, x) in v.iter().enumerate() {
                if let Some(x) = x {
                    finite(file, &format!("{field}.{name}[{i}]"), *x)?;
                }
                dst[i] = *x;
            }
        }
    }
    Ok(out)
}

impl OcpSpec {
    /// Initial and final boundary states.
    pub fn boundaries(&self, file: &Path) -> Result<(Boundary, Boundary), InputError> {
        Ok((
            boundary(file, "optimize.initial_state", &self.initial_state)?,
            boundary(file, "optimize.final_state", &self.final_state)?,
        ))
    }

    /// All path limits: (relative, absolute, rate, torque).
    pub fn all_bounds(&self, file: &Path) -> Result<[Bounds; 4], InputError> {
        let l = &self.limits;
        Ok([
            bounds(file, "optimize.limits.relative", &l.relative)?,
            bounds(file, "optimize.limits.absolute", &l.absolute)?,
            bounds(file, "optimize.limits.rate", &l.rate)?,
            bounds(file, "optimize.limits.torque", &l.torque)?,
        ])
    }

    /// Load-time checks: the problem can make sense (in this order: the
    /// cycle terms, the mesh and solver, the objective, the boundary states).
    pub fn validate(&self, file: &Path, chain: &PlanarChain<NSEG>) -> Result<(), InputError> {
        self.check_cycle_terms(file, chain)?;
        self.check_mesh_and_solver(file)?;
        self.check_objective(file)?;
        self.check_boundaries(file, chain)
    }

    /// Horizon, thrust and power terms, harmonic torques; thrust needs drag.
    fn check_cycle_terms(&self, file: &Path, chain: &PlanarChain<NSEG>) -> Result<(), InputError> {
        positive(file, "optimize.duration", self.duration)?;
        finite(file, "optimize.objective.thrust", self.objective.thrust)?;
        if let Some(w) = self.harmonic_torques {
            positive(file, "optimize.harmonic_torques", w)?;
        }
        finite(file, "optimize.objective.power", self.objective.power)?;
        let c = self.cycle.clone().unwrap_or_default();
        if let Some(v) = c.min_mean_thrust {
            finite(file, "optimize.cycle.min_mean_thrust", v)?;
        }
        if let Some(v) = c.max_mean_power {
            finite(file, "optimize.cycle.max_mean_power", v)?;
        }
        let drag = chain.water.as_ref().is_some_and(|w| w.has_drag());
        for (used, field) in [
            (self.objective.thrust != 0.0, "optimize.objective.thrust"),
            (
                c.min_mean_thrust.is_some(),
                "optimize.cycle.min_mean_thrust",
            ),
        ] {
            if used && !drag {
                return Err(InputError::new(
                    file,
                    field,
                    "needs the water's drag, and this leg is dry (or has drag off)",
                    "add a `water` section (or use the model_w preset) with drag on, or remove the thrust term",
                ));
            }
        }
        Ok(())
    }

    /// Mesh size for the scheme, verification tolerance, SQP settings.
    fn check_mesh_and_solver(&self, file: &Path) -> Result<(), InputError> {
        let min_n = self.transcription.min_intervals();
        if self.intervals < min_n {
            return Err(InputError::new(
                file,
                "optimize.intervals",
                format!("{} is too few mesh intervals", self.intervals),
                format!("use at least {min_n} (typically 25-400)"),
            ));
        }
        if self.intervals > 20_000 {
            return Err(InputError::new(
                file,
                "optimize.intervals",
                format!(
                    "{} intervals is beyond what this solver is meant for",
                    self.intervals
                ),
                "use at most 20000",
            ));
        }
        crate::io::error::non_negative(
            file,
            "optimize.verification.tolerance",
            self.verification.tolerance,
        )?;
        let s = &self.solver;
        positive(file, "optimize.solver.tol_primal", s.tol_primal)?;
        positive(file, "optimize.solver.tol_dual", s.tol_dual)?;
        if !(1..=100_000).contains(&s.max_iterations) {
            return Err(InputError::new(
                file,
                "optimize.solver.max_iterations",
                format!("{} is outside the allowed range 1-100000", s.max_iterations),
                "allow 1-100000 SQP iterations (default 200)",
            ));
        }
        Ok(())
    }

    /// Objective weights, the tracking reference, a guess that needs it.
    fn check_objective(&self, file: &Path) -> Result<(), InputError> {
        let obj = &self.objective;
        finite(file, "optimize.objective.effort", obj.effort)?;
        if obj.effort < 0.0 {
            return Err(InputError::new(
                file,
                "optimize.objective.effort",
                "is negative",
                "use a weight >= 0",
            ));
        }
        if let Some(t) = &obj.tracking {
            finite(file, "optimize.objective.tracking.weight", t.weight)?;
            if t.weight < 0.0 {
                return Err(InputError::new(
                    file,
                    "optimize.objective.tracking.weight",
                    "is negative",
                    "use a weight >= 0",
                ));
            }
            if let Some(w) = &t.joint_weights {
                let w = vector(file, "optimize.objective.tracking.joint_weights", w)?;
                if w.iter().any(|x| *x < 0.0) {
                    return Err(InputError::new(
                        file,
                        "optimize.objective.tracking.joint_weights",
                        "has a negative weight",
                        "use weights >= 0",
                    ));
                }
            }
            if let ReferenceSpec::Sinusoid { omega, .. } = &t.reference {
                finite(
                    file,
                    "optimize.objective.tracking.reference.sinusoid.omega",
                    *omega,
                )?;
            }
        } else if self.initial_guess == GuessSpec::Reference {
            return Err(InputError::new(
                file,
                "optimize.initial_guess",
                "is `reference` but there is no tracking reference",
                "use `linear` or add objective.tracking",
            ));
        }
        if obj.effort == 0.0 && obj.tracking.as_ref().is_none_or(|t| t.weight == 0.0) {
            return Err(InputError::new(
                file,
                "optimize.objective",
                "has no term with a positive weight",
                "set `effort` > 0 or add a tracking term",
            ));
        }
        Ok(())
    }

    /// Fixed boundary states inside the limits; no final state if periodic.
    fn check_boundaries(&self, file: &Path, chain: &PlanarChain<NSEG>) -> Result<(), InputError> {
        let [rel, abs, rate, _tq] = self.all_bounds(file)?;
        let (b0, b1) = self.boundaries(file)?;
        // fixed boundary states must lie inside the bounds
        for (name, b) in [
            ("optimize.initial_state", &b0),
            ("optimize.final_state", &b1),
        ] {
            let phi = SVector::<f64, NSEG>::from_fn(|i, _| b.0[i].unwrap_or(f64::NAN));
            for i in 0..NSEG {
                if let Some(p) = b.0[i] {
                    if p < abs.lower[i] || p > abs.upper[i] {
                        return Err(InputError::new(
                            file,
                            format!("{name}.phi[{i}]"),
                            format!(
                                "{p} is outside the absolute-angle limits [{}, {}]",
                                abs.lower[i], abs.upper[i]
                            ),
                            "move the boundary state inside the limits or widen them",
                        ));
                    }
                }
            }
            let q = chain.relative_angles(&phi);
            for i in 0..NSEG {
                let known = b.0[i].is_some() && (i == 0 || b.0[i - 1].is_some());
                if known && (q[i] < rel.lower[i] - 1e-12 || q[i] > rel.upper[i] + 1e-12) {
                    return Err(InputError::new(file, format!("{name}.phi[{i}]"), format!("gives relative joint angle q{} = {:.6} rad, outside the joint limits [{}, {}]", i + 1, q[i], rel.lower[i], rel.upper[i]), "move the boundary state inside the joint limits or widen them"));
                }
            }
            let dphi = SVector::<f64, NSEG>::from_fn(|i, _| b.1[i].unwrap_or(f64::NAN));
            let dq = PlanarChain::<NSEG>::relative_rates(&dphi);
            for i in 0..NSEG {
                let known = b.1[i].is_some() && (i == 0 || b.1[i - 1].is_some());
                if known && (dq[i] < rate.lower[i] || dq[i] > rate.upper[i]) {
                    return Err(InputError::new(
                        file,
                        format!("{name}.dphi[{i}]"),
                        format!(
                            "gives joint rate {:.6} rad/s outside the rate limits",
                            dq[i]
                        ),
                        "change the boundary rates or widen the rate limits",
                    ));
                }
            }
        }
        if self.periodic && (b1.0.iter().any(|x| x.is_some()) || b1.1.iter().any(|x| x.is_some())) {
            return Err(InputError::new(
                file,
                "optimize.final_state",
                "is given for a periodic problem",
                "remove final_state (periodicity fixes it) or set periodic to false",
            ));
        }
        Ok(())
    }
}

/// Serde of a [`Scheme`] by its name ([`Scheme::NAMES`], the one list).
pub mod scheme_name {
    use crate::ocp::Scheme;
    use serde::{de::Error, Deserialize, Deserializer, Serializer};

    /// Write the name.
    pub fn serialize<S: Serializer>(s: &Scheme, ser: S) -> Result<S::Ok, S::Error> {
        ser.serialize_str(s.name())
    }

    /// Read a name, rejecting unknown ones with the list of known ones.
    pub fn deserialize<'de, D: Deserializer<'de>>(de: D) -> Result<Scheme, D::Error> {
        let name = String::deserialize(de)?;
        Scheme::from_name(&name).ok_or_else(|| Error::unknown_variant(&name, &Scheme::NAMES))
    }
}

impl OcpSpec {
    /// Validate the section for `chain` and convert it into the typed
    /// problem, reading the reference table and warm-start solution it names.
    pub fn problem(
        &self,
        file: &Path,
        chain: &PlanarChain<NSEG>,
    ) -> Result<crate::ocp::ControlProblem, InputError> {
        self.validate(file, chain)?;
        let [relative, absolute, rate, torque] = self.all_bounds(file)?;
        let (b0, b1) = self.boundaries(file)?;
        let reference = reference(self, file)?;
        let tracking = match (&self.objective.tracking, reference) {
            (Some(t), Some(reference)) => Some(crate::ocp::Tracking {
                weight: t.weight,
                joint_weights: match &t.joint_weights {
                    Some(w) => vector(file, "optimize.objective.tracking.joint_weights", w)?,
                    None => SVector::repeat(1.0),
                },
                reference,
            }),
            _ => None,
        };
        let initial_guess = match &self.initial_guess {
            GuessSpec::Linear => crate::ocp::Guess::Linear,
            GuessSpec::Reference => crate::ocp::Guess::Reference,
            GuessSpec::Solution(path) => {
                let full = resolve(file, path);
                crate::ocp::Guess::Solution(warm_start(read_solution(
                    &full,
                    file,
                    "optimize.initial_guess.solution",
                )?))
            }
        };
        let c = self.cycle.clone().unwrap_or_default();
        Ok(crate::ocp::ControlProblem {
            torque_convention: self.torque_convention,
            duration: self.duration,
            intervals: self.intervals,
            transcription: self.transcription,
            initial_state: b0,
            final_state: b1,
            periodic: self.periodic,
            objective: crate::ocp::ObjectiveWeights {
                effort: self.objective.effort,
                tracking,
                thrust: self.objective.thrust,
                power: self.objective.power,
            },
            limits: crate::ocp::Limits {
                relative,
                absolute,
                rate,
                torque,
            },
            cycle: crate::ocp::Cycle {
                min_mean_thrust: c.min_mean_thrust,
                max_mean_power: c.max_mean_power,
            },
            harmonic_torques: self.harmonic_torques,
            angle_rows: self
                .angle_rows
                .iter()
                .enumerate()
                .map(|(k, r)| r.row(file, k, self.intervals))
                .collect::<Result<_, _>>()?,
            initial_guess,
            solver: self.solver.settings(),
            verification: crate::ocp::VerificationSettings {
                tolerance: self.verification.tolerance,
            },
        })
    }
}

/// Validate `spec` for `chain`, read its data files and transcribe it: the
/// problem file's `optimize` section to an NLP and its initial guess.
pub fn transcribe(
    spec: &OcpSpec,
    file: &Path,
    chain: PlanarChain<NSEG>,
) -> Result<Transcribed, InputError> {
    let problem = spec.problem(file, &chain)?;
    Ok(crate::transcription::transcribe(&problem, chain))
}

/// The typed problem's warm start from a solution.json's record.
fn warm_start(r: SolutionRecord) -> crate::ocp::SolutionTrajectory {
    crate::ocp::SolutionTrajectory {
        time: r.time,
        phi: r.phi,
        dphi: r.dphi,
        torque: r.torque,
        ddphi: r.ddphi,
    }
}

/// The reference of the tracking term, if any, read and checked.
fn reference(spec: &OcpSpec, file: &Path) -> Result<Option<crate::ocp::Reference>, InputError> {
    use crate::ocp::{Reference, SinusoidReference};
    let Some(tr) = &spec.objective.tracking else {
        return Ok(None);
    };
    let f = "optimize.objective.tracking.reference";
    Ok(Some(match &tr.reference {
        ReferenceSpec::Sinusoid {
            offset,
            amplitude,
            omega,
            phase,
        } => Reference::Sinusoid(SinusoidReference {
            offset: per_joint(file, &format!("{f}.sinusoid.offset"), offset)?,
            amplitude: per_joint(file, &format!("{f}.sinusoid.amplitude"), amplitude)?,
            omega: *omega,
            phase: per_joint(file, &format!("{f}.sinusoid.phase"), phase)?,
        }),
        ReferenceSpec::Table(p) => Reference::Table(reference_table(file, &resolve(file, p))?),
    }))
}

/// A reference table `time,phi1..phi4`, times increasing.
fn reference_table(file: &Path, full: &Path) -> Result<crate::ocp::TableReference, InputError> {
    let f = "optimize.objective.tracking.reference";
    let text = std::fs::read_to_string(full).map_err(|e| {
        InputError::new(
            file,
            format!("{f}.table"),
            format!("cannot read data file {} ({e})", full.display()),
            "fix the path (relative to the problem file)",
        )
    })?;
    let tab = read_csv(full, &text)?;
    if tab.header.len() != NSEG + 1 || tab.header[0] != "time" || tab.rows.len() < 2 {
        return Err(InputError::new(
            full,
            "header",
            "a reference table needs `time,phi1,phi2,phi3,phi4` and at least 2 rows",
            "fix the table",
        ));
    }
    let mut t = Vec::new();
    let mut phi = Vec::new();
    for (r, row) in tab.rows.iter().enumerate() {
        if t.last().is_some_and(|&p: &f64| row[0] <= p) {
            return Err(InputError::new(
                full,
                format!("time (row {})", r + 1),
                "does not increase",
                "sort the rows by time",
            ));
        }
        t.push(row[0]);
        phi.push(SVector::from_fn(|i, _| row[i + 1]));
    }
    Ok(crate::ocp::TableReference { t, phi })
}

impl OcpSpec {
    /// A problem built in code (rehab's legs) written as an `optimize`
    /// section, for the problem.json record of a run: shared per-joint
    /// values as one number, free bounds and boundary entries as `null`,
    /// absent groups left out.  `None` for a problem with a reference
    /// table or a warm start, whose files the typed problem no longer names.
    pub fn from_problem(p: &crate::ocp::ControlProblem) -> Option<OcpSpec> {
        let tracking = match &p.objective.tracking {
            None => None,
            Some(t) => Some(TrackingSpec {
                weight: t.weight,
                joint_weights: (t.joint_weights != SVector::<f64, NSEG>::repeat(1.0))
                    .then(|| t.joint_weights.iter().copied().collect()),
                reference: match &t.reference {
                    crate::ocp::Reference::Sinusoid(s) => ReferenceSpec::Sinusoid {
                        offset: per_joint_spec(&s.offset),
                        amplitude: per_joint_spec(&s.amplitude),
                        omega: s.omega,
                        phase: per_joint_spec(&s.phase),
                    },
                    crate::ocp::Reference::Table(_) => return None,
                },
            }),
        };
        let initial_guess = match &p.initial_guess {
            crate::ocp::Guess::Linear => GuessSpec::Linear,
            crate::ocp::Guess::Reference => GuessSpec::Reference,
            crate::ocp::Guess::Solution(_) => return None,
        };
        let l = &p.limits;
        let c = &p.cycle;
        Some(OcpSpec {
            torque_convention: p.torque_convention,
            duration: p.duration,
            intervals: p.intervals,
            transcription: p.transcription,
            initial_state: boundary_spec(&p.initial_state),
            final_state: boundary_spec(&p.final_state),
            periodic: p.periodic,
            objective: ObjectiveSpec {
                effort: p.objective.effort,
                tracking,
                thrust: p.objective.thrust,
                power: p.objective.power,
            },
            limits: LimitsSpec {
                relative: bounds_spec(&l.relative),
                absolute: bounds_spec(&l.absolute),
                rate: bounds_spec(&l.rate),
                torque: bounds_spec(&l.torque),
            },
            cycle: (c.min_mean_thrust.is_some() || c.max_mean_power.is_some()).then_some(
                CycleSpec {
                    min_mean_thrust: c.min_mean_thrust,
                    max_mean_power: c.max_mean_power,
                },
            ),
            harmonic_torques: p.harmonic_torques,
            angle_rows: p.angle_rows.iter().map(AngleRowSpec::of).collect(),
            initial_guess,
            solver: SolverSpec {
                max_iterations: p.solver.max_iterations,
                tol_primal: p.solver.tol_primal,
                tol_dual: p.solver.tol_dual,
                hessian: HessianKind::of(p.solver.hessian),
                qp_solver: p.solver.qp_solver,
            },
            verification: VerificationSpec {
                tolerance: p.verification.tolerance,
            },
        })
    }
}

impl HessianKind {
    /// The name of an SQP Hessian model.
    pub fn of(model: HessianModel) -> Self {
        match model {
            HessianModel::ExactConvexified => HessianKind::ExactClipped,
            HessianModel::Exact => HessianKind::Exact,
            HessianModel::GaussNewton => HessianKind::GaussNewton,
        }
    }
}

/// One number when every joint shares it, else one per joint.
fn per_joint_spec(v: &SVector<f64, NSEG>) -> PerJoint {
    if v.iter().all(|x| *x == v[0]) {
        PerJoint::Shared(v[0])
    } else {
        PerJoint::Each(v.iter().copied().collect())
    }
}

/// `null` for free entries; no list when every entry is free.
fn boundary_spec(b: &Boundary) -> BoundarySpec {
    let list = |v: &[Option<f64>; NSEG]| v.iter().any(|x| x.is_some()).then(|| v.to_vec());
    BoundarySpec {
        phi: list(&b.0),
        dphi: list(&b.1),
    }
}

/// `null` for infinite bounds; none when every bound is infinite.
fn bounds_spec(b: &Bounds) -> Option<BoundsSpec> {
    let list = |v: &SVector<f64, NSEG>| -> Vec<Option<f64>> {
        v.iter().map(|x| x.is_finite().then_some(*x)).collect()
    };
    let any = b.lower.iter().chain(b.upper.iter()).any(|x| x.is_finite());
    any.then(|| BoundsSpec {
        lower: list(&b.lower),
        upper: list(&b.upper),
    })
}
