//! The `rehab` section of an optimize problem: a protocol and week, the
//! kick, an intensity cap, a goal, the safety margin and the uncertainty;
//! and its translation into one collocation problem per leg.

use crate::clinic::anatomy;
use crate::clinic::protocol::{self, num, ClinicalLimits, Protocol, Stage, MOTIONS};
use crate::clinic::Side;
use crate::io::error::InputError;
use crate::model::presets::Sex;
use crate::model::PlanarChain;
use crate::spec::ocp::HessianKind;
use crate::spec::problem::{vector, ModelSpec, Problem, NSEG};
use crate::spec::water::Posture;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Kick style: freestyle (prone) or backstroke (supine).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Style {
    /// Front crawl flutter kick, prone.
    Freestyle,
    /// Backstroke flutter kick, supine.
    Backstroke,
}

/// The kick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KickSpec {
    /// Style.
    pub style: Style,
    /// Kick frequency per leg (Hz); one period is optimised, periodic.
    pub frequency: f64,
    /// The kick's size for a taught kick: the hip moves through at least
    /// this many degrees each kick (optional; only with `rehab.technique`
    /// "taught").
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hip_arc: Option<f64>,
}

/// Intensity caps, per leg.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntensitySpec {
    /// Peak joint torque per joint (hip, knee, ankle, toes; N m); 0 keeps a
    /// joint passive (default 60, 40, 0, 0).
    #[serde(default = "d_peak")]
    pub peak_torque: Vec<f64>,
    /// Most mean mechanical power of one leg's torques (W), optional.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_mean_power: Option<f64>,
}

fn d_peak() -> Vec<f64> {
    vec![60.0, 40.0, 0.0, 0.0]
}

impl Default for IntensitySpec {
    fn default() -> Self {
        Self {
            peak_torque: d_peak(),
            max_mean_power: None,
        }
    }
}

/// The `rehab` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RehabSpec {
    /// Protocol id in data/protocols.json.
    pub protocol: String,
    /// Weeks since surgery (give this or `day`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub week: Option<f64>,
    /// Days since surgery (instead of `week`, e.g. a pool entry on day 6).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub day: Option<f64>,
    /// A programme over several weeks instead of one `week`: `[first, last]`
    /// runs every whole week from first to last, `{"list": [...]}` the weeks
    /// listed; each week is designed and verified on its own.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weeks: Option<WeeksSpec>,
    /// The operated side (the other leg follows the healthy ranges).
    pub operated_side: Side,
    /// The kick.
    pub kick: KickSpec,
    /// Target mean thrust of both legs together (N); each leg gives half,
    /// at minimum effort (integral of sum tau^2).
    pub target_thrust: f64,
    /// Intensity caps.
    #[serde(default)]
    pub intensity: IntensitySpec,
    /// Safety margin inside every limit (deg), default 2.
    #[serde(default = "d_margin")]
    pub margin_deg: f64,
    /// Further limits (clinical degrees), e.g. the surgeon's, intersected
    /// with the protocol's for the operated leg.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub extra_limits: Option<ClinicalLimits>,
    /// Where `extra_limits` come from (e.g. "Dr X, operation note of
    /// 2026-03-02"); recorded in summary.md and solution.json.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub extra_limits_source: Option<String>,
    /// Uncertainty for the robustness check.
    #[serde(default)]
    pub uncertainty: UncertaintySpec,
    /// Make the schedule robust: back the limits off by the worst Monte
    /// Carlo crossing and re-solve, until every sample is inside (default true).
    #[serde(default = "yes")]
    pub robust: bool,
    /// Robust design over this many perturbed legs at once besides the
    /// nominal one (drawn like the Monte Carlo's, from seed + 1): one schedule
    /// that meets every scenario's limits and thrust (default 0: nominal only).
    #[serde(default)]
    pub scenarios: usize,
    /// Mesh intervals per kick cycle (default 50).
    #[serde(default = "d_intervals")]
    pub intervals: usize,
    /// Transcription (default Hermite-Simpson).
    #[serde(default, with = "crate::spec::ocp::scheme_name")]
    pub transcription: crate::ocp::Scheme,
    /// SQP iteration limit per solve (default 800).
    #[serde(default = "d_maxit")]
    pub max_iterations: usize,
    /// SQP Hessian model (default Gauss-Newton).
    #[serde(default)]
    pub hessian: HessianKind,
    /// The operated leg is an amputated one (`spec::amputee`); the other
    /// leg is intact.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub amputee: Option<crate::spec::amputee::AmputeeSpec>,
    /// How the patient is held in the water, which sets how fast the water
    /// meets the leg (default: at the wall, still water).
    #[serde(default)]
    pub support: Support,
    /// Whether the flutter kick's technique aims (`data/kick_aims.csv`)
    /// shape the design (`taught`) or are only checked (default `free`:
    /// at the wall a taught kick gives little thrust, docs/clinicians.md).
    #[serde(default)]
    pub technique: Technique,
}

