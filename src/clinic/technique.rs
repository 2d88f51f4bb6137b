//! The technique and therapeutic aims of the flutter kick
//! (`data/kick_aims.csv`): a hip-driven kick, knees nearly straight, the
//! thigh back in line with the body each kick, and, where the protocol's
//! stage asks for it, the knee's full extension. Each aim is checked on a
//! leg's replayed arcs and reported with its source; with
//! `rehab.technique` "taught" they are also rows of the design
//! (`rehab::aims`).

use super::dose::csv_fields;
use serde::Serialize;

/// The shipped table.
pub const KICK_AIMS: &str = include_str!("../../data/kick_aims.csv");

/// One aim of the table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Aim {
    /// Its key (`hip_driven`, `knee_peak_flexion`, `hip_near_neutral`,
    /// `knee_extension`).
    pub key: String,
    /// Its threshold (deg), if it has one.
    pub value_deg: Option<f64>,
    /// What it asks, in the clinician's words (`{value}` stands for the
    /// threshold).
    pub words: String,
    /// The full source, or why there is none.
    pub source: String,
    /// "descriptive" or "unsourced".
    pub status: String,
}

/// The aims of the shipped table, in its order.
pub fn aims() -> Vec<Aim> {
    KICK_AIMS
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .skip(1)
        .map(|l| {
            let f = csv_fields(l);
            Aim {
                key: f[0].clone(),
                value_deg: f[1].trim().parse().ok(),
                words: f[3].clone(),
                source: f[4].clone(),
                status: f[5].clone(),
            }
        })
        .collect()
}

/// A leg's arcs in clinical degrees, `[least, most]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arcs {
    /// Hip flexion.
    pub hip: [f64; 2],
    /// Knee flexion.
    pub knee: [f64; 2],
}

/// How one leg's kick meets one aim.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AimCheck {
    /// The aim's key.
    pub key: String,
    /// Whether the kick meets it.
    pub met: bool,
    /// What the kick does, in words ("knee 73 deg, hip 28 deg").
    pub kick: String,
}

/// Check `arcs` against every aim that applies (`knee_extension` only when
/// the stage asks for it).
pub fn check(arcs: &Arcs, extension_goal: bool) -> Vec<AimCheck> {
    aims()
        .iter()
        .filter(|a| a.key != "knee_extension" || extension_goal)
        .filter_map(|a| check_one(a, arcs))
        .collect()
}

/// One aim on `arcs`; `None` for a key this version does not know.
fn check_one(a: &Aim, arcs: &Arcs) -> Option<AimCheck> {
    let ([h0, h1], [k0, k1]) = (arcs.hip, arcs.knee);
    let v = a.value_deg.unwrap_or(f64::NAN);
    let (met, kick) = match a.key.as_str() {
        "hip_driven" => (
            h1 - h0 >= k1 - k0,
            format!(
                "hip through {:.0} deg, knee through {:.0} deg",
                h1 - h0,
                k1 - k0
            ),
        ),
        "knee_peak_flexion" => (k1 <= v, format!("knee bends to {k1:.0} deg")),
        "hip_near_neutral" => (
            h0 <= v && h1 >= -v,
            format!("hip between {h0:.0} and {h1:.0} deg of flexion"),
        ),
        "knee_extension" => (k0 <= v, format!("knee straightens to {k0:.0} deg")),
        _ => return None,
    };
    Some(AimCheck {
        key: a.key.clone(),
        met,
        kick,
    })
}
