//! The prescription: what the patient does, in clinical terms, read off the
//! prescribed (equation-(7)) schedule re-simulated on each leg.

use super::trace::{min_max, toe_excursion, Trace, CLINICAL_NAMES};
use crate::model::NSEG;
use crate::rehab::protocol::ClinicalLimits;
use crate::rehab::verdict::Role;
use crate::torque::CosineTorque;
use serde::Serialize;

/// The shipped intensity bases (`data/intensity_basis.csv`).
pub const INTENSITY_BASIS: &str = include_str!("../../data/intensity_basis.csv");

/// One leg's prescription.
#[derive(Debug, Clone, Serialize)]
pub struct LegPrescription {
    /// Operated or healthy.
    pub role: Role,
    /// Hip flexion arc, smallest and largest (deg; negative is extension).
    pub hip_flexion_deg: [f64; 2],
    /// Knee flexion arc (deg).
    pub knee_flexion_deg: [f64; 2],
    /// Ankle dorsiflexion arc (deg; `q_3 - 90`, negative: plantarflexion).
    pub ankle_dorsiflexion_deg: [f64; 2],
    /// Toe (MTP) extension arc (deg; `q_4`).
    pub toe_extension_deg: [f64; 2],
    /// Vertical excursion of the toe tip, highest minus lowest (cm).
    pub toe_excursion_cm: f64,
    /// Peak joint torque per joint, `|b| + A` (N m).
    pub peak_torque_nm: [f64; NSEG],
    /// Mean mechanical power of the leg's torques over the last cycle (W).
    pub mean_power_w: f64,
    /// The same per joint, `tau_j q_j'` (W).
    pub joint_power_w: [f64; NSEG],
    /// Mean thrust of the leg over the last cycle (N).
    pub thrust_n: f64,
    /// The schedule per joint: offset `b` (N m).
    pub torque_offset_nm: [f64; NSEG],
    /// Amplitude `A` (N m).
    pub torque_amplitude_nm: [f64; NSEG],
    /// Delay `d` (s) of `b + A cos(omega (t - d))`.
    pub torque_delay_s: [f64; NSEG],
    /// The clinical ranges allowed (deg).
    pub allowed: ClinicalLimits,
    /// The schedule's initial angles `phi` (rad) at `t = 0`, where the replay starts.
    pub initial_phi: [f64; NSEG],
    /// Its initial rates `phi'` (rad/s).
    pub initial_dphi: [f64; NSEG],
}

/// The operated leg's demand as a percentage of the healthy leg's.
#[derive(Debug, Clone, Serialize)]
pub struct Demand {
    /// Peak torque per joint (%; `null` where the healthy leg's is zero).
    pub peak_torque_pct: [Option<f64>; NSEG],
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
}

/// Read one leg's prescription off its replayed trace.
pub fn leg_prescription(
    role: Role,
    law: &CosineTorque<NSEG>,
    x0: ([f64; NSEG], [f64; NSEG]),
    trace: &Trace,
    allowed: ClinicalLimits,
) -> LegPrescription {
    let arc = |j: usize| min_max(&trace.clinical[j]);
    LegPrescription {
        role,
        hip_flexion_deg: arc(0),
        knee_flexion_deg: arc(1),
        ankle_dorsiflexion_deg: arc(2),
        toe_extension_deg: arc(3),
        toe_excursion_cm: 100.0 * toe_excursion(trace),
        peak_torque_nm: std::array::from_fn(|j| law.offset[j].abs() + law.amplitude[j].abs()),
        mean_power_w: trace.mean_power,
        joint_power_w: trace.joint_power,
        thrust_n: trace.mean_thrust,
        torque_offset_nm: law.offset.into(),
        torque_amplitude_nm: law.amplitude.into(),
        torque_delay_s: law.delay.into(),
        allowed,
        initial_phi: x0.0,
        initial_dphi: x0.1,
    }
}

/// `100 a / b`, or `None` when `b` is (nearly) zero.
fn pct(a: f64, b: f64) -> Option<f64> {
    (b.abs() > 1e-9).then(|| 100.0 * a / b)
}