impl RehabSpec {
    /// The hip's arc (deg) of a taught kick at the wall sized by it with no
    /// thrust asked (`kick.hip_arc`, `target_thrust` 0, support the wall):
    /// such a kick has no thrust row, its thrust an outcome.
    pub fn sized_hip_arc(&self) -> Option<f64> {
        self.kick
            .hip_arc
            .filter(|_| self.target_thrust == 0.0 && self.support == Support::Wall)
    }
}

/// How the technique aims enter a rehab design.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Technique {
    /// The kick a physiotherapist teaches: the aims are constraints of every
    /// four-segment leg's design (`rehab::aims`).
    Taught,
    /// The least-effort kick for the thrust target; the aims only checked.
    #[default]
    Free,
}

/// How the patient is held while kicking: at the pool wall (the pelvis
/// still), or moving forward on a kickboard or with a float at `speed`
/// (m/s), so that the water meets the leg at that speed.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Support {
    /// Holding the pool wall: still water.
    #[default]
    Wall,
    /// On a kickboard, moving forward at `speed` (m/s).
    Kickboard {
        /// Forward speed (m/s).
        speed: f64,
    },
    /// With a float (noodle, belt), moving forward at `speed` (m/s).
    Float {
        /// Forward speed (m/s).
        speed: f64,
    },
}

impl Support {
    /// Whether this is the default, the wall.
    pub fn is_wall(&self) -> bool {
        *self == Support::Wall
    }

    /// The swimmer's speed through the water (m/s).
    pub fn speed(&self) -> f64 {
        match *self {
            Support::Wall => 0.0,
            Support::Kickboard { speed } | Support::Float { speed } => speed,
        }
    }

    /// In words, for the report: "at the wall", "on a kickboard at 0.5 m/s".
    pub fn describe(&self) -> String {
        match *self {
            Support::Wall => "holding the pool wall".into(),
            Support::Kickboard { speed } => format!("on a kickboard at {speed:.1} m/s"),
            Support::Float { speed } => format!("with a float at {speed:.1} m/s"),
        }
    }
}

/// The swimmer's speed through the water of a rehab problem: its
/// `rehab.support`'s (checked `0..=2.5` m/s); a `water.swimming_speed`
/// beside it is refused, so that one field says how the water moves.
pub fn support_speed(
    file: &Path,
    problem: &crate::spec::problem::Problem,
    spec: &RehabSpec,
) -> Result<f64, InputError> {
    if problem
        .water
        .as_ref()
        .is_some_and(|w| w.swimming_speed != 0.0)
    {
        return Err(InputError::new(
            file,
            "water.swimming_speed",
            "is given in a rehab problem",
            "remove it and give the speed in rehab.support (e.g. {\"kind\": \"kickboard\", \"speed\": 0.5})",
        ));
    }
    if spec.support.is_wall() {
        return Ok(0.0);
    }
    crate::spec::water::swimming_speed(file, "rehab.support.speed", spec.support.speed())
}

fn d_margin() -> f64 {
    2.0
}
fn yes() -> bool {
    true
}
fn d_intervals() -> usize {
    50
}
fn d_maxit() -> usize {
    800
}

/// The weeks of a programme.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum WeeksSpec {
    /// `[first, last]`: every whole week from `first` to `last`.
    Range([f64; 2]),
    /// `{"list": [w1, w2, ...]}`: these weeks.
    List {
        /// The weeks, in order.
        list: Vec<f64>,
    },
}

/// Most weeks one programme may run.
pub const MAX_PROGRAMME_WEEKS: usize = 52;

