//! The `leg3d` section of an optimize problem: design the kick on the 3D
//! leg ([`crate::leg3d`]) instead of the planar one, with the out-of-plane
//! axes' locks, limits, starting values and springs. Every other term
//! comes from the `optimize` section, checked as for the planar leg.

use crate::io::InputError;
use crate::leg3d::nlp::{PointRow, Problem3d, Range3d, Q};
use crate::leg3d::verdict::Uncertainty3d;
use crate::leg3d::{Coordinate, Leg3d, DOF, OUT_OF_PLANE};
use crate::spec::problem::Problem;
use crate::spec::rehab::UncertaintySpec;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The `leg3d` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Leg3dSpec {
    /// Out-of-plane coordinates held at zero (`hip_adduction`,
    /// `hip_rotation`, `ankle_inversion`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub locked: Vec<String>,
    /// Limits `[lower, upper]` (rad) of out-of-plane coordinates, by name;
    /// default the anatomical ranges (data/anatomical_rom_3d.csv). Equal
    /// bounds hold the coordinate at that value.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub limits: BTreeMap<String, [f64; 2]>,
    /// Values (rad) of out-of-plane coordinates at `t = 0`, by name.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub initial: BTreeMap<String, f64>,
    /// Passive `[stiffness (N m/rad), damping (N m s/rad)]` of out-of-plane
    /// coordinates, by name; default its joint's sagittal spring.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub springs: BTreeMap<String, [f64; 2]>,
    /// The kick: `flutter` (default: the `optimize` section's kick as it
    /// is) or `breaststroke` (the whip kick's shape as rows, [`Kick3d`]).
    #[serde(default)]
    pub kick: Kick3d,
    /// Hip precautions after arthroplasty in force (data/hip_precautions_3d.csv);
    /// with them the run gives a verdict.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub precautions: Option<PrecautionsSpec>,
    /// Margin inside every limit of the design (deg); default 2 with
    /// precautions, else 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub margin_deg: Option<f64>,
    /// The verdict's Monte Carlo (default 40 samples, 10 %, seed 1, 3 cycles).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uncertainty: Option<UncertaintySpec>,
}

/// Which kick the 3D leg designs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Kick3d {
    /// The `optimize` section's kick, nothing added.
    #[default]
    Flutter,
    /// The whip kick: the knees bent past 100 deg and the feet turned out
    /// beside them (20 deg of hip internal rotation) in the recovery at
    /// mid-cycle, the knee nearly straight (within 10 deg) in the glide at
    /// the start: the project's approximation, unsourced.
    Breaststroke,
}

/// `precautions`: a protocol of data/hip_precautions_3d.csv and the week.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PrecautionsSpec {
    /// `tha_posterior` or `tha_anterior`.
    pub protocol: String,
    /// Weeks after surgery.
    pub week: f64,
}

/// A checked 3D design: its problem, what its verdict checks and why it
/// may not be designed at all.
#[derive(Debug, Clone)]
pub struct Design3d {
    /// The 3D problem (limits inside their margin).
    pub problem: Problem3d,
    /// The planar problem it came from (guess, solver settings, tolerance).
    pub planar: crate::ocp::ControlProblem,
    /// The planar leg it was built on (the Monte Carlo draws around it).
    pub chain: crate::model::PlanarChain<4>,
    /// The limits the verdict checks (rad, without the margin).
    pub clinical: Range3d,
    /// The precautions in force, each in words with its source.
    pub precautions: Vec<String>,
    /// Why the kick cannot be designed within its limits (a precaution or
    /// limit that forbids its shape); empty if it can be tried.
    pub conflicts: Vec<String>,
    /// The Monte Carlo of the verdict (with precautions).
    pub uncertainty: Option<Uncertainty3d>,
}

