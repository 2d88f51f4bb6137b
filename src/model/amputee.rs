//! Amputee legs: a residual limb (transtibial or transfemoral) from body
//! mass, height and sex, bare or with a swim prosthesis, as a leg of one to
//! four segments with its water geometry and passive joints.
//!
//! **Residual segment.** The intact segment (de Leva mass and CoM, length
//! fraction of height as [`super::presets::ADULT_LENGTH_FRAC`]) is modelled as
//! a homogeneous frustum of a cone of the segment's tissue density, the
//! geometric model of residual limbs of Mattes, Martin & Royer (2000), Arch
//! Phys Med Rehabil 81:561-568. Its taper `k = r_distal / r_proximal` is the
//! one whose centroid lies at de Leva's CoM fraction `c`,
//! `(1 + 2k + 3k^2) / (4 (1 + k + k^2)) = c`, and its proximal radius gives
//! de Leva's mass; its inertia is scaled by one factor so that the whole
//! frustum has de Leva's radius of gyration. The residual limb is the
//! proximal part of that frustum, `fraction` of the intact length: its mass,
//! CoM and inertia are the part's integrals (the same factor applied).
//! The taper-from-CoM and the inertia factor are this project's choices,
//! recorded in `data/amputee_residual_limb.csv`.
//!
//! **Prosthesis.** Each prosthetic segment is given by its mass, length,
//! CoM, inertia, displaced volume, hydrodynamic radius and the behaviour of
//! its proximal joint. The first one attaches at the residual limb's end. A
//! `Locked` joint (a rigid socket, a locked knee or ankle) is merged into the
//! proximal segment as one rigid body, straight (parallel axes); the merged
//! segment's water terms keep the pieces' totals: summed volume, and added
//! mass and drag per unit length as length-weighted means of the pieces'.
//! A `Passive` joint is a spring, a damper and end stops.

use super::chain::{JointStops, PassiveJoints, PlanarChain, Segment};
use super::presets::{adult_segments, SegmentFractions, MODEL_W_JOINTS, TISSUE_DENSITY};
use super::water::{Water, WaterSettings};
use nalgebra::SVector;
use thiserror::Error;

/// Most segments a leg has (hip, knee, ankle, toes).
pub const MAX_SEGMENTS: usize = 4;

/// Amputation level.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Level {
    /// Below the knee: thigh and a residual shank.
    Transtibial,
    /// Above the knee: a residual thigh.
    Transfemoral,
}

/// The residual limb: level and length as a fraction of the intact segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResidualLimb {
    /// Amputation level.
    pub level: Level,
    /// Residual length / intact length of the amputated segment, in (0, 1].
    pub fraction: f64,
}

/// End stops of a passive prosthetic joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stops {
    /// Lower stop (relative angle, rad).
    pub lower: f64,
    /// Upper stop (relative angle, rad).
    pub upper: f64,
    /// Stop stiffness (N m / rad).
    pub stiffness: f64,
}

/// How a prosthetic segment's proximal joint behaves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointBehaviour {
    /// Rigid, straight: merged with the proximal segment.
    Locked,
    /// Free with a spring, a damper and optional end stops.
    Passive {
        /// Stiffness (N m / rad).
        stiffness: f64,
        /// Damping (N m s / rad).
        damping: f64,
        /// Relative angle at which the spring is relaxed (rad).
        rest: f64,
        /// End stops.
        stops: Option<Stops>,
    },
}

/// One prosthetic segment.
#[derive(Debug, Clone, PartialEq)]
pub struct ProstheticSegment {
    /// Name of its proximal joint (e.g. "prosthetic knee").
    pub joint: String,
    /// Inertial properties (length, mass, CoM from the proximal joint, inertia).
    pub segment: Segment,
    /// Displaced volume (m^3): buoyancy `rho V g` may exceed the weight.
    pub volume: f64,
    /// Hydrodynamic radius (m) for added mass and drag.
    pub radius: f64,
    /// Behaviour of the proximal joint.
    pub joint_behaviour: JointBehaviour,
}

/// One segment of a leg with its water geometry and proximal joint.
#[derive(Debug, Clone, PartialEq)]
pub struct LegSegment {
    /// Name of the proximal joint (hip, knee, ankle, toes, prosthetic knee...).
    pub joint: String,
    /// Inertial properties.
    pub segment: Segment,
    /// Displaced volume (m^3).
    pub volume: f64,
    /// Length-weighted mean radius (m): the drag's `k_d = rho C_d r`.
    pub radius: f64,
    /// Length-weighted mean squared radius (m^2): the added mass's `C_a rho pi r^2`.
    pub radius_squared: f64,
    /// Proximal joint's stiffness, damping (N m / rad, N m s / rad), rest (rad).
    pub passive: (f64, f64, f64),
    /// Proximal joint's end stops.
    pub stops: Option<Stops>,
}