impl WeeksSpec {
    /// The weeks, checked: finite, 0-104, at most [`MAX_PROGRAMME_WEEKS`].
    pub fn weeks(&self, file: &Path) -> Result<Vec<f64>, InputError> {
        let bad = |why: String| {
            Err(InputError::new(
                file,
                "rehab.weeks",
                why,
                format!("give [first, last] within 0-{} (every week between), or {{\"list\": [weeks]}}, at most {MAX_PROGRAMME_WEEKS} weeks", caps::WEEK),
            ))
        };
        let ok = |w: f64| w.is_finite() && (0.0..=caps::WEEK).contains(&w);
        let v: Vec<f64> = match self {
            WeeksSpec::Range([a, b]) => {
                if !(ok(*a) && ok(*b) && a <= b) {
                    return bad(format!("[{a}, {b}] is not a range of weeks"));
                }
                if b - a >= MAX_PROGRAMME_WEEKS as f64 {
                    return bad(format!(
                        "[{a}, {b}] spans more than {MAX_PROGRAMME_WEEKS} weeks"
                    ));
                }
                (0..)
                    .map(|k| a + k as f64)
                    .take_while(|w| *w <= b + 1e-9)
                    .collect()
            }
            WeeksSpec::List { list } => {
                if list.is_empty() || list.len() > MAX_PROGRAMME_WEEKS {
                    return bad(format!("lists {} weeks", list.len()));
                }
                if let Some(w) = list.iter().find(|w| !ok(**w)) {
                    return bad(format!("week {w} is outside 0-{}", caps::WEEK));
                }
                list.clone()
            }
        };
        Ok(v)
    }
}

/// What the rehab section resolves to, checked.
#[derive(Debug, Clone)]
pub struct RehabPlan {
    /// The protocol.
    pub protocol: Protocol,
    /// Its stage at the week (the last one past the protocol's end).
    pub stage: Stage,
    /// Weeks since surgery (from `week` or `day`).
    pub week: f64,
    /// How the week relates to the protocol's stages, when past its end.
    pub stage_note: Option<String>,
    /// Clinical ranges per leg (operated, healthy), anatomical limits included.
    pub ranges: [ClinicalLimits; 2],
    /// Per leg and joint, which source sets the floor and the ceiling.
    pub limit_sources: [[String; NSEG]; 2],
    /// Posture of the kick.
    pub posture: Posture,
    /// Kick period (s).
    pub period: f64,
}

/// Upper bounds of the section's counts and magnitudes (docs/clinicians.md, "Input
/// limits"): each keeps a run within minutes and memory, and a magnitude
/// within what a human leg can do.
pub mod caps {
    /// Weeks since surgery: two years.
    pub const WEEK: f64 = 104.0;
    /// Monte Carlo samples.
    pub const SAMPLES: usize = 500;
    /// Kick cycles per replay.
    pub const CYCLES: usize = 20;
    /// Robust-design scenarios besides the nominal leg.
    pub const SCENARIOS: usize = 8;
    /// Mesh intervals per cycle.
    pub const INTERVALS: [usize; 2] = [4, 500];
    /// SQP iterations per solve.
    pub const MAX_ITERATIONS: usize = 5000;
    /// Peak torque per joint (N m), generous bounds on adult joint strength
    /// (hip, knee, ankle, toes), not clinical limits.
    pub const PEAK_TORQUE: [f64; 4] = [300.0, 300.0, 150.0, 30.0];
    /// Target thrust of both legs (N).
    pub const THRUST: f64 = 100.0;
    /// A taught kick's hip arc per kick (deg).
    pub const HIP_ARC: f64 = 60.0;
    /// Mean power per leg (W).
    pub const POWER: f64 = 500.0;
    /// Safety margin (deg).
    pub const MARGIN: f64 = 20.0;
    /// Kick frequency (Hz).
    pub const FREQUENCY: f64 = 5.0;
}

/// `v` within `[lo, hi]` (finite), else an error naming the field and range.
pub fn in_range(
    file: &Path,
    field: &str,
    v: f64,
    [lo, hi]: [f64; 2],
    unit: &str,
    why: &str,
) -> Result<f64, InputError> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        return Ok(v);
    }
    Err(InputError::new(
        file,
        field,
        format!(
            "{}{unit} is outside the allowed range {}-{}{unit}",
            num(v),
            num(lo),
            num(hi)
        ),
        why.to_string(),
    ))
}

/// A count within `[lo, hi]`, else an error naming the field and range.
pub fn count_in(
    file: &Path,
    field: &str,
    n: usize,
    [lo, hi]: [usize; 2],
    why: &str,
) -> Result<usize, InputError> {
    if (lo..=hi).contains(&n) {
        return Ok(n);
    }
    Err(InputError::new(
        file,
        field,
        format!("{n} is outside the allowed range {lo}-{hi}"),
        why.to_string(),
    ))
}

