//! The prescription: what the patient does, in clinical terms, read off the
//! prescribed (equation-(7)) schedule re-simulated on each leg.

use super::PrescribedLeg;
use crate::clinic::protocol::ClinicalLimits;
use crate::clinic::strength::{self, smallest, Direction, StrengthRow, StrengthTable};
use crate::clinic::Role;
use crate::rehab::strength::{direction_peaks, healthy_strength};
use crate::rehab::trace::{min_max, toe_excursion, Trace};
use crate::spec::rehab::Body;
use serde::Serialize;

/// One leg's prescription.
#[derive(Debug, Clone, Serialize)]
pub struct LegPrescription {
    /// Operated or healthy.
    pub role: Role,
    /// Its name in tables, e.g. "operated (right)", "amputated (left)".
    #[serde(skip)]
    pub name: super::LegName,
    /// The clinical motion of each joint, hip first ("hip flexion",
    /// "residual knee flexion", "prosthetic knee (passive)").
    pub motions: Vec<String>,
    /// Each joint's name for its torque ("hip", "prosthetic knee").
    #[serde(skip)]
    pub joints: Vec<String>,
    /// Which joints have muscle torque (the others are passive).
    #[serde(skip)]
    pub active: Vec<bool>,
    /// Hip flexion arc, smallest and largest (deg; negative is extension).
    pub hip_flexion_deg: [f64; 2],
    /// Knee flexion arc (deg; the residual or prosthetic knee's; absent
    /// for a leg without one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub knee_flexion_deg: Option<[f64; 2]>,
    /// Ankle dorsiflexion arc (deg; `q_3 - 90`, negative: plantarflexion).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ankle_dorsiflexion_deg: Option<[f64; 2]>,
    /// Toe (MTP) extension arc (deg; `q_4`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub toe_extension_deg: Option<[f64; 2]>,
    /// Vertical excursion of the leg's distal tip (the toe tip of a whole
    /// leg), highest minus lowest (cm).
    pub toe_excursion_cm: f64,
    /// Peak joint torque per joint, `|b| + A` (N m).
    pub peak_torque_nm: Vec<f64>,
    /// Mean mechanical power of the leg's torques over the last cycle (W).
    pub mean_power_w: f64,
    /// The same per joint, `tau_j q_j'` (W).
    pub joint_power_w: Vec<f64>,
    /// Mean thrust of the leg over the last cycle (N).
    pub thrust_n: f64,
    /// The schedule per joint: offset `b` (N m).
    pub torque_offset_nm: Vec<f64>,
    /// Amplitude `A` (N m).
    pub torque_amplitude_nm: Vec<f64>,
    /// Delay `d` (s) of `b + A cos(omega (t - d))`.
    pub torque_delay_s: Vec<f64>,
    /// The clinical ranges allowed (deg).
    pub allowed: ClinicalLimits,
    /// The schedule's initial angles `phi` (rad) at `t = 0`, where the replay starts.
    pub initial_phi: Vec<f64>,
    /// Its initial rates `phi'` (rad/s).
    pub initial_dphi: Vec<f64>,
}

impl LegPrescription {
    /// The arc of joint `j` (hip first; `None`: the leg has no such joint).
    pub fn arc(&self, j: usize) -> Option<[f64; 2]> {
        [
            Some(self.hip_flexion_deg),
            self.knee_flexion_deg,
            self.ankle_dorsiflexion_deg,
            self.toe_extension_deg,
        ]
        .get(j)
        .copied()
        .flatten()
    }
}

/// The operated leg's demand as a percentage of the healthy leg's.
#[derive(Debug, Clone, Serialize)]
pub struct Demand {
    /// Peak torque per joint of the operated leg (%; `null` where the
    /// healthy leg's is zero or it has no such joint).
    pub peak_torque_pct: Vec<Option<f64>>,
    /// Mean power (%).
    pub mean_power_pct: Option<f64>,
}

/// A note on intensity with its basis.
#[derive(Debug, Clone, Serialize)]
pub struct IntensityNote {
    /// What the note says.
    pub text: String,
    /// The basis (finding and source), or why there is none.
    pub basis: String,
}