/// The out-of-plane coordinate named `name`, or the error naming `field`.
fn coordinate(file: &Path, field: &str, name: &str) -> Result<usize, InputError> {
    Coordinate::from_name(name)
        .map(Coordinate::index)
        .filter(|k| OUT_OF_PLANE.contains(k))
        .ok_or_else(|| {
            InputError::new(
                file,
                field,
                format!("{name:?} is not an out-of-plane axis"),
                "use hip_adduction, hip_rotation or ankle_inversion",
            )
        })
}

/// A finite value within a quarter turn.
fn angle(file: &Path, field: &str, v: f64) -> Result<f64, InputError> {
    if v.is_finite() && v.abs() <= std::f64::consts::FRAC_PI_2 {
        Ok(v)
    } else {
        Err(InputError::new(
            file,
            field,
            format!("is {v}, not an angle within +-pi/2 rad"),
            "give radians between -1.5708 and 1.5708",
        ))
    }
}

/// The default out-of-plane limits (rad), in [`OUT_OF_PLANE`]'s order,
/// from the anatomical table ([`crate::clinic::anatomy::out_of_plane_ranges`]).
pub fn anatomical_limits() -> [(f64, f64); 3] {
    let mut out = [(f64::NEG_INFINITY, f64::INFINITY); 3];
    for (name, lo, hi) in crate::clinic::anatomy::out_of_plane_ranges() {
        let i = Coordinate::from_name(&name)
            .and_then(|c| OUT_OF_PLANE.iter().position(|&k| k == c.index()))
            .unwrap_or_else(|| {
                panic!("data/anatomical_rom_3d.csv: {name} is no out-of-plane axis")
            });
        out[i] = (lo.to_radians(), hi.to_radians());
    }
    out
}

/// Who set each limit, for a clinician's sentence.
struct Origins {
    lower: [String; DOF],
    upper: [String; DOF],
}

impl Origins {
    /// Every limit the `optimize` section's.
    fn new() -> Self {
        let own = || {
            std::array::from_fn(|_| {
                "the problem's joint limits (optimize.limits) do not allow".to_string()
            })
        };
        Self {
            lower: own(),
            upper: own(),
        }
    }
}

/// How the anatomical default limits are named.
const ANATOMICAL_WORDS: &str = "the average adult range (AAOS 1965; Greene and Heckman 1994)";

/// One requirement of a kick's shape: a coordinate at least (or at most)
/// a value at the start or the middle of the cycle.
pub struct ShapeNeed {
    /// The coordinate.
    pub coordinate: Coordinate,
    /// At least (else at most) the value.
    pub at_least: bool,
    /// The value (deg, the model's angle).
    pub value_deg: f64,
    /// At mid-cycle (else at the start).
    pub mid_cycle: bool,
    /// The requirement in a clinician's words.
    pub words: &'static str,
}

impl Kick3d {
    /// The name used in files and sentences.
    pub fn name(self) -> &'static str {
        match self {
            Kick3d::Flutter => "flutter",
            Kick3d::Breaststroke => "breaststroke",
        }
    }

    /// The shape's requirements (none for the flutter kick).
    pub fn shape(self) -> Vec<ShapeNeed> {
        match self {
            Kick3d::Flutter => Vec::new(),
            Kick3d::Breaststroke => vec![
                ShapeNeed {
                    coordinate: Coordinate::Knee,
                    at_least: false,
                    value_deg: -100.0,
                    mid_cycle: true,
                    words: "the knees bent past 100 deg in the recovery",
                },
                ShapeNeed {
                    coordinate: Coordinate::HipRotation,
                    at_least: true,
                    value_deg: 20.0,
                    mid_cycle: true,
                    words: "the feet turned out beside the knees (at least 20 deg of hip internal rotation) in the recovery",
                },
                ShapeNeed {
                    coordinate: Coordinate::Knee,
                    at_least: true,
                    value_deg: -10.0,
                    mid_cycle: false,
                    words: "the knee nearly straight (within 10 deg) in the glide",
                },
            ],
        }
    }
}