impl RehabSpec {
    /// Weeks since surgery from `week` or `day`, bounded.
    pub fn weeks(&self, file: &Path) -> Result<(f64, &'static str), InputError> {
        match (self.week, self.day) {
            (Some(w), None) => Ok((
                in_range(
                    file,
                    "rehab.week",
                    w,
                    [0.0, caps::WEEK],
                    "",
                    "give the weeks since surgery, 0-104",
                )?,
                "rehab.week",
            )),
            (None, Some(d)) => Ok((
                in_range(
                    file,
                    "rehab.day",
                    d,
                    [0.0, 7.0 * caps::WEEK],
                    "",
                    "give the days since surgery, 0-728",
                )? / 7.0,
                "rehab.day",
            )),
            (Some(_), Some(_)) => Err(InputError::new(
                file,
                "rehab.day",
                "is given together with rehab.week",
                "give one of them",
            )),
            (None, None) => Err(InputError::new(
                file,
                "rehab.week",
                "is missing",
                "give the weeks (rehab.week) or days (rehab.day) since surgery",
            )),
        }
    }

    /// Every magnitude of the section within its allowed range: the kick,
    /// the thrust and margin, the intensity caps, then the counts
    /// ([`Self::check_counts`]).
    fn check_ranges(&self, file: &Path) -> Result<(), InputError> {
        self.check_kick(file)?;
        in_range(
            file,
            "rehab.target_thrust",
            self.target_thrust,
            [0.0, caps::THRUST],
            " N",
            "give the mean thrust of both legs, 0-100 N (4 N is a gentle tethered kick)",
        )?;
        in_range(
            file,
            "rehab.margin_deg",
            self.margin_deg,
            [0.0, caps::MARGIN],
            " deg",
            "use 0-20 deg (default 2)",
        )?;
        self.check_intensity(file)?;
        self.check_counts(file)
    }

    /// The kick rate, and a hip arc only for a taught kick.
    fn check_kick(&self, file: &Path) -> Result<(), InputError> {
        let hz = self.kick.frequency;
        if !(hz.is_finite() && hz > 0.0 && hz <= caps::FREQUENCY) {
            return Err(InputError::new(
                file,
                "rehab.kick.frequency",
                format!(
                    "{} Hz is not a flutter kick (allowed above 0, at most 5 Hz)",
                    num(hz)
                ),
                "use 0.5-3 Hz (1.6 Hz is typical of kicking without fins: Zamparo et al. 2006, Eur J Appl Physiol 96:459-470)",
            ));
        }
        if let Some(arc) = self.kick.hip_arc {
            in_range(
                file,
                "rehab.kick.hip_arc",
                arc,
                [0.0, caps::HIP_ARC],
                " deg",
                "give the hip's arc per kick, 0-60 deg, or leave it out",
            )?;
            if self.technique != Technique::Taught {
                return Err(InputError::new(
                    file,
                    "rehab.kick.hip_arc",
                    "sizes a taught kick only",
                    "add \"technique\": \"taught\" to rehab, or leave the hip arc out",
                ));
            }
        }
        Ok(())
    }

    /// The peak torque per joint (the hip or the knee above 0) and the
    /// power cap.
    fn check_intensity(&self, file: &Path) -> Result<(), InputError> {
        let peak = vector(
            file,
            "rehab.intensity.peak_torque",
            &self.intensity.peak_torque,
        )?;
        let names = ["hip", "knee", "ankle", "toes"];
        for i in 0..NSEG {
            let cap = caps::PEAK_TORQUE[i];
            in_range(
                file,
                &format!("rehab.intensity.peak_torque[{i}]"),
                peak[i],
                [0.0, cap],
                " N m",
                &format!("the {} allows 0 (passive) to {} N m", names[i], num(cap)),
            )?;
        }
        if peak[0] == 0.0 && peak[1] == 0.0 {
            return Err(InputError::new(
                file,
                "rehab.intensity.peak_torque",
                "caps the hip and the knee at 0 N m: no joint can drive the kick",
                "give the hip or the knee a peak torque above 0 (default 60, 40, 0, 0)",
            ));
        }
        if let Some(pw) = self.intensity.max_mean_power {
            if pw <= 0.0 {
                return Err(InputError::new(
                    file,
                    "rehab.intensity.max_mean_power",
                    format!(
                        "{} W leaves no power for a kick (allowed above 0, at most 500 W)",
                        num(pw)
                    ),
                    "give a positive power, or remove the field",
                ));
            }
            in_range(
                file,
                "rehab.intensity.max_mean_power",
                pw,
                [0.0, caps::POWER],
                " W",
                "give at most 500 W per leg, or remove the field",
            )?;
        }
        Ok(())
    }

