//! Problem files: JSON read with serde (unknown fields rejected), validated,
//! and turned into the library's types.  A problem round-trips: it can be
//! written back with every default filled in.

use crate::integrate::Dopri5Settings;
use crate::io::error::{finite, non_negative, positive, InputError};
use crate::model::presets::{self, Sex};
use crate::model::{PassiveJoints, PlanarChain, Segment, TorqueConvention};
use crate::torque::{CosineTorque, Interpolation, TableTorque, TorqueLaw};
use nalgebra::SVector;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub use crate::model::NSEG;

/// What a problem file asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Task {
    /// Forward simulation under a torque law.
    Simulate,
    /// Trajectory optimisation.
    Optimize,
    /// Parameter identification.
    Fit,
}

/// A whole problem file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Problem {
    /// Name; results go to `results/<name>/` by default.
    pub name: String,
    /// Free text saying what the problem is and where its numbers come from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// The task.
    pub task: Task,
    /// The leg model.
    pub model: ModelSpec,
    /// Passive joint stiffness and damping (default none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joints: Option<JointsSpec>,
    /// How the swimmer lies (default: `hanging` in air, `prone` for Model W).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub posture: Option<super::water::Posture>,
    /// The water (default none: dry; Model W brings its own).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub water: Option<super::water::WaterSpec>,
    /// The torque schedule (simulate).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torque: Option<TorqueSpec>,
    /// Initial state (simulate).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial: Option<StateSpec>,
    /// A second leg kicking from the same fixed hip (simulate).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub second_leg: Option<super::legs::SecondLegSpec>,
    /// Duration, integrator and output (simulate).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub simulation: Option<SimulationSpec>,
    /// The optimal-control problem (optimize).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub optimize: Option<crate::spec::ocp::OcpSpec>,
    /// A rehabilitation kick (optimize): protocol, kick, goal, margin, uncertainty.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rehab: Option<crate::spec::rehab::RehabSpec>,
    /// Design the kick on the 3D leg (optimize): the out-of-plane axes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub leg3d: Option<crate::spec::leg3d::Leg3dSpec>,
    /// The parameter identification (fit).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fit: Option<super::fit::FitSpec>,
}

/// The leg model, by preset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "preset", rename_all = "lowercase", deny_unknown_fields)]
pub enum ModelSpec {
    /// Model P: unit lengths, unit distal point masses, g = 1.
    Paper,
    /// An adult leg from body mass and height (de Leva 1996).
    Adult {
        /// Body mass (kg).
        body_mass: f64,
        /// Body height (m).
        height: f64,
        /// Which de Leva table (default male; a rehab problem must say).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        sex: Option<Sex>,
        /// A de Leva-format CSV to use instead of the shipped table, relative
        /// to the problem file.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        table: Option<PathBuf>,
        /// Gravity (default 9.81 m/s^2).
        #[serde(default = "default_gravity")]
        gravity: f64,
    },
    /// Model W of benchmarks.md: the 75 kg adult leg with its passive
    /// joints, prone in water (the `joints` and `water` sections override).
    #[serde(rename = "model_w")]
    ModelW,
    /// Segments given explicitly.
    Custom {
        /// Thigh, shank, foot, toes.
        segments: Vec<Segment>,
        /// Gravity (m/s^2).
        gravity: f64,
    },
    /// The 3D model of equations (1)-(9): SE(3) segments, flexible joints
    /// (see `crate::spec::full3d`); simulate only.
    Full3d(Box<crate::spec::full3d::Full3dSpec>),
}

/// The de Leva table of a model that does not say (male).
pub const DEFAULT_SEX: Sex = Sex::Male;
fn default_gravity() -> f64 {
    9.81
}

/// Passive viscoelastic joints, one value per joint (hip first).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointsSpec {
    /// Stiffness (N m/rad) on the relative angle.
    #[serde(default)]
    pub stiffness: Option<Vec<f64>>,
    /// Damping (N m s/rad) on the relative rate.
    #[serde(default)]
    pub damping: Option<Vec<f64>>,
    /// Rest angles (relative, rad) the springs pull towards (default 0: the
    /// leg straight; a rehab run writes the anatomical rest it used).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rest: Option<Vec<f64>>,
}