/// The operated leg (first) and the healthy or intact one (last) of a
/// prescription's `legs`.
pub fn operated_and_healthy(legs: &[LegPrescription]) -> (&LegPrescription, &LegPrescription) {
    (&legs[0], &legs[legs.len() - 1])
}

/// The prescription of a rehab run.
#[derive(Debug, Clone, Serialize)]
pub struct Prescription {
    /// Which schedule this is.
    pub schedule: String,
    /// Kick rate per leg (Hz).
    pub kick_hz: f64,
    /// Kicks per minute per leg.
    pub kicks_per_minute: f64,
    /// Kick cycles the arcs are taken over (re-simulated from the schedule's start).
    pub cycles: usize,
    /// Operated leg first.
    pub legs: Vec<LegPrescription>,
    /// Operated as a percentage of healthy.
    pub operated_vs_healthy: Demand,
    /// Plain cues for the patient.
    pub cues: Vec<String>,
    /// Intensity notes with their bases.
    pub intensity: Vec<IntensityNote>,
    /// Each leg's kick against the flutter kick's technique aims.
    pub technique: Vec<super::technique::LegTechnique>,
    /// Whether the aims shaped the design of the four-segment legs.
    pub technique_designed: bool,
}

/// Read one leg's prescription off its replayed trace.
pub fn leg_prescription(leg: &PrescribedLeg, trace: &Trace) -> LegPrescription {
    let arc = |j: usize| trace.clinical.get(j).map(|v| min_max(v));
    let [offset, amplitude, delay] = leg.schedule.law.clone();
    let (initial_phi, initial_dphi) = leg.schedule.start.clone();
    LegPrescription {
        role: leg.role,
        name: leg.name,
        motions: leg.motions.clone(),
        joints: leg.joints.clone(),
        active: leg.caps.iter().map(|&c| c != 0.0).collect(),
        hip_flexion_deg: arc(0).unwrap_or([f64::NAN; 2]),
        knee_flexion_deg: arc(1),
        ankle_dorsiflexion_deg: arc(2),
        toe_extension_deg: arc(3),
        toe_excursion_cm: 100.0 * toe_excursion(trace),
        peak_torque_nm: offset
            .iter()
            .zip(&amplitude)
            .map(|(b, a)| b.abs() + a.abs())
            .collect(),
        mean_power_w: trace.mean_power,
        joint_power_w: trace.joint_power.clone(),
        thrust_n: trace.mean_thrust,
        torque_offset_nm: offset,
        torque_amplitude_nm: amplitude,
        torque_delay_s: delay,
        allowed: leg.allowed,
        initial_phi,
        initial_dphi,
    }
}

/// `100 a / b`, or `None` when `b` is below [`NOT_LOADED_NM`] (N m, or W
/// for power): a percentage of a reference the page prints as 0.0 says
/// nothing (a healthy peak of 1e-5 N m made 328462%).
fn pct(a: f64, b: f64) -> Option<f64> {
    (b.abs() >= NOT_LOADED_NM).then(|| 100.0 * a / b)
}

/// The operated leg's demand relative to the healthy leg's.
pub fn demand(operated: &LegPrescription, healthy: &LegPrescription) -> Demand {
    Demand {
        peak_torque_pct: operated
            .peak_torque_nm
            .iter()
            .enumerate()
            .map(|(j, &t)| {
                let h = healthy.peak_torque_nm.get(j).copied().unwrap_or(0.0);
                // a passive joint is asked for nothing: no comparison
                pct(t, h).filter(|_| operated.active.get(j).copied().unwrap_or(true))
            })
            .collect(),
        mean_power_pct: pct(operated.mean_power_w, healthy.mean_power_w),
    }
}

/// A hip flexion angle in words ("12 deg of flexion", "4 deg of extension").
fn hip_words(v: f64) -> String {
    if v < 0.0 {
        format!("{:.0} deg of extension", -v)
    } else {
        format!("{v:.0} deg of flexion")
    }
}