    /// The uncertainty and every count of the section within its range.
    fn check_counts(&self, file: &Path) -> Result<(), InputError> {
        let u = &self.uncertainty;
        in_range(
            file,
            "rehab.uncertainty.relative",
            u.relative,
            [0.0, 0.49],
            "",
            "use a fraction 0-0.49 (default 0.1)",
        )?;
        count_in(
            file,
            "rehab.uncertainty.samples",
            u.samples,
            [0, caps::SAMPLES],
            "use 0-500 samples (default 40; SAFE needs at least 20)",
        )?;
        count_in(
            file,
            "rehab.uncertainty.cycles",
            u.cycles,
            [1, caps::CYCLES],
            "re-simulate 1-20 cycles (default 3)",
        )?;
        count_in(
            file,
            "rehab.scenarios",
            self.scenarios,
            [0, caps::SCENARIOS],
            "use 0-8 scenarios (default 0; each adds the leg's whole problem)",
        )?;
        count_in(
            file,
            "rehab.intervals",
            self.intervals,
            caps::INTERVALS,
            "use 4-500 intervals per kick cycle (default 50)",
        )?;
        count_in(
            file,
            "rehab.max_iterations",
            self.max_iterations,
            [1, caps::MAX_ITERATIONS],
            "allow 1-5000 SQP iterations (default 800)",
        )?;
        Ok(())
    }

    /// The surgeon's limits: each range ordered and inside the anatomical one.
    fn check_extra(&self, file: &Path, anatomical: &ClinicalLimits) -> Result<(), InputError> {
        let Some(extra) = &self.extra_limits else {
            return Ok(());
        };
        let keys = [
            "hip_flexion",
            "knee_flexion",
            "ankle_dorsiflexion",
            "toe_extension",
        ];
        for i in 0..NSEG {
            let (Some([lo, hi]), Some([alo, ahi])) = (extra.get(i), anatomical.get(i)) else {
                continue;
            };
            let field = format!("rehab.extra_limits.{}", keys[i]);
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(InputError::new(
                    file,
                    &field,
                    format!("[{}, {}] deg is not a range", num(lo), num(hi)),
                    "give [lowest, highest] in clinical degrees",
                ));
            }
            if lo < alo || hi > ahi {
                return Err(InputError::new(
                    file,
                    &field,
                    format!(
                        "[{}, {}] deg reaches outside the anatomical range {} to {} deg of {} (data/anatomical_rom.csv)",
                        num(lo), num(hi), num(alo), num(ahi), MOTIONS[i]
                    ),
                    "give the surgeon's limits within the anatomical range",
                ));
            }
        }
        Ok(())
    }

    /// Check the section against the protocol table and the anatomical limits.
    pub fn plan(&self, file: &Path) -> Result<RehabPlan, InputError> {
        let table = protocol::shipped();
        let anatomical = anatomy::limits();
        let (week, week_field) = self.weeks(file)?;
        let at = table.stage(file, week_field, &self.protocol, week)?;
        let (p, s) = (at.protocol, at.stage);
        self.check_ranges(file)?;
        self.check_extra(file, &anatomical)?;
        let posture = match self.kick.style {
            Style::Freestyle => Posture::Prone,
            Style::Backstroke => Posture::Supine,
        };
        if p.forbids_prone && posture == Posture::Prone {
            return Err(InputError::new(
                file,
                "rehab.kick.style",
                format!(
                    "a prone freestyle kick is against the `{}` protocol ({})",
                    p.id,
                    p.precautions.join("; ")
                ),
                "use \"backstroke\" (supine), or a protocol that allows prone lying",
            ));
        }
        let surgeon = self.extra_limits.unwrap_or_default();
        // past the last stage the surgeon's limits replace the protocol's
        let stage_limits = if at.past_last_stage && self.extra_limits.is_some() {
            ClinicalLimits::default()
        } else {
            s.limits
        };
        let stage_note = at.past_last_stage.then(|| {
            let end = num(p.last_week());
            if self.extra_limits.is_some() {
                format!("past the protocol's last stage (the {} protocol ends at week {end}): the surgeon's limits replace the protocol's", p.condition)
            } else {
                format!("past the protocol's last stage (the {} protocol ends at week {end}): the last stage's limits are kept until the surgeon gives new ones", p.condition)
            }
        });
        check_agree(file, &surgeon, &stage_limits, p)?;
        let healthy = table.healthy.limits.intersect(&anatomical);
        let operated = stage_limits.intersect(&surgeon).intersect(&healthy);
        let ranges = [operated, healthy];
        for (r, who) in ranges.iter().zip(["operated", "healthy"]) {
            r.to_bounds(self.margin_deg).map_err(|e| {
                InputError::new(
                    file,
                    "rehab.margin_deg",
                    format!("{who} leg: {e}"),
                    "use a smaller margin or check rehab.extra_limits",
                )
            })?;
        }
        let named = [
            (surgeon, "surgeon"),
            (stage_limits, "protocol"),
            (table.healthy.limits, "healthy ranges"),
            (anatomical, "anatomical"),
        ];
        let limit_sources = [sources(&operated, &named), sources(&healthy, &named[2..])];
        Ok(RehabPlan {
            protocol: p.clone(),
            stage: s.clone(),
            week,
            stage_note,
            ranges,
            limit_sources,
            posture,
            period: 1.0 / self.kick.frequency,
        })
    }
}