/// One value shared by every joint, or one per joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum PerJoint {
    /// The same for all joints.
    Shared(f64),
    /// One per joint, hip first.
    Each(Vec<f64>),
}

/// Amplitudes given, or drawn uniformly from `center +/- half_width` with a
/// recorded seed (ChaCha8, reproducible across platforms).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum AmplitudeSpec {
    /// Explicit, one per joint.
    Each(Vec<f64>),
    /// Drawn.
    Draw {
        /// Seed of the generator.
        seed: u64,
        /// Centre of the uniform interval.
        center: f64,
        /// Half-width of the uniform interval.
        half_width: f64,
    },
}

/// A torque schedule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TorqueSpec {
    /// `absolute` (the paper's T_i) or `joint` (muscle torques).
    pub convention: TorqueConvention,
    /// The law.
    pub law: LawSpec,
}

/// The torque law.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
pub enum LawSpec {
    /// No torque.
    Zero,
    /// Equation (7): `A_i cos(omega_i (t - d_i))`.
    Cosine {
        /// Amplitudes.
        amplitude: AmplitudeSpec,
        /// Angular frequency (rad/s), shared or per joint.
        omega: PerJoint,
        /// Delays (s), shared or per joint.
        delay: PerJoint,
        /// Constant offsets added to the cosines (N m), default 0.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        offset: Option<PerJoint>,
    },
    /// A CSV table: a `time` column (s), then one torque column per joint.
    Table {
        /// Path relative to the problem file.
        file: PathBuf,
        /// Interpolation between rows (default linear).
        #[serde(default)]
        interpolation: Interpolation,
    },
}

/// A state in absolute angles (radians, from the horizontal).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateSpec {
    /// Angles (rad).
    pub phi: Vec<f64>,
    /// Rates (rad/s), default zero.
    #[serde(default)]
    pub dphi: Option<Vec<f64>>,
}

/// Which integrator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum IntegratorKind {
    /// Fixed-step RK4.
    Rk4,
    /// Adaptive Dormand-Prince 5(4).
    Adaptive,
}

/// Simulation settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationSpec {
    /// Simulated time (s).
    pub duration: f64,
    /// Integrator.
    pub integrator: IntegratorKind,
    /// RK4 step (s), default 1e-3.
    #[serde(default = "default_step")]
    pub step: f64,
    /// Spacing of the output samples (s), default 0.01.
    #[serde(default = "default_output")]
    pub output_interval: f64,
    /// Adaptive tolerances.
    #[serde(default)]
    pub adaptive: Dopri5Settings,
}

fn default_step() -> f64 {
    1e-3
}
fn default_output() -> f64 {
    0.01
}

/// Read and parse a problem file; every failure names the file and field.
pub fn load(path: &Path) -> Result<Problem, InputError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        InputError::new(
            path,
            "",
            format!("cannot read the problem file ({e})"),
            "check the path given to --problem",
        )
    })?;
    parse(path, &text)
}

/// Parse problem text (the path is for messages only).
pub fn parse(path: &Path, text: &str) -> Result<Problem, InputError> {
    if let Ok(v) = serde_json::from_str::<serde_json::Value>(text) {
        if !v.is_object() {
            let kind = match v {
                serde_json::Value::Array(_) => "an array",
                serde_json::Value::String(_) => "a string",
                serde_json::Value::Number(_) => "a number",
                serde_json::Value::Bool(_) => "a boolean",
                _ => "null",
            };
            return Err(InputError::new(
                path,
                "",
                format!("holds {kind}, not a problem"),
                "write one JSON object {\"name\": .., \"task\": .., ...}",
            ));
        }
    }
    let de = &mut serde_json::Deserializer::from_str(text);
    let p: Problem = serde_path_to_error::deserialize(de).map_err(|e| {
        let field = e.path().to_string();
        let inner = e.into_inner();
        let mut msg = inner.to_string();
        // serde_json appends " at line L column C"; we report it separately
        if let Some(i) = msg.rfind(" at line ") {
            msg.truncate(i);
        }
        let hint = if msg.contains("unknown field") {
            "remove the field or correct its spelling"
        } else if msg.contains("missing field") {
            "add the field"
        } else if msg.contains("expected value") && text_has_nonfinite(text)
            || msg.contains("expected ident")
            || msg.contains("invalid number")
        {
            "NaN and Infinity are not JSON numbers: write a finite number"
        } else if inner.is_syntax() || inner.is_eof() {
            "fix the JSON syntax"
        } else {
            "give a value of the type shown"
        };
        let mut err = InputError::new(
            path,
            if field == "." { String::new() } else { field },
            msg,
            hint,
        );
        err.position = Some((inner.line(), inner.column()));
        err
    })?;
    Ok(p)
}