/// A leg of 1-4 segments, proximal first.
#[derive(Debug, Clone, PartialEq)]
pub struct Leg {
    /// The segments.
    pub segments: Vec<LegSegment>,
}

/// Why a leg cannot be built.
#[derive(Debug, Error, PartialEq)]
pub enum LegError {
    /// The residual fraction is outside (0, 1].
    #[error("residual length fraction {0} is outside (0, 1]")]
    Fraction(f64),
    /// A prosthetic segment's property is not a positive (or non-negative) number.
    #[error("prosthetic segment {index} ({joint}): {what}")]
    Prosthesis {
        /// Index in the prosthesis list.
        index: usize,
        /// Its joint name.
        joint: String,
        /// What is wrong.
        what: String,
    },
    /// More than four segments.
    #[error("the leg has {0} segments after merging locked joints; at most 4 are supported")]
    TooMany(usize),
    /// The chain asked for has another segment count.
    #[error("the leg has {have} segments, not {want}")]
    Count {
        /// Segments of the leg.
        have: usize,
        /// Segments asked for.
        want: usize,
    },
}

/// Joint names of the intact leg.
pub const INTACT_JOINTS: [&str; 4] = ["hip", "knee", "ankle", "toes"];

/// The taper `k = r_distal / r_proximal` of a homogeneous frustum whose
/// centroid lies at `com_frac` of its length from the wide end: the root
/// in `[0, 1]` of `(3 - 4c) k^2 + (2 - 4c) k + (1 - 4c) = 0`, for
/// `1/4 <= c <= 1/2` (a cone to a cylinder).
pub fn frustum_taper(com_frac: f64) -> f64 {
    let c = com_frac.clamp(0.25, 0.5);
    let (a, b, cc) = (3.0 - 4.0 * c, 2.0 - 4.0 * c, 1.0 - 4.0 * c);
    ((-b + (b * b - 4.0 * a * cc).sqrt()) / (2.0 * a)).clamp(0.0, 1.0)
}

/// A homogeneous frustum along `s in [0, length]`, radius `r0` at `s = 0`
/// running linearly to `r1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frustum {
    /// Length (m).
    pub length: f64,
    /// Proximal radius (m).
    pub r0: f64,
    /// Distal radius (m).
    pub r1: f64,
    /// Density (kg/m^3).
    pub density: f64,
}

impl Frustum {
    /// `int_0^L f(s) ds` by 5-point Gauss-Legendre: exact for the
    /// polynomials of degree <= 9 used here.
    fn integrate(&self, f: impl Fn(f64, f64) -> f64) -> f64 {
        const X: [f64; 5] = [
            0.0,
            -0.538_469_310_105_683_1,
            0.538_469_310_105_683_1,
            -0.906_179_845_938_664,
            0.906_179_845_938_664,
        ];
        const W: [f64; 5] = [
            0.568_888_888_888_888_9,
            0.478_628_670_499_366_5,
            0.478_628_670_499_366_5,
            0.236_926_885_056_189_1,
            0.236_926_885_056_189_1,
        ];
        let h = 0.5 * self.length;
        (0..5)
            .map(|k| {
                let s = h * (1.0 + X[k]);
                let r = self.r0 + (self.r1 - self.r0) * s / self.length;
                W[k] * f(s, r)
            })
            .sum::<f64>()
            * h
    }

    /// Volume (m^3).
    pub fn volume(&self) -> f64 {
        std::f64::consts::PI * self.integrate(|_, r| r * r)
    }

    /// Mass (kg).
    pub fn mass(&self) -> f64 {
        self.density * self.volume()
    }

    /// CoM distance from the proximal end (m).
    pub fn com(&self) -> f64 {
        self.integrate(|s, r| s * r * r) / self.integrate(|_, r| r * r)
    }

    /// Moment of inertia about the transverse axis through the CoM
    /// (kg m^2): discs of `dm (r^2/4 + (s - com)^2)`.
    pub fn inertia(&self) -> f64 {
        let c = self.com();
        let k = self.density * std::f64::consts::PI;
        k * self.integrate(|s, r| r * r * (r * r / 4.0 + (s - c) * (s - c)))
    }

    /// The proximal part of `fraction` of the length.
    pub fn proximal_part(&self, fraction: f64) -> Self {
        Self {
            length: self.length * fraction,
            r1: self.r0 + (self.r1 - self.r0) * fraction,
            ..*self
        }
    }
}

/// The intact segment's frustum (de Leva's mass and CoM at the tissue
/// density) and the factor that brings its inertia to de Leva's.
pub fn intact_frustum(intact: &Segment, density: f64) -> (Frustum, f64) {
    let k = frustum_taper(intact.com / intact.length);
    let volume = intact.mass / density;
    // V = pi L r0^2 (1 + k + k^2) / 3
    let r0 = (3.0 * volume / (std::f64::consts::PI * intact.length * (1.0 + k + k * k))).sqrt();
    let f = Frustum {
        length: intact.length,
        r0,
        r1: k * r0,
        density,
    };
    let factor = intact.inertia / f.inertia();
    (f, factor)
}