/// The surgeon's limits and the protocol stage's must overlap by more than
/// nothing: a surgeon's range that lies wholly outside the stage's range
/// contradicts it (the two cannot both be kept), refused naming both.
fn check_agree(
    file: &Path,
    surgeon: &ClinicalLimits,
    stage: &ClinicalLimits,
    p: &protocol::Protocol,
) -> Result<(), InputError> {
    for i in 0..NSEG {
        let (Some([a, b]), Some([c, d])) = (surgeon.get(i), stage.get(i)) else {
            continue;
        };
        if a.max(c) >= b.min(d) {
            return Err(InputError::new(
                file,
                format!("rehab.extra_limits.{}", LIMIT_KEYS[i]),
                format!(
                    "{} {} to {} deg contradicts the {} stage's {} to {} deg (no angle keeps both)",
                    MOTIONS[i],
                    num(a),
                    num(b),
                    p.condition,
                    num(c),
                    num(d)
                ),
                "give the surgeon's limits overlapping the stage's range, or check the protocol and week",
            ));
        }
    }
    Ok(())
}

/// Per joint, which of `named` (tightest first) sets the floor and the ceiling.
fn sources(r: &ClinicalLimits, named: &[(ClinicalLimits, &str)]) -> [String; NSEG] {
    std::array::from_fn(|i| {
        let Some(b) = r.get(i) else {
            return String::new();
        };
        let side = |k: usize| {
            named
                .iter()
                .find(|(l, _)| l.get(i).is_some_and(|x| x[k] == b[k]))
                .map_or("", |(_, n)| *n)
        };
        let (lo, hi) = (side(0), side(1));
        if lo == hi {
            lo.to_string()
        } else {
            format!("{lo} / {hi}")
        }
    })
}

/// The patient's body the leg is scaled from (the `adult` model).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Body {
    /// Which de Leva table.
    pub sex: Sex,
    /// Body mass (kg).
    pub body_mass: f64,
    /// Body height (m).
    pub height: f64,
}

impl Body {
    /// In words: "female, 62 kg, 1.65 m".
    pub fn describe(&self) -> String {
        let sex = match self.sex {
            Sex::Male => "male",
            Sex::Female => "female",
        };
        format!("{sex}, {} kg, {:.2} m", num(self.body_mass), self.height)
    }
}

/// The patient of a rehab problem: its `model` must be the `adult` preset
/// with body mass, height and sex, so that the leg designed is this
/// patient's and the report can say whose body was modelled.
pub fn patient_body(problem: &Problem, file: &Path) -> Result<Body, InputError> {
    let fix = "describe the patient: \"model\": {\"preset\": \"adult\", \"body_mass\": kg, \"height\": m, \"sex\": \"female\" or \"male\"}";
    let ModelSpec::Adult {
        body_mass,
        height,
        sex,
        ..
    } = &problem.model
    else {
        return Err(InputError::new(
            file,
            "model.preset",
            "is not `adult`: a rehab problem designs the kick for one patient's body",
            fix,
        ));
    };
    let Some(sex) = *sex else {
        return Err(InputError::new(
            file,
            "model.sex",
            "is missing: the leg's segments are scaled from the table of the patient's sex",
            "give \"sex\": \"female\" or \"male\"",
        ));
    };
    Ok(Body {
        sex,
        body_mass: *body_mass,
        height: *height,
    })
}

/// A checked rehab problem, ready to solve.
pub struct RehabSetup {
    /// The section.
    pub spec: RehabSpec,
    /// The patient's body the legs are scaled from.
    pub body: Body,
    /// What it resolves to.
    pub plan: RehabPlan,
    /// The leg in the kick's posture, in water, its springs at the
    /// anatomical rest (`anatomy::rest_angles`).
    pub chain: PlanarChain<NSEG>,
}