/// A coordinate's joint angle as point-row terms and their shift
/// ([`crate::leg3d::nlp::joint_coefficients`]).
fn joint_terms_at(k: usize, pelvis: f64) -> (Vec<(usize, usize, f64)>, f64) {
    let (coefficients, shift) = crate::leg3d::nlp::joint_coefficients(Q, k, pelvis);
    let terms = coefficients.into_iter().map(|(c, a)| (Q, c, a));
    (terms.collect(), shift)
}

impl Leg3dSpec {
    /// The 3D problem of `problem` (its `optimize` section on its leg,
    /// checked) with this section's locks, limits, precautions, margin,
    /// kick shape, starting values and springs.
    pub fn problem3d(&self, problem: &Problem, file: &Path) -> Result<Design3d, InputError> {
        if problem.rehab.is_some() {
            return Err(InputError::new(
                file,
                "leg3d",
                "a rehab problem is designed on the planar leg",
                "remove the leg3d section (give hip precautions in leg3d.precautions instead of a rehab section)",
            ));
        }
        let chain = problem.chain(file)?;
        let planar = problem.optimize_spec(file)?.problem(file, &chain)?;
        let leg = self.leg(&chain, file)?;
        let locked = self.locked(file)?;
        let mut p3 = Problem3d::from_planar(&planar, leg, locked).map_err(|e| {
            InputError::new(
                file,
                "optimize",
                format!("has {}, which the 3D leg does not take yet", e.0),
                "remove it, or remove the leg3d section to design the kick on the planar leg",
            )
        })?;
        let mut origin = Origins::new();
        self.apply_limits(&mut p3, &mut origin, file)?;
        let precautions = self.apply_precautions(&mut p3, &mut origin, file)?;
        let clinical = p3.angle;
        self.apply_margin(&mut p3, file)?;
        let conflicts = self.apply_kick(&mut p3, &origin);
        self.apply_initial(&mut p3, file)?;
        let uncertainty = self.uncertainty(file)?;
        Ok(Design3d {
            problem: p3,
            planar,
            chain,
            clinical,
            uncertainty: self.precautions.as_ref().map(|_| uncertainty),
            precautions,
            conflicts,
        })
    }

    /// The verdict's Monte Carlo, checked.
    fn uncertainty(&self, file: &Path) -> Result<Uncertainty3d, InputError> {
        let u = self.uncertainty.clone().unwrap_or_default();
        let ok = (0.0..=0.5).contains(&u.relative)
            && (20..=1000).contains(&u.samples)
            && (1..=10).contains(&u.cycles);
        if !ok {
            return Err(InputError::new(
                file,
                "leg3d.uncertainty",
                format!(
                    "is relative {}, samples {}, cycles {}",
                    u.relative, u.samples, u.cycles
                ),
                "give relative 0 to 0.5, samples 20 to 1000, cycles 1 to 10",
            ));
        }
        Ok(Uncertainty3d {
            relative: u.relative,
            samples: u.samples,
            seed: u.seed,
            cycles: u.cycles,
        })
    }