/// Whether the text spells a non-finite number JSON cannot hold.
fn text_has_nonfinite(text: &str) -> bool {
    ["NaN", "Infinity", "inf", "nan"]
        .iter()
        .any(|w| text.contains(w))
}

/// Resolve a path from a problem file relative to that file's directory.
pub fn resolve(problem_file: &Path, p: &Path) -> PathBuf {
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        problem_file.parent().unwrap_or(Path::new(".")).join(p)
    }
}

/// One finite value per joint from a shared value or a list.
pub fn per_joint(file: &Path, field: &str, v: &PerJoint) -> Result<SVector<f64, NSEG>, InputError> {
    match v {
        PerJoint::Shared(x) => Ok(SVector::repeat(finite(file, field, *x)?)),
        PerJoint::Each(xs) => vector(file, field, xs),
    }
}

/// The de Leva table's text and its path: the shipped one, or `table`
/// (relative to the problem file) read from disk; `field` names it in errors.
pub fn deleva_table(
    file: &Path,
    field: &str,
    table: Option<&Path>,
) -> Result<(String, PathBuf), InputError> {
    let Some(t) = table else {
        return Ok((
            presets::DELEVA_TABLE.to_string(),
            PathBuf::from("data/anthropometry_deleva1996.csv"),
        ));
    };
    let full = resolve(file, t);
    let text = std::fs::read_to_string(&full).map_err(|e| {
        InputError::new(
            file,
            field,
            format!("cannot read data file {} ({e})", full.display()),
            "fix the path (relative to the problem file) or remove `table` to use the shipped de Leva table",
        )
    })?;
    Ok((text, full))
}

/// A vector of exactly `NSEG` finite numbers.
pub fn vector(file: &Path, field: &str, xs: &[f64]) -> Result<SVector<f64, NSEG>, InputError> {
    if xs.len() != NSEG {
        return Err(InputError::new(
            file,
            field,
            format!("has {} values, the leg has {NSEG} joints", xs.len()),
            "give one value per joint: hip, knee, ankle, toes",
        ));
    }
    let mut v = SVector::zeros();
    for (i, x) in xs.iter().enumerate() {
        v[i] = finite(file, &format!("{field}[{i}]"), *x)?;
    }
    Ok(v)
}

impl JointsSpec {
    /// `joints` with the values this section gives, checked.
    fn apply(
        &self,
        file: &Path,
        mut joints: PassiveJoints<NSEG>,
    ) -> Result<PassiveJoints<NSEG>, InputError> {
        if let Some(k) = &self.stiffness {
            joints.stiffness = vector(file, "joints.stiffness", k)?;
            for i in 0..NSEG {
                non_negative(file, &format!("joints.stiffness[{i}]"), joints.stiffness[i])?;
            }
        }
        if let Some(c) = &self.damping {
            joints.damping = vector(file, "joints.damping", c)?;
            for i in 0..NSEG {
                non_negative(file, &format!("joints.damping[{i}]"), joints.damping[i])?;
            }
        }
        if let Some(r) = &self.rest {
            joints.rest = vector(file, "joints.rest", r)?;
            for i in 0..NSEG {
                if joints.rest[i].abs() > std::f64::consts::PI {
                    return Err(InputError::new(
                        file,
                        format!("joints.rest[{i}]"),
                        format!("{} rad is more than half a turn", joints.rest[i]),
                        "give a relative angle within -pi..pi rad",
                    ));
                }
            }
        }
        Ok(joints)
    }
}

