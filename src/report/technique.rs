//! The report's section "Technique and therapeutic aims": each leg's
//! replayed arcs against the flutter kick's aims (`clinic::technique`,
//! `data/kick_aims.csv`), in summary.md and report.html alike.

use super::prescription::{LegPrescription, Prescription};
use crate::clinic::technique::{self, AimCheck, Arcs};
use serde::Serialize;

/// One leg's checks.
#[derive(Debug, Clone, Serialize)]
pub struct LegTechnique {
    /// The leg ("operated (right)").
    pub leg: String,
    /// Each aim that applies to it.
    pub checks: Vec<AimCheck>,
}

/// The checks of every leg with a knee (operated first); the stage's
/// extension goal (`extension_goal`) applies to the operated leg only.
pub fn checks(legs: &[LegPrescription], extension_goal: bool) -> Vec<LegTechnique> {
    legs.iter()
        .enumerate()
        .filter_map(|(i, l)| {
            let arcs = Arcs {
                hip: l.hip_flexion_deg,
                knee: l.knee_flexion_deg?,
            };
            Some(LegTechnique {
                leg: l.name.to_string(),
                checks: technique::check(&arcs, extension_goal && i == 0),
            })
        })
        .collect()
}

/// What the section says below its table when the aims were only checked.
const CHECKED_NOT_DESIGNED: &str = "These aims are checked on the kick, not designed for: the kick is the least-effort kick that gives the thrust target. At the wall that kick bends the knee; a hip-driven kick with nearly straight knees gave a quarter to an eighth of the thrust for the same effort when the project measured it (docs/clinicians.md). An aim not met is one this kick does not practise: teach it separately, or lower the thrust target.";

/// What it says when the aims shaped the design.
const DESIGNED: &str = "These aims shaped the kick: each was a condition of the design of every leg with a knee and an ankle (the stage's extension goal the operated leg's), so the kick is the least-effort kick that meets them and gives the thrust target. The table checks them again on the kick as simulated; an aim not met there is one the kick comes close to but does not hold.";

/// The section in the summary's markdown (empty without checks).
pub fn markdown(p: &Prescription) -> String {
    let Some(first) = p.technique.first() else {
        return String::new();
    };
    let mut m = String::from("## Technique and therapeutic aims\n\n| aim |");
    for l in &p.technique {
        m.push_str(&format!(" {} |", l.leg));
    }
    m.push_str(&format!("\n|---|{}\n", "---|".repeat(p.technique.len())));
    let aims = technique::aims();
    for c in &first.checks {
        let aim = aims.iter().find(|a| a.key == c.key);
        let words = aim.map_or(c.key.clone(), aim_words);
        m.push_str(&format!("| {words} |"));
        for l in &p.technique {
            m.push_str(&format!(
                " {} |",
                cell(l.checks.iter().find(|k| k.key == c.key))
            ));
        }
        m.push('\n');
    }
    let after = if p.technique_designed {
        DESIGNED
    } else {
        CHECKED_NOT_DESIGNED
    };
    m.push_str(&format!("\n{after}\n\n"));
    m
}

/// An aim as the table's first column says it, its threshold's status with it.
fn aim_words(a: &technique::Aim) -> String {
    let basis = match a.status.as_str() {
        "unsourced" => " (number unsourced)",
        "descriptive" => " (a coaching description)",
        _ => "",
    };
    let value = a.value_deg.map(|v| format!("{v:.0}")).unwrap_or_default();
    format!(
        "{}{basis}",
        super::capitalised(&a.words.replace("{value}", &value))
    )
}

/// One leg's cell: met or not, and what the kick does.
fn cell(c: Option<&AimCheck>) -> String {
    match c {
        None => "does not apply".into(),
        Some(c) if c.met => format!("met: {}", c.kick),
        Some(c) => format!("**not met**: {}", c.kick),
    }
}

/// The aims' sources for the report's reference list, each once.
pub fn sources() -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for a in technique::aims() {
        let s = format!("Flutter-kick aim `{}` ({}): {}", a.key, a.status, a.source);
        out.push(s);
    }
    out
}