/// An ankle arc (dorsiflexion deg, negative plantarflexion) in words.
fn ankle_words([lo, hi]: [f64; 2]) -> String {
    let one = |v: f64| {
        if v < 0.0 {
            format!("{:.0} deg of plantarflexion", -v)
        } else {
            format!("{v:.0} deg of dorsiflexion")
        }
    };
    if hi <= 0.0 {
        format!("{:.0} and {:.0} deg of plantarflexion", -hi, -lo)
    } else {
        format!("{} and {}", one(lo), one(hi))
    }
}

/// The kick rate as a cue.
fn rate_cue(kick_hz: f64) -> String {
    format!(
        "Kick {:.0} times a minute with each leg ({kick_hz:.2} Hz), the legs alternating.",
        60.0 * kick_hz
    )
}

/// Who does the work, hip or knee (`knee` names it), if both do any.
fn work_cue(leg: &LegPrescription, knee: &str) -> Option<String> {
    let p = |j: usize| leg.joint_power_w.get(j).map_or(0.0, |w| w.abs());
    let (hip, kn) = (p(0), p(1));
    (hip + kn > 0.0).then(|| {
        let share = 100.0 * hip / (hip + kn);
        let [h0, h1] = leg.hip_flexion_deg;
        let [k0, k1] = leg.knee_flexion_deg.unwrap_or([0.0; 2]);
        if share >= 50.0 && k1 - k0 > h1 - h0 {
            format!(
                "The hip does most of the work ({share:.0}%), but the {knee} bends through more degrees ({:.0}) than the hip moves ({:.0}).",
                k1 - k0,
                h1 - h0
            )
        } else if share >= 50.0 {
            format!("Kick from the hip: the hip does {share:.0}% of the work, the {knee} follows.")
        } else {
            format!(
                "The {knee} does most of the work ({:.0}%), the hip guides the kick.",
                100.0 - share
            )
        }
    })
}

/// The thigh's arc as a cue (`thigh` names it).
fn hip_cue(leg: &LegPrescription, thigh: &str) -> String {
    let [h0, h1] = leg.hip_flexion_deg;
    format!(
        "{thigh} moves between {} and {}.",
        hip_words(h0),
        hip_words(h1)
    )
}

/// Plain cues for the patient from the operated leg's numbers.
pub fn cues(kick_hz: f64, leg: &LegPrescription) -> Vec<String> {
    let passive = |j: usize| !leg.active.get(j).copied().unwrap_or(false);
    let mut c = vec![rate_cue(kick_hz)];
    c.extend(work_cue(leg, "knee"));
    c.push(hip_cue(leg, "The thigh"));
    let [k0, k1] = leg.arc(1).unwrap_or([f64::NAN; 2]);
    let ceiling = leg
        .allowed
        .knee_flexion
        .map(|[_, hi]| format!(" (allowed: {hi:.0} deg)"))
        .unwrap_or_default();
    c.push(if k0 < 1.0 {
        format!("The knee straightens fully and bends to at most {k1:.0} deg{ceiling}.")
    } else {
        format!(
            "The knee bends from {k0:.0} to at most {k1:.0} deg{ceiling}; it never straightens fully."
        )
    });
    let ankle = ankle_words(leg.arc(2).unwrap_or([f64::NAN; 2]));
    c.push(if passive(2) {
        format!("Let the ankle stay relaxed: the water moves the foot between {ankle}.")
    } else {
        format!("The ankle works between {ankle}.")
    });
    if passive(3) {
        c.push("Let the toes stay relaxed.".to_string());
    }
    // a kick at the wall sized by its arc may give no thrust to speak of
    c.push(if leg.thrust_n.abs() < 0.05 {
        format!(
            "Keep the kick small: the toes travel {:.0} cm up and down.",
            leg.toe_excursion_cm
        )
    } else {
        format!(
            "Keep the kick small: the toes travel {:.0} cm up and down; each leg gives {:.1} N of thrust.",
            leg.toe_excursion_cm, leg.thrust_n
        )
    });
    c
}

/// The amputated side's hip: does the kick reach extension?
fn amputee_hip_cue(leg: &LegPrescription) -> String {
    let h0 = leg.hip_flexion_deg[0];
    if h0 < 0.0 {
        format!("The kick takes the hip on the amputated side into {:.0} deg of extension: reaching hip extension supports the goal of preventing a hip flexion contracture.", -h0)
    } else {
        format!("The kick never extends the hip on the amputated side (least flexion {h0:.0} deg): it does not stretch the hip flexors, so the positioning against a hip flexion contracture (below) matters all the more.")
    }
}