/// The residual part, `fraction` of the intact segment, and its volume.
pub fn residual_segment(intact: &Segment, density: f64, fraction: f64) -> (Segment, f64) {
    let (whole, factor) = intact_frustum(intact, density);
    let part = whole.proximal_part(fraction);
    let seg = Segment {
        length: part.length,
        mass: part.mass(),
        com: part.com(),
        inertia: factor * part.inertia(),
    };
    (seg, part.volume())
}

impl LegSegment {
    /// A segment modelled in water as a cylinder of its volume over its length.
    fn cylinder(joint: &str, segment: Segment, volume: f64, passive: (f64, f64, f64)) -> Self {
        let r2 = volume / (std::f64::consts::PI * segment.length);
        Self {
            joint: joint.to_string(),
            segment,
            volume,
            radius: r2.sqrt(),
            radius_squared: r2,
            passive,
            stops: None,
        }
    }

    /// This segment with `distal` rigidly attached in line at its end.
    fn merged(&self, distal: &LegSegment) -> Self {
        let (a, b) = (self.segment, distal.segment);
        let mass = a.mass + b.mass;
        let cb = a.length + b.com;
        let com = if mass > 0.0 {
            (a.mass * a.com + b.mass * cb) / mass
        } else {
            0.5 * (a.length + b.length)
        };
        let inertia =
            a.inertia + a.mass * (a.com - com).powi(2) + b.inertia + b.mass * (cb - com).powi(2);
        let length = a.length + b.length;
        let mean = |x: f64, y: f64| (x * a.length + y * b.length) / length;
        Self {
            joint: self.joint.clone(),
            segment: Segment {
                length,
                mass,
                com,
                inertia,
            },
            volume: self.volume + distal.volume,
            radius: mean(self.radius, distal.radius),
            radius_squared: mean(self.radius_squared, distal.radius_squared),
            passive: self.passive,
            stops: self.stops,
        }
    }
}

/// Model W's passive joint of index `i` (stiffness, damping, rest 0).
fn model_w_joint(i: usize) -> (f64, f64, f64) {
    (MODEL_W_JOINTS.0[i], MODEL_W_JOINTS.1[i], 0.0)
}

impl Leg {
    /// The intact adult leg of the given body mass (kg) and height (m):
    /// de Leva segments, cylinders of Model W's tissue densities, Model W's
    /// passive joints.
    pub fn intact(body_mass: f64, height: f64, fr: &[SegmentFractions; 3]) -> Self {
        let segs = adult_segments(body_mass, height, fr);
        let segments = (0..4)
            .map(|i| {
                let volume = segs[i].mass / TISSUE_DENSITY[i];
                LegSegment::cylinder(INTACT_JOINTS[i], segs[i], volume, model_w_joint(i))
            })
            .collect();
        Self { segments }
    }

    /// The amputated leg: intact segments above the amputation, the
    /// residual segment, then the prosthesis (if any).
    pub fn amputee(
        body_mass: f64,
        height: f64,
        fr: &[SegmentFractions; 3],
        residual: ResidualLimb,
        prosthesis: &[ProstheticSegment],
    ) -> Result<Self, LegError> {
        let f = residual.fraction;
        if !(f > 0.0 && f <= 1.0) {
            return Err(LegError::Fraction(f));
        }
        let intact = Self::intact(body_mass, height, fr);
        let cut = match residual.level {
            Level::Transtibial => 1,
            Level::Transfemoral => 0,
        };
        let mut segments: Vec<LegSegment> = intact.segments[..cut].to_vec();
        let whole = &intact.segments[cut];
        let (seg, volume) = residual_segment(&whole.segment, TISSUE_DENSITY[cut], f);
        segments.push(LegSegment::cylinder(
            &whole.joint,
            seg,
            volume,
            whole.passive,
        ));
        for (index, p) in prosthesis.iter().enumerate() {
            let piece = prosthetic_piece(index, p)?;
            match p.joint_behaviour {
                JointBehaviour::Locked => {
                    let last = segments.last_mut().expect("the residual segment is there");
                    *last = last.merged(&piece);
                }
                JointBehaviour::Passive { .. } => segments.push(piece),
            }
        }
        if segments.len() > MAX_SEGMENTS {
            return Err(LegError::TooMany(segments.len()));
        }
        Ok(Self { segments })
    }

    /// Number of segments.
    pub fn len(&self) -> usize {
        self.segments.len()
    }

    /// Whether the leg has no segment (never, once built).
    pub fn is_empty(&self) -> bool {
        self.segments.is_empty()
    }