    /// The precautions in force tighten the limits; their words.
    fn apply_precautions(
        &self,
        p3: &mut Problem3d,
        origin: &mut Origins,
        file: &Path,
    ) -> Result<Vec<String>, InputError> {
        use crate::clinic::precautions;
        let Some(spec) = &self.precautions else {
            return Ok(Vec::new());
        };
        let known = precautions::protocols();
        if !known.contains(&spec.protocol) {
            return Err(InputError::new(
                file,
                "leg3d.precautions.protocol",
                format!(
                    "{:?} is not a protocol of the hip precautions table",
                    spec.protocol
                ),
                format!("use one of {}", known.join(", ")),
            ));
        }
        if !(spec.week.is_finite() && (0.0..=104.0).contains(&spec.week)) {
            return Err(InputError::new(
                file,
                "leg3d.precautions.week",
                format!("is {}", spec.week),
                "give the weeks after surgery, 0 to 104",
            ));
        }
        let mut words = Vec::new();
        for r in precautions::active(&spec.protocol, spec.week) {
            let k = Coordinate::from_name(&r.coordinate)
                .unwrap_or_else(|| panic!("data/hip_precautions_3d.csv: {}", r.coordinate))
                .index();
            let limit = r.limit_deg.to_radians();
            let said = format!("{} ({})", r.text, r.source);
            let forbids = format!(
                "the precaution \"{}\" ({}, to week {}) forbids",
                r.text, r.source, r.weeks_to
            );
            if r.upper && limit < p3.angle.upper[k] {
                p3.angle.upper[k] = limit;
                origin.upper[k] = forbids;
            } else if !r.upper && limit > p3.angle.lower[k] {
                p3.angle.lower[k] = limit;
                origin.lower[k] = forbids;
            }
            words.push(said);
        }
        Ok(words)
    }

    /// Every limit with room for it moves in by the margin.
    fn apply_margin(&self, p3: &mut Problem3d, file: &Path) -> Result<(), InputError> {
        // a design judged against precautions keeps the rehab default margin
        let m = self
            .margin_deg
            .unwrap_or(if self.precautions.is_some() { 2.0 } else { 0.0 });
        if !(m.is_finite() && (0.0..=10.0).contains(&m)) {
            return Err(InputError::new(
                file,
                "leg3d.margin_deg",
                format!("is {m}"),
                "give 0 to 10 degrees",
            ));
        }
        let m = m.to_radians();
        for k in 0..DOF {
            let (lo, hi) = (p3.angle.lower[k], p3.angle.upper[k]);
            if hi - lo > 2.0 * m {
                p3.angle.lower[k] = lo + m;
                p3.angle.upper[k] = hi - m;
            }
        }
        Ok(())
    }

    /// The kick's shape rows, or the limits that forbid them.
    fn apply_kick(&self, p3: &mut Problem3d, origin: &Origins) -> Vec<String> {
        let mut conflicts = Vec::new();
        let mid = crate::transcription::scheme(p3.scheme).node_point(p3.intervals / 2);
        for need in self.kick.shape() {
            let point = if need.mid_cycle { mid } else { 0 };
            let k = need.coordinate as usize;
            let (lo, hi) = (p3.angle.lower[k], p3.angle.upper[k]);
            let v = need.value_deg.to_radians();
            let blocked = match need.at_least {
                true if v > hi => Some((&origin.upper[k], hi)),
                false if v < lo => Some((&origin.lower[k], lo)),
                _ => None,
            };
            if let Some((why, room)) = blocked {
                let side = if need.at_least { "at most" } else { "at least" };
                conflicts.push(format!(
                    "the {} kick needs {}, which {} (the design allows {side} {:.0} deg there, inside its margin)",
                    self.kick.name(),
                    need.words,
                    why,
                    room.to_degrees()
                ));
                continue;
            }
            let (lower, upper) = match need.at_least {
                true => (v, f64::INFINITY),
                false => (f64::NEG_INFINITY, v),
            };
            let terms = joint_terms_at(k, p3.leg.pelvis_angle);
            let shift = terms.1;
            p3.boundary.push(PointRow {
                point,
                terms: terms.0,
                lower: lower + shift,
                upper: upper + shift,
            });
        }
        conflicts
    }