/// The amputated leg's knee, residual or prosthetic, if it has one.
fn amputee_knee_cue(leg: &LegPrescription) -> Option<String> {
    let [k0, k1] = leg.arc(1)?;
    let name = leg.joints.get(1).map_or("knee", String::as_str);
    Some(if !leg.active.get(1).copied().unwrap_or(false) {
        format!("Let the {name} swing: it has no muscle, the water moves it between {k0:.0} and {k1:.0} deg of flexion (negative: past straight).")
    } else if k0 >= 1.0 {
        // the schedule b + A cos(...): its largest torque is b + |A|
        let (b, a) = (leg.torque_offset_nm[1], leg.torque_amplitude_nm[1].abs());
        let pull = if b + a < 0.0 {
            format!(
                " Its torque flexes it all cycle ({:.0} to {:.0} N m).",
                b - a,
                b + a
            )
        } else {
            String::new()
        };
        format!("The {name} bends between {k0:.0} and {k1:.0} deg of flexion and never reaches full extension in this kick (lowest flexion {k0:.0} deg).{pull} The guidance asks for a straight residual knee against a knee flexion contracture: this kick does not train knee extension, so check and work the residual knee's extension out of the water.")
    } else {
        format!("The {name} straightens fully and bends to at most {k1:.0} deg: the kick works it through full extension, against a knee flexion contracture.")
    })
}

/// Plain cues for an amputee: the amputated leg's own joints (residual or
/// prosthetic), the guidance of `data/amputee_protocols.json` (hip
/// extension against a hip flexion contracture, the residual knee's
/// extension, the healed wound before pool entry, positioning out of the
/// water) and the split of the work between the legs.
pub fn amputee_cues(
    kick_hz: f64,
    leg: &LegPrescription,
    intact: &LegPrescription,
    a: &super::AmputeeView,
) -> Vec<String> {
    let mut c = vec![rate_cue(kick_hz)];
    let knee = leg.joints.get(1).map_or("knee", String::as_str);
    if leg.active.get(1).copied().unwrap_or(false) {
        c.extend(work_cue(leg, knee));
    } else {
        c.push("Kick from the hip: on the amputated side the hip does all the work.".into());
    }
    let thigh = if a.level == crate::model::amputee::Level::Transfemoral {
        "The residual thigh"
    } else {
        "The thigh"
    };
    c.push(hip_cue(leg, thigh));
    c.push(amputee_hip_cue(leg));
    c.extend(amputee_knee_cue(leg));
    if let Some(ankle) = intact.arc(2) {
        if !intact.active.get(2).copied().unwrap_or(true) {
            c.push(format!(
                "Let the intact leg's ankle and toes stay relaxed: the water moves its foot between {}.",
                ankle_words(ankle)
            ));
        }
    }
    let total = leg.mean_power_w + intact.mean_power_w;
    c.push(format!(
        "Keep the kick small: {} travels {:.0} cm up and down. Each leg gives about {:.1} N of thrust; the intact leg does {:.0}% of the work of both legs.",
        a.tip,
        leg.toe_excursion_cm,
        leg.thrust_n,
        if total > 0.0 { 100.0 * intact.mean_power_w / total } else { f64::NAN }
    ));
    c.push(format!("Before each session: {}.", a.guidance.pool_entry));
    for p in &a.guidance.precautions {
        c.push(format!("Out of the water: {p}."));
    }
    c
}

/// Intensity notes of an amputated leg beyond [`intensity_notes`]: each
/// anatomical joint asked for more peak torque than the intact leg's same
/// joint, said so (no sourced strength basis for a residual limb).
pub fn amputee_intensity_notes(d: &Demand, op: &LegPrescription) -> Vec<IntensityNote> {
    let mut notes = Vec::new();
    for (j, p) in d.peak_torque_pct.iter().enumerate() {
        let (Some(p), Some(joint)) = (p, op.joints.get(j)) else {
            continue;
        };
        if *p > 100.0 {
            notes.push(IntensityNote {
                text: format!("The {joint} is asked for {p:.0}% of the intact leg's peak torque at the same joint ({:.1} N m). Check the amputated side's strength before giving it.", op.peak_torque_nm[j]),
                basis: "none sourced for a residual limb's strength; the cap is the problem file's rehab.intensity.peak_torque".into(),
            });
        }
    }
    notes
}