/// The operated leg's demand relative to the healthy leg's.
pub fn demand(operated: &LegPrescription, healthy: &LegPrescription) -> Demand {
    Demand {
        peak_torque_pct: std::array::from_fn(|j| {
            pct(operated.peak_torque_nm[j], healthy.peak_torque_nm[j])
        }),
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

/// Plain cues for the patient from the operated leg's numbers.
pub fn cues(kick_hz: f64, leg: &LegPrescription, passive: [bool; NSEG]) -> Vec<String> {
    let mut c = vec![format!(
        "Kick {:.0} times a minute with each leg ({kick_hz:.2} Hz), the legs alternating.",
        60.0 * kick_hz
    )];
    let [hip, knee] = [leg.joint_power_w[0].abs(), leg.joint_power_w[1].abs()];
    if hip + knee > 0.0 {
        let share = 100.0 * hip / (hip + knee);
        c.push(if share >= 50.0 {
            format!("Kick from the hip: the hip does {share:.0}% of the work, the knee follows.")
        } else {
            format!(
                "The knee does most of the work ({:.0}%), the hip guides the kick.",
                100.0 - share
            )
        });
    }
    let [h0, h1] = leg.hip_flexion_deg;
    c.push(format!(
        "The thigh moves between {} and {}.",
        hip_words(h0),
        hip_words(h1)
    ));
    let [k0, k1] = leg.knee_flexion_deg;
    let ceiling = leg
        .allowed
        .knee_flexion
        .map(|[_, hi]| format!(" (allowed: {hi:.0} deg)"))
        .unwrap_or_default();
    c.push(format!(
        "The knee bends from {k0:.0} to at most {k1:.0} deg{ceiling}; it never straightens fully."
    ));
    if k0 < 1.0 {
        c.pop();
        c.push(format!(
            "The knee straightens fully and bends to at most {k1:.0} deg{ceiling}."
        ));
    }
    let ankle = ankle_words(leg.ankle_dorsiflexion_deg);
    c.push(if passive[2] {
        format!("Let the ankle stay relaxed: the water moves the foot between {ankle}.")
    } else {
        format!("The ankle works between {ankle}.")
    });
    if passive[3] {
        c.push("Let the toes stay relaxed.".to_string());
    }
    c.push(format!(
        "Keep the kick small: the toes travel {:.0} cm up and down; each leg gives {:.1} N of thrust.",
        leg.toe_excursion_cm, leg.thrust_n
    ));
    c
}

/// One row of `data/intensity_basis.csv`.
#[derive(Debug, Clone)]
pub struct Basis {
    /// Protocol id.
    pub protocol: String,
    /// Joint name.
    pub joint: String,
    /// Weeks after surgery it applies to, `[from, to]`.
    pub weeks: [f64; 2],
    /// Operated joint's strength as a fraction of the other side's.
    pub strength_fraction: f64,
    /// The finding.
    pub finding: String,
    /// Its source.
    pub source: String,
}

/// Split one CSV line into fields (double-quoted fields may hold commas).
fn csv_fields(line: &str) -> Vec<String> {
    let (mut out, mut cur, mut quoted) = (Vec::new(), String::new(), false);
    for ch in line.chars() {
        match ch {
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(std::mem::take(&mut cur)),
            _ => cur.push(ch),
        }
    }
    out.push(cur);
    out
}

/// The shipped intensity bases.
pub fn bases() -> Vec<Basis> {
    INTENSITY_BASIS
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .skip(1)
        .filter_map(|l| {
            let f = csv_fields(l);
            let num = |i: usize| f.get(i)?.trim().parse::<f64>().ok();
            Some(Basis {
                protocol: f.first()?.clone(),
                joint: f.get(1)?.clone(),
                weeks: [num(2)?, num(3)?],
                strength_fraction: num(4)?,
                finding: f.get(5)?.clone(),
                source: f.get(6)?.clone(),
            })
        })
        .collect()
}

/// Intensity notes for the operated leg at `week` of `protocol`.
pub fn intensity_notes(
    protocol: &str,
    week: f64,
    d: &Demand,
    op: &LegPrescription,
) -> Vec<IntensityNote> {
    let mut notes = Vec::new();
    for b in bases()
        .iter()
        .filter(|b| b.protocol == protocol && week >= b.weeks[0] && week <= b.weeks[1])
    {
        let j = CLINICAL_NAMES
            .iter()
            .position(|n| n.starts_with(&b.joint))
            .unwrap_or(1);
        let Some(p) = d.peak_torque_pct[j] else {
            continue;
        };
        let limit = 100.0 * b.strength_fraction;
        let basis = format!(
            "{} ({}; applied to weeks {}-{})",
            b.finding, b.source, b.weeks[0], b.weeks[1]
        );
        let text = if p > limit {
            format!(
                "High for the stage: the operated {} is asked for {p:.0}% of the healthy leg's peak {} torque ({:.1} N m), while its strength is about {limit:.0}% of the other side's. Consider a lower thrust target, shorter sets or a float.",
                b.joint, b.joint, op.peak_torque_nm[j]
            )
        } else {
            format!(
                "The operated {} is asked for {p:.0}% of the healthy leg's peak {} torque, within its expected {limit:.0}% strength.",
                b.joint, b.joint
            )
        };
        notes.push(IntensityNote { text, basis });
    }
    if notes.is_empty() {
        notes.push(IntensityNote {
            text: format!("No intensity judgement: data/intensity_basis.csv has no strength basis for `{protocol}` at week {week}."),
            basis: "none sourced".to_string(),
        });
    }
    notes.push(IntensityNote {
        text: format!("Mean power {:.1} W per leg (operated): reported, not judged.", op.mean_power_w),
        basis: "no sourced threshold for mechanical power per leg after surgery (data/intensity_basis.csv)".to_string(),
    });
    notes
}

#[cfg(test)]
mod tests {
    use super::{bases, csv_fields};

    #[test]
    fn shipped_bases_parse() {
        let b = bases();
        assert!(!b.is_empty());
        assert!(b
            .iter()
            .all(|b| b.strength_fraction > 0.0 && b.strength_fraction <= 1.0));
        assert_eq!(csv_fields("a,\"b, c\",d"), ["a", "b, c", "d"]);
    }
}