    /// The 3D leg of `chain` with this section's springs.
    fn leg(&self, chain: &crate::model::PlanarChain<4>, file: &Path) -> Result<Leg3d, InputError> {
        if chain
            .water
            .is_some_and(|w| w.settings.swimming_speed != 0.0)
        {
            return Err(InputError::new(
                file,
                "water.swimming_speed",
                "the 3D leg kicks in still water only",
                "set the swimming speed to 0",
            ));
        }
        // default: each axis gets its joint's sagittal spring
        let mut springs = OUT_OF_PLANE.map(|k| {
            let j = Coordinate::ALL[k].segment();
            (chain.joints.stiffness[j], chain.joints.damping[j])
        });
        for (name, &[s, d]) in &self.springs {
            let field = format!("leg3d.springs.{name}");
            let k = coordinate(file, &field, name)?;
            if !(s.is_finite() && d.is_finite() && s >= 0.0 && d >= 0.0) {
                return Err(InputError::new(
                    file,
                    field,
                    format!("is [{s}, {d}]"),
                    "give [stiffness N m/rad, damping N m s/rad], both finite and >= 0",
                ));
            }
            springs[OUT_OF_PLANE.iter().position(|&o| o == k).unwrap()] = (s, d);
        }
        let long = Leg3d::cylinder_longitudinal(chain);
        Leg3d::from_planar(chain, long, springs).ok_or_else(|| {
            InputError::new(
                file,
                "model",
                "a segment's mass matrix is not positive definite",
                "give positive masses and inertias",
            )
        })
    }

    /// The locked coordinates.
    fn locked(&self, file: &Path) -> Result<[bool; DOF], InputError> {
        let mut locked = [false; DOF];
        for name in &self.locked {
            let k = coordinate(file, "leg3d.locked", name)?;
            if std::mem::replace(&mut locked[k], true) {
                return Err(InputError::new(
                    file,
                    "leg3d.locked",
                    format!("names {name} twice"),
                    "name each axis once",
                ));
            }
        }
        Ok(locked)
    }

    /// The anatomical limits, overridden by the section's.
    fn apply_limits(
        &self,
        p3: &mut Problem3d,
        origin: &mut Origins,
        file: &Path,
    ) -> Result<(), InputError> {
        for (i, (lo, hi)) in anatomical_limits().into_iter().enumerate() {
            let k = OUT_OF_PLANE[i];
            p3.angle.lower[k] = lo;
            p3.angle.upper[k] = hi;
            origin.lower[k] = format!("{ANATOMICAL_WORDS} does not allow");
            origin.upper[k] = format!("{ANATOMICAL_WORDS} does not allow");
        }
        for (name, &[lo, hi]) in &self.limits {
            let field = format!("leg3d.limits.{name}");
            let k = coordinate(file, &field, name)?;
            let (lo, hi) = (angle(file, &field, lo)?, angle(file, &field, hi)?);
            if lo > hi {
                return Err(InputError::new(
                    file,
                    field,
                    format!("lower {lo} is above upper {hi}"),
                    "give [lower, upper] with lower <= upper",
                ));
            }
            p3.angle.lower[k] = lo;
            p3.angle.upper[k] = hi;
            origin.lower[k] = format!("the problem's limit ({field}) does not allow");
            origin.upper[k] = format!("the problem's limit ({field}) does not allow");
        }
        Ok(())
    }

    /// The starting values, each within its limits and not locked.
    fn apply_initial(&self, p3: &mut Problem3d, file: &Path) -> Result<(), InputError> {
        for (name, &v) in &self.initial {
            let field = format!("leg3d.initial.{name}");
            let k = coordinate(file, &field, name)?;
            let v = angle(file, &field, v)?;
            let (lo, hi) = (p3.angle.lower[k], p3.angle.upper[k]);
            if p3.locked[k] || v < lo || v > hi {
                return Err(InputError::new(
                    file,
                    field,
                    format!("{v} rad is outside the axis's range [{lo:.4}, {hi:.4}] (or it is locked)"),
                    "give a value within leg3d.limits (or the anatomical range), on an axis not locked",
                ));
            }
            p3.boundary.push(PointRow {
                point: 0,
                terms: vec![(Q, k, 1.0)],
                lower: v,
                upper: v,
            });
        }
        Ok(())
    }
}