impl Problem {
    /// The chain described by `model` and `joints`.
    pub fn chain(&self, file: &Path) -> Result<PlanarChain<NSEG>, InputError> {
        let chain = self.model_chain(file)?;
        let model_w = self.model == ModelSpec::ModelW;
        // posture: pelvis angle and sense of gravity
        let posture = self.posture.unwrap_or(if model_w {
            super::water::Posture::Prone
        } else {
            super::water::Posture::Hanging
        });
        let (pelvis, sign) = posture.frame();
        let chain = PlanarChain::new(chain.segments, sign * chain.gravity.abs(), pelvis)
            .with_joints(chain.joints);
        let joints = match &self.joints {
            Some(j) => j.apply(file, chain.joints)?,
            None => chain.joints,
        };
        let chain = chain.with_joints(joints);
        match (&self.water, model_w) {
            (Some(w), _) => w.apply(file, chain),
            (None, true) => super::water::WaterSpec::default().apply(file, chain),
            (None, false) => Ok(chain),
        }
    }

    /// The chain of the `model` section alone, checked (its preset's posture).
    fn model_chain(&self, file: &Path) -> Result<PlanarChain<NSEG>, InputError> {
        Ok(match &self.model {
            ModelSpec::Paper => presets::paper(),
            ModelSpec::ModelW => presets::model_w(),
            ModelSpec::Adult {
                body_mass,
                height,
                sex,
                table,
                gravity,
            } => {
                positive(file, "model.body_mass", *body_mass)?;
                positive(file, "model.height", *height)?;
                non_negative(file, "model.gravity", *gravity)?;
                let (text, tfile) = deleva_table(file, "model.table", table.as_deref())?;
                let fr =
                    presets::deleva_fractions(&text, sex.unwrap_or(DEFAULT_SEX)).map_err(|e| {
                        InputError::new(
                            &tfile,
                            "",
                            e.to_string(),
                            "use a table in de Leva's format",
                        )
                    })?;
                let mut c = presets::adult(*body_mass, *height, &fr);
                c = PlanarChain::new(c.segments, *gravity, c.pelvis_angle);
                c
            }
            ModelSpec::Custom { segments, gravity } => {
                if segments.len() != NSEG {
                    return Err(InputError::new(
                        file,
                        "model.segments",
                        format!("has {} segments", segments.len()),
                        "give four: thigh, shank, foot, toes",
                    ));
                }
                let mut segs = [segments[0]; NSEG];
                for (i, s) in segments.iter().enumerate() {
                    let f = |n: &str| format!("model.segments[{i}].{n}");
                    positive(file, &f("length"), s.length)?;
                    positive(file, &f("mass"), s.mass)?;
                    non_negative(file, &f("com"), s.com)?;
                    non_negative(file, &f("inertia"), s.inertia)?;
                    segs[i] = *s;
                }
                non_negative(file, "model.gravity", *gravity)?;
                PlanarChain::new(segs, *gravity, -std::f64::consts::FRAC_PI_2)
            }
            ModelSpec::Full3d(_) => {
                return Err(InputError::new(
                    file,
                    "model.preset",
                    "`full3d` is the 3D model, not a planar chain",
                    "use it with task `simulate`, or a planar preset here",
                ))
            }
        })
    }

    /// The torque law and its convention (simulate problems).
    pub fn torque_law(
        &self,
        file: &Path,
    ) -> Result<(TorqueLaw<NSEG>, TorqueConvention), InputError> {
        let spec = self.torque.as_ref().ok_or_else(|| {
            InputError::new(file, "torque", "is missing", "add a torque schedule (e.g. {\"convention\": \"absolute\", \"law\": {\"type\": \"zero\"}})")
        })?;
        let law = match &spec.law {
            LawSpec::Zero => TorqueLaw::Zero,
            LawSpec::Cosine {
                amplitude,
                omega,
                delay,
                offset,
            } => TorqueLaw::Cosine(CosineTorque {
                amplitude: amplitudes(file, amplitude)?,
                omega: per_joint(file, "torque.law.omega", omega)?,
                delay: per_joint(file, "torque.law.delay", delay)?,
                offset: match offset {
                    Some(o) => per_joint(file, "torque.law.offset", o)?,
                    None => SVector::zeros(),
                },
            }),
            LawSpec::Table {
                file: tf,
                interpolation,
            } => {
                let full = resolve(file, tf);
                TorqueLaw::Table(read_torque_table(&full, *interpolation, file)?)
            }
        };
        Ok((law, spec.convention))
    }