/// Check a rehab problem: the section against the protocol table, the
/// posture against the kick, and the leg in water with drag.
pub fn setup(
    problem: &crate::spec::problem::Problem,
    file: &Path,
) -> Result<RehabSetup, InputError> {
    problem.check_name(file)?;
    let spec = problem.rehab.clone().expect("called for rehab problems");
    let body = patient_body(problem, file)?;
    refuse_other_sections(problem, &spec, file)?;
    let plan = spec.plan(file)?;
    let chain = rehab_chain(problem, &spec, &plan, file)?;
    Ok(RehabSetup {
        spec,
        body,
        plan,
        chain,
    })
}

/// A rehab section that cannot stand here: an amputee programme, an
/// amputation protocol without its leg, an `optimize` section beside it.
fn refuse_other_sections(
    problem: &crate::spec::problem::Problem,
    spec: &RehabSpec,
    file: &Path,
) -> Result<(), InputError> {
    if spec.amputee.is_some() {
        // a programme reaches here; single weeks go to spec::amputee::setup
        return Err(InputError::new(
            file,
            "rehab.weeks",
            "a programme over weeks is not available for an amputee leg yet",
            "give one rehab.week",
        ));
    }
    if spec.protocol.ends_with("_amputation") {
        return Err(InputError::new(
            file,
            "rehab.amputee",
            format!("is missing: protocol `{}` is for an amputated leg", spec.protocol),
            "describe the leg in rehab.amputee (level, residual_fraction, wound_healed, prosthesis)",
        ));
    }
    if problem.optimize.is_some() {
        return Err(InputError::new(
            file,
            "optimize",
            "is given together with `rehab`",
            "remove one: `rehab` builds the optimal-control problem itself",
        ));
    }
    Ok(())
}

/// The leg of a rehab problem: in the kick's posture, in water with drag at
/// the support's speed, every passive joint with stiffness, at anatomical
/// rest unless the file gives its own.
fn rehab_chain(
    problem: &crate::spec::problem::Problem,
    spec: &RehabSpec,
    plan: &RehabPlan,
    file: &Path,
) -> Result<PlanarChain<NSEG>, InputError> {
    if let Some(p) = problem.posture {
        if p != plan.posture {
            return Err(InputError::new(
                file,
                "posture",
                format!("{p:?} contradicts the {:?} kick", spec.kick.style),
                "remove `posture`: the kick style sets it",
            ));
        }
    }
    let speed = support_speed(file, problem, spec)?;
    let mut p2 = problem.clone();
    p2.posture = Some(plan.posture);
    let mut chain = p2.chain(file)?;
    chain.water = chain.water.map(|w| w.with_swimming_speed(speed));
    if !chain.water.as_ref().is_some_and(|w| w.has_drag()) {
        return Err(InputError::new(
            file,
            "model",
            "a rehab kick needs the leg in water with drag",
            "use the model_w preset or add a `water` section",
        ));
    }
    let names = ["hip", "knee", "ankle", "toes"];
    for (i, name) in names.iter().enumerate() {
        if spec.intensity.peak_torque[i] == 0.0 && chain.joints.stiffness[i] <= 0.0 {
            return Err(InputError::new(
                file,
                "joints.stiffness",
                format!(
                    "the {name} is passive (rehab.intensity.peak_torque[{i}] = 0) and has no stiffness, so it would flap freely in the water"
                ),
                "give `joints` stiffness and damping (Model W's: 30, 20, 10, 2 N m/rad and 1, 0.5, 0.2, 0.05 N m s/rad) or a peak torque for it",
            ));
        }
    }
    // anatomical rest unless the file gives its own
    let mut joints = chain.joints;
    if problem.joints.as_ref().is_none_or(|j| j.rest.is_none()) {
        joints.rest = anatomy::rest_angles().into();
    }
    check_passive_rest(file, spec, plan, joints.rest.as_slice())?;
    Ok(chain.with_joints(joints))
}

/// The problem file's key of each clinical motion.
const LIMIT_KEYS: [&str; NSEG] = [
    "hip_flexion",
    "knee_flexion",
    "ankle_dorsiflexion",
    "toe_extension",
];