/// The note on one joint and direction of the operated leg against its
/// strength row: within, high, not loaded, or not sourced. Where the
/// healthy side's strength for `body` is tabled the operated leg's peak is
/// judged against its fraction of that strength, else against its fraction
/// of the healthy leg's peak.
fn strength_note(
    r: &StrengthRow,
    body: &Body,
    op: &LegPrescription,
    healthy: &LegPrescription,
) -> IntensityNote {
    let j = r.joint;
    let k = usize::from(r.direction == Direction::Negative);
    let peak = |l: &LegPrescription| {
        let (b, a) = (l.torque_offset_nm.get(j), l.torque_amplitude_nm.get(j));
        direction_peaks(b.copied().unwrap_or(0.0), a.copied().unwrap_or(0.0))[k]
    };
    let (o, h) = (peak(op), peak(healthy));
    let group = r.group();
    let mut basis = format!(
        "{} ({}; {}; applied to weeks {}-{})",
        r.finding, r.source, r.status, r.weeks[0], r.weeks[1]
    );
    let strength = healthy_strength(j, r.direction, body);
    if let Some((_, c)) = &strength {
        basis.push_str(&format!(
            "; the healthy side's strength: {} N m per kg of body mass, {} ({}; {})",
            c.nm_per_kg, c.finding, c.source, c.status
        ));
    }
    let text = match (r.fraction, strength) {
        (None, _) => format!("The operated {group}: no sourced strength fraction, so the design does not hold them below the healthy leg's and this is not judged (asked for {o:.1} N m, the healthy leg's {h:.1} N m)."),
        _ if o < NOT_LOADED_NM => format!("The operated {group} are not loaded by this kick ({o:.1} N m)."),
        (Some(f), Some((nm, _))) => against_strength(&group, o, f, nm, body),
        (Some(f), None) => against_healthy_peak(&group, o, h, f),
    };
    IntensityNote { text, basis }
}

/// The operated `group`'s peak `o` (N m) against `f` of the healthy side's
/// strength `nm` (N m) for `body`.
fn against_strength(group: &str, o: f64, f: f64, nm: f64, body: &Body) -> String {
    let own = f * nm;
    let who = match body.sex {
        crate::model::presets::Sex::Male => "man",
        crate::model::presets::Sex::Female => "woman",
    };
    let of = format!(
        "about {:.0} N m: {:.0}% of the {:.0} N m of a healthy {who} of {} kg",
        own,
        100.0 * f,
        nm,
        super::fixed(body.body_mass, 0)
    );
    let share = 100.0 * o / own;
    if o > own {
        format!("High for the stage: the operated {group} are asked for {o:.1} N m, more than their estimated strength ({of}). Consider a smaller kick, shorter sets or a float.")
    } else {
        format!("The operated {group} are asked for {o:.1} N m, {share:.0}% of their estimated strength ({of}): the kick was designed within it.")
    }
}

/// The operated `group`'s peak `o` against `f` of the healthy leg's peak `h`
/// in the same direction (N m).
fn against_healthy_peak(group: &str, o: f64, h: f64, f: f64) -> String {
    // "knee flexor peak": the group's name as an adjective
    let one = group.trim_end_matches('s');
    match pct(o, h) {
        Some(p) if p > 100.0 * f => format!(
            "High for the stage: the operated {group} are asked for {p:.0}% of the healthy leg's {one} peak ({o:.1} of {h:.1} N m), while their strength is about {:.0}% of the other side's. Consider a lower thrust target, shorter sets or a float.",
            100.0 * f
        ),
        Some(p) => format!(
            "The operated {group} are asked for {p:.0}% of the healthy leg's {one} peak ({o:.1} of {h:.1} N m): the kick was designed within their strength, about {:.0}% of the other side's.",
            100.0 * f
        ),
        None => format!("High for the stage: the operated {group} are asked for {o:.1} N m where the healthy leg's {group} give none."),
    }
}