    /// Joint names, proximal first.
    pub fn joint_names(&self) -> Vec<String> {
        self.segments.iter().map(|s| s.joint.clone()).collect()
    }

    /// Total mass (kg) and displaced volume (m^3).
    pub fn mass_and_volume(&self) -> (f64, f64) {
        let m = self.segments.iter().map(|s| s.segment.mass).sum();
        let v = self.segments.iter().map(|s| s.volume).sum();
        (m, v)
    }

    /// The water terms of the leg's segments.
    pub fn water<const N: usize>(&self, settings: WaterSettings) -> Result<Water<N>, LegError> {
        self.check_count(N)?;
        let s = &self.segments;
        let mut w = Water::from_geometry(
            SVector::from_fn(|i, _| s[i].volume),
            SVector::from_fn(|i, _| s[i].radius),
            settings,
        );
        let on = if settings.added_mass { 1.0 } else { 0.0 };
        w.added_mass = SVector::from_fn(|i, _| {
            on * settings.added_mass_coefficient
                * settings.density
                * std::f64::consts::PI
                * s[i].radius_squared
        });
        Ok(w)
    }

    /// The leg as an N-segment chain in water (gravity in -y, pelvis angle
    /// as [`PlanarChain::pelvis_angle`]), with its passive joints and stops.
    pub fn chain<const N: usize>(
        &self,
        gravity: f64,
        pelvis_angle: f64,
        settings: WaterSettings,
    ) -> Result<PlanarChain<N>, LegError> {
        self.check_count(N)?;
        let s = &self.segments;
        let segs: [Segment; N] = std::array::from_fn(|i| s[i].segment);
        let joints = PassiveJoints {
            stiffness: SVector::from_fn(|i, _| s[i].passive.0),
            damping: SVector::from_fn(|i, _| s[i].passive.1),
            rest: SVector::from_fn(|i, _| s[i].passive.2),
        };
        let mut chain = PlanarChain::new(segs, gravity, pelvis_angle)
            .with_joints(joints)
            .with_water(self.water::<N>(settings)?);
        if s.iter().any(|x| x.stops.is_some()) {
            let get = |i: usize| s[i].stops;
            chain = chain.with_stops(JointStops {
                lower: SVector::from_fn(|i, _| get(i).map_or(f64::NEG_INFINITY, |t| t.lower)),
                upper: SVector::from_fn(|i, _| get(i).map_or(f64::INFINITY, |t| t.upper)),
                stiffness: SVector::from_fn(|i, _| get(i).map_or(0.0, |t| t.stiffness)),
            });
        }
        Ok(chain)
    }

    fn check_count(&self, want: usize) -> Result<(), LegError> {
        if self.len() == want {
            Ok(())
        } else {
            Err(LegError::Count {
                have: self.len(),
                want,
            })
        }
    }
}

/// A checked prosthetic segment as a leg segment.
fn prosthetic_piece(index: usize, p: &ProstheticSegment) -> Result<LegSegment, LegError> {
    let bad = |what: String| LegError::Prosthesis {
        index,
        joint: p.joint.clone(),
        what,
    };
    let s = p.segment;
    let positive = [("length", s.length), ("radius", p.radius)];
    for (name, v) in positive {
        if !(v.is_finite() && v > 0.0) {
            return Err(bad(format!("{name} must be a positive number, got {v}")));
        }
    }
    let non_negative = [
        ("mass", s.mass),
        ("inertia", s.inertia),
        ("volume", p.volume),
    ];
    for (name, v) in non_negative {
        if !(v.is_finite() && v >= 0.0) {
            return Err(bad(format!(
                "{name} must be a non-negative number, got {v}"
            )));
        }
    }
    if !(s.com.is_finite() && s.com >= 0.0 && s.com <= s.length) {
        return Err(bad(format!(
            "com {} must lie on the segment [0, {}]",
            s.com, s.length
        )));
    }
    let (passive, stops) = match p.joint_behaviour {
        JointBehaviour::Locked => ((0.0, 0.0, 0.0), None),
        JointBehaviour::Passive {
            stiffness,
            damping,
            rest,
            stops,
        } => {
            if !(stiffness >= 0.0 && damping >= 0.0 && rest.is_finite()) {
                return Err(bad("stiffness and damping must be non-negative".into()));
            }
            if let Some(t) = stops {
                if !(t.lower < t.upper && t.stiffness >= 0.0) {
                    return Err(bad(
                        "stops need lower < upper and a non-negative stiffness".into()
                    ));
                }
            }
            ((stiffness, damping, rest), stops)
        }
    };
    Ok(LegSegment {
        joint: p.joint.clone(),
        segment: s,
        volume: p.volume,
        radius: p.radius,
        radius_squared: p.radius * p.radius,
        passive,
        stops,
    })
}