/// A passive joint (peak torque 0) sits at its rest angle when the leg is
/// still: a limit of the operated leg that the rest angle lies outside
/// cannot be met, so it is refused before any solve, naming the joint, its
/// rest angle and the limit.
fn check_passive_rest(
    file: &Path,
    spec: &RehabSpec,
    plan: &RehabPlan,
    rest: &[f64],
) -> Result<(), InputError> {
    let names = ["hip", "knee", "ankle", "toes"];
    for i in 0..NSEG {
        let (Some([lo, hi]), Some(&q)) = (plan.ranges[0].get(i), rest.get(i)) else {
            continue;
        };
        let at = protocol::clinical_deg(i, q);
        if spec.intensity.peak_torque[i] != 0.0 || (lo..=hi).contains(&at) {
            continue;
        }
        let surgeon = spec.extra_limits.and_then(|x| x.get(i));
        let field = match surgeon {
            Some(_) => format!("rehab.extra_limits.{}", LIMIT_KEYS[i]),
            None => format!("rehab.intensity.peak_torque[{i}]"),
        };
        return Err(InputError::new(
            file,
            field,
            format!(
                "the passive {} rests at {} deg of {} ({}), outside the operated leg's limit {} to {} deg: a passive joint cannot meet it at rest",
                names[i],
                num(at),
                MOTIONS[i],
                rest_words(i, at),
                num(lo),
                num(hi)
            ),
            format!(
                "widen the limit to include {} deg, or give the {} a torque (rehab.intensity.peak_torque[{i}] above 0)",
                num(at),
                names[i]
            ),
        ));
    }
    Ok(())
}

/// A rest angle as a clinician says it: "20 deg of plantarflexion".
fn rest_words(i: usize, at: f64) -> String {
    let (pos, neg) = [
        ("flexion", "extension"),
        ("flexion", "hyperextension"),
        ("dorsiflexion", "plantarflexion"),
        ("extension", "flexion"),
    ][i];
    match at {
        a if a > 0.0 => format!("{} deg of {pos}", num(a)),
        a if a < 0.0 => format!("{} deg of {neg}", num(-a)),
        _ => "neutral".into(),
    }
}

/// The folder of one week's run, e.g. `week_03` (or `week_2.5`).
pub fn week_dir(w: f64) -> String {
    if w.fract() == 0.0 {
        format!("week_{:02}", w as u64)
    } else {
        format!("week_{w}")
    }
}

/// One rehab problem per week of a programme, each checked as a rehab
/// problem ([`setup`]) before anything is solved; each week's thrust
/// target is the programme's times its stage's load
/// (`data/load_progression.csv`; unchanged for a protocol without rows).
pub fn programme_weeks(
    problem: &crate::spec::problem::Problem,
    file: &Path,
) -> Result<Vec<(f64, crate::spec::problem::Problem)>, InputError> {
    let spec = problem.rehab.as_ref().expect("called for rehab problems");
    let weeks = spec.weeks.as_ref().expect("called for programmes");
    if spec.week.is_some() || spec.day.is_some() {
        return Err(InputError::new(
            file,
            "rehab.weeks",
            "is given together with rehab.week or rehab.day",
            "give one week (rehab.week) or a programme (rehab.weeks)",
        ));
    }
    let mut out = Vec::new();
    for w in weeks.weeks(file)? {
        let mut p = problem.clone();
        p.name = format!("{}_{}", problem.name, week_dir(w));
        let r = p.rehab.as_mut().expect("a rehab problem");
        r.weeks = None;
        r.week = Some(w);
        if let Some(step) = crate::clinic::progression::at(&r.protocol, w) {
            r.target_thrust = spec.target_thrust * step.thrust_fraction;
            r.kick.hip_arc = spec.kick.hip_arc.map(|a| a * step.hip_arc_fraction);
        }
        setup(&p, file).map_err(|mut e| {
            e.message = format!("programme week {w}: {}", e.message);
            e
        })?;
        out.push((w, p));
    }
    Ok(out)
}

/// Parameter uncertainty for the robustness check.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UncertaintySpec {
    /// Relative half-width of the uniform perturbation of every segment's
    /// mass and length and of the water's density, C_d and C_a (default 0.1).
    #[serde(default = "d_rel")]
    pub relative: f64,
    /// Monte Carlo samples (default 40; SAFE needs at least
    /// `rehab::verdict::MIN_MONTE_CARLO_SAMPLES`).
    #[serde(default = "d_samples")]
    pub samples: usize,
    /// Seed (ChaCha8), default 1.
    #[serde(default = "d_seed")]
    pub seed: u64,
    /// Kick cycles re-simulated per sample (default 3).
    #[serde(default = "d_cycles")]
    pub cycles: usize,
}

fn d_rel() -> f64 {
    0.1
}
fn d_samples() -> usize {
    40
}
fn d_seed() -> u64 {
    1
}
fn d_cycles() -> usize {
    3
}

impl Default for UncertaintySpec {
    fn default() -> Self {
        Self {
            relative: d_rel(),
            samples: d_samples(),
            seed: d_seed(),
            cycles: d_cycles(),
        }
    }
}