/// Below this peak (N m) a muscle group counts as not loaded by the kick.
const NOT_LOADED_NM: f64 = 0.05;

/// How the thrust target was split between the legs, and why.
fn split_note(
    table: &StrengthTable,
    op: &LegPrescription,
    healthy: &LegPrescription,
    sized_hip_arc: Option<f64>,
) -> IntensityNote {
    let f = smallest(table);
    let weakest = table
        .iter()
        .flatten()
        .flatten()
        .filter(|r| r.fraction == Some(f))
        .map(|r| r.group())
        .next();
    let text = match (weakest, sized_hip_arc) {
        (Some(g), Some(a)) => format!(
            "The kick is sized by the hip's arc: the healthy leg's hip moves through at least {a:.0} deg each kick, the operated leg's through {:.0}% of it ({:.0} deg), the strength fraction of its weakest muscle group ({g}), so that it can kick within its strength. At the wall no thrust is asked (the legs give {} N and {} N).",
            100.0 * f,
            a * f,
            super::fixed(op.thrust_n, 2),
            super::fixed(healthy.thrust_n, 2)
        ),
        (None, Some(a)) => format!(
            "The kick is sized by the hip's arc: each hip moves through at least {a:.0} deg each kick (no strength fraction is sourced for this protocol and week). At the wall no thrust is asked."
        ),
        (Some(g), None) => format!(
            "The operated leg gives {:.2} N of thrust and the healthy leg {:.2} N, together {:.2} N: the healthy leg gives its half of the target, the operated leg {:.0}% of its half, the strength fraction of its weakest muscle group ({g}), so that it can give it within its strength. Both legs together give less than the target; a lower target for both legs, or a float, keeps the legs even.",
            op.thrust_n, healthy.thrust_n, op.thrust_n + healthy.thrust_n, 100.0 * f
        ),
        (None, None) => format!(
            "Each leg gives half of the thrust ({:.2} N operated, {:.2} N healthy): no strength fraction is sourced for this protocol and week.",
            op.thrust_n, healthy.thrust_n
        ),
    };
    IntensityNote {
        text,
        basis: "the operated leg is designed after the healthy leg, each joint and direction within its fraction (data/strength_fractions.csv) of the healthy side's strength for the patient's body where data/strength_capacity.csv gives it, else of the healthy leg's peak torque in that direction".into(),
    }
}

/// Intensity notes for the operated leg at `week` of `protocol`: how the
/// thrust was split (or, for a kick at the wall sized by the hip's arc
/// `sized_hip_arc`, how the arc was), then per joint and direction with a row in
/// `data/strength_fractions.csv`, the operated leg's peak torque in that
/// direction against its fraction of the healthy side's strength for the
/// patient's `body` (`data/strength_capacity.csv`), or where that is not
/// tabled, of the healthy leg's peak in the same direction.
pub fn intensity_notes(
    protocol: &str,
    week: f64,
    body: &Body,
    op: &LegPrescription,
    healthy: &LegPrescription,
    sized_hip_arc: Option<f64>,
) -> Vec<IntensityNote> {
    let table = strength::at(protocol, week);
    let mut notes = vec![split_note(&table, op, healthy, sized_hip_arc)];
    notes.extend(
        table
            .iter()
            .flatten()
            .flatten()
            .map(|r| strength_note(r, body, op, healthy)),
    );
    if notes.len() == 1 {
        notes.push(IntensityNote {
            text: format!("No intensity judgement: no strength fraction is listed for {protocol} at week {week}."),
            basis: "none sourced (data/strength_fractions.csv)".to_string(),
        });
    }
    notes.push(IntensityNote {
        text: format!(
            "Mean power {:.1} W per leg ({}): reported, not judged.",
            op.mean_power_w, op.name.word
        ),
        basis: "no sourced threshold for mechanical power per leg after surgery".to_string(),
    });
    notes
}

#[cfg(test)]
mod tests {
    use crate::clinic::dose::csv_fields;

    #[test]
    fn csv_fields_split_on_unquoted_commas() {
        assert_eq!(csv_fields("a,\"b, c\",d"), ["a", "b, c", "d"]);
    }
}