    /// The initial state (default: hanging at rest for Model P's pelvis).
    pub fn initial_state(
        &self,
        file: &Path,
    ) -> Result<(SVector<f64, NSEG>, SVector<f64, NSEG>), InputError> {
        let s = self.initial.as_ref().ok_or_else(|| {
            InputError::new(
                file,
                "initial",
                "is missing",
                "add {\"phi\": [..4 angles in rad..]}",
            )
        })?;
        let phi = vector(file, "initial.phi", &s.phi)?;
        let dphi = match &s.dphi {
            Some(d) => vector(file, "initial.dphi", d)?,
            None => SVector::zeros(),
        };
        Ok((phi, dphi))
    }

    /// Simulation settings, validated.
    pub fn simulation(&self, file: &Path) -> Result<&SimulationSpec, InputError> {
        let s = self.simulation.as_ref().ok_or_else(|| {
            InputError::new(
                file,
                "simulation",
                "is missing",
                "add {\"duration\": .., \"integrator\": \"rk4\"|\"adaptive\"}",
            )
        })?;
        positive(file, "simulation.duration", s.duration)?;
        positive(file, "simulation.step", s.step)?;
        positive(file, "simulation.output_interval", s.output_interval)?;
        positive(file, "simulation.adaptive.rtol", s.adaptive.rtol)?;
        positive(file, "simulation.adaptive.atol", s.adaptive.atol)?;
        positive(file, "simulation.adaptive.max_step", s.adaptive.max_step).or_else(|e| {
            if s.adaptive.max_step == f64::INFINITY {
                Ok(0.0)
            } else {
                Err(e)
            }
        })?;
        if s.duration / s.output_interval > crate::simulate::MAX_OUTPUT_SAMPLES {
            return Err(InputError::new(
                file,
                "simulation.output_interval",
                format!(
                    "{} s over {} s asks for more than {:e} samples",
                    s.output_interval,
                    s.duration,
                    crate::simulate::MAX_OUTPUT_SAMPLES
                ),
                "use a coarser output interval",
            ));
        }
        if s.step > s.duration {
            return Err(InputError::new(
                file,
                "simulation.step",
                format!("{} s is longer than the duration {} s", s.step, s.duration),
                "use a smaller step",
            ));
        }
        Ok(s)
    }

    /// The problem's name, checked to be usable as a results folder.
    pub fn check_name(&self, file: &Path) -> Result<&str, InputError> {
        if self.name.trim().is_empty()
            || self.name.chars().any(char::is_control)
            || self.name.len() > 200
            || self.name.contains(['/', '\\'])
            || self.name == "."
            || self.name == ".."
        {
            let shown: String = self.name.chars().take(40).collect();
            return Err(InputError::new(
                file,
                "name",
                format!("{shown:?} cannot name a results folder"),
                "use a plain non-empty name (at most 200 bytes) without slashes or control characters",
            ));
        }
        Ok(&self.name)
    }

    /// The `optimize` section (required for task `optimize`).
    pub fn optimize_spec(&self, file: &Path) -> Result<&crate::spec::ocp::OcpSpec, InputError> {
        self.optimize.as_ref().ok_or_else(|| {
            InputError::new(
                file,
                "optimize",
                "is missing for task `optimize`",
                "add the optimal-control problem (or a `rehab` section)",
            )
        })
    }

    /// Check everything a run of this problem needs, without running it.
    pub fn validate(&self, file: &Path) -> Result<(), InputError> {
        self.check_name(file)?;
        if let ModelSpec::Full3d(spec) = &self.model {
            return crate::spec::full3d::validate(self, spec, file);
        }
        let chain = self.chain(file)?;
        match self.task {
            Task::Simulate => {
                let (law, _) = self.torque_law(file)?;
                let first = self.initial_state(file)?;
                if let Some(s) = &self.second_leg {
                    s.law(file, &law)?;
                    s.initial_state(file, first)?;
                }
                self.simulation(file)?;
            }
            Task::Optimize if self.leg3d.is_some() => {
                self.leg3d.as_ref().unwrap().problem3d(self, file)?;
            }
            Task::Optimize if self.rehab.as_ref().is_some_and(|r| r.weeks.is_some()) => {
                crate::spec::rehab::programme_weeks(self, file)?;
            }
            Task::Optimize if self.rehab.as_ref().is_some_and(|r| r.amputee.is_some()) => {
                crate::spec::amputee::setup(self, file)?;
            }
            Task::Optimize if self.rehab.is_some() => {
                crate::spec::rehab::setup(self, file)?;
            }
            Task::Optimize => {
                // the typed problem reads every data file the run needs
                self.optimize_spec(file)?.problem(file, &chain)?;
            }
            Task::Fit => {
                // reads and checks the recording too
                crate::spec::fit::setup(self, file, None)?;
            }
        }
        Ok(())
    }
}

fn amplitudes(file: &Path, a: &AmplitudeSpec) -> Result<SVector<f64, NSEG>, InputError> {
    match a {
        AmplitudeSpec::Each(v) => vector(file, "torque.law.amplitude", v),
        AmplitudeSpec::Draw {
            seed,
            center,
            half_width,
        } => {
            finite(file, "torque.law.amplitude.center", *center)?;
            non_negative(file, "torque.law.amplitude.half_width", *half_width)?;
            Ok(draw_amplitudes(*seed, *center, *half_width))
        }
    }
}

/// Amplitudes drawn uniformly from `center +/- half_width` (ChaCha8, seeded).
pub fn draw_amplitudes(seed: u64, center: f64, half_width: f64) -> SVector<f64, NSEG> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    SVector::from_fn(|_, _| center + half_width * (2.0 * rng.random::<f64>() - 1.0))
}

/// Read a torque table: comment lines start with '#', a header `time,...`
/// then one column per joint; time strictly increasing, values finite.
pub fn read_torque_table(
    path: &Path,
    interp: Interpolation,
    problem: &Path,
) -> Result<TableTorque<NSEG>, InputError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        InputError::new(
            problem,
            "torque.law.file",
            format!("cannot read data file {} ({e})", path.display()),
            "fix the path (it is relative to the problem file)",
        )
    })?;
    let table = crate::io::results::read_csv(path, &text)?;
    if table.header.first().map(|s| s.as_str()) != Some("time") || table.header.len() != NSEG + 1 {
        return Err(InputError::new(
            path,
            "header",
            format!("is `{}`", table.header.join(",")),
            "write `time` then one torque column per joint (4 columns)",
        ));
    }
    let mut times = Vec::new();
    let mut values = Vec::new();
    for (r, row) in table.rows.iter().enumerate() {
        if let Some(&prev) = times.last() {
            if row[0] <= prev {
                return Err(InputError::new(
                    path,
                    format!("time (row {})", r + 1),
                    format!("{} does not increase after {prev}", row[0]),
                    "sort the rows by time, without repeats",
                ));
            }
        }
        times.push(row[0]);
        values.push(SVector::from_fn(|i, _| row[i + 1]));
    }
    if times.is_empty() {
        return Err(InputError::new(
            path,
            "",
            "has no data rows",
            "add at least one row",
        ));
    }
    if interp == Interpolation::Quadratic && times.len() % 2 == 0 {
        return Err(InputError::new(
            path,
            "",
            format!(
                "has {} rows; quadratic interpolation needs node, midpoint, node triples",
                times.len()
            ),
            "give an odd number of rows or use `linear`",
        ));
    }
    Ok(TableTorque {
        times,
        values,
        interpolation: interp,
    })
}
