//! The load of a rehab programme per protocol stage
//! (`data/load_progression.csv`): each week's thrust target, and a taught
//! kick's hip arc, is the problem's times the fraction of the week's row.

use super::dose::csv_fields;
use serde::Serialize;

/// The shipped table.
pub const LOAD_PROGRESSION: &str = include_str!("../../data/load_progression.csv");

/// One step of the load.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoadStep {
    /// Protocol id.
    pub protocol: String,
    /// Weeks after surgery, from (inclusive) and to (exclusive; infinite: open).
    pub weeks: [f64; 2],
    /// The week's thrust target over the problem's.
    pub thrust_fraction: f64,
    /// The week's hip arc (`rehab.kick.hip_arc`) over the problem's.
    pub hip_arc_fraction: f64,
    /// The stage in words.
    pub stage: String,
    /// The source, or why there is none.
    pub source: String,
    /// "sourced" or "unsourced".
    pub status: String,
}

/// Parse one data line.
fn step(line: &str) -> Option<LoadStep> {
    let f = csv_fields(line);
    let week = |i: usize| match f.get(i)?.trim() {
        "*" => Some(f64::INFINITY),
        s => s.parse::<f64>().ok(),
    };
    Some(LoadStep {
        protocol: f.first()?.clone(),
        weeks: [week(1)?, week(2)?],
        thrust_fraction: f.get(3)?.trim().parse().ok()?,
        hip_arc_fraction: f.get(4)?.trim().parse().ok()?,
        stage: f.get(5)?.clone(),
        source: f.get(6)?.clone(),
        status: f.get(7)?.clone(),
    })
}

/// Every step of the shipped table (a malformed row panics: the table
/// ships with the binary and its unit test parses it).
pub fn steps() -> Vec<LoadStep> {
    LOAD_PROGRESSION
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .skip(1)
        .map(|l| step(l).unwrap_or_else(|| panic!("data/load_progression.csv: bad row {l}")))
        .collect()
}

/// The step of `protocol` at `week`, if the table has one.
pub fn at(protocol: &str, week: f64) -> Option<LoadStep> {
    steps()
        .into_iter()
        .find(|s| s.protocol == protocol && week >= s.weeks[0] && week < s.weeks[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tka_load_rises_with_the_stages_and_never_falls() {
        let f = |w: f64| at("tka", w).unwrap().thrust_fraction;
        assert_eq!(
            (f(1.0), f(2.0), f(5.0), f(6.0), f(12.0)),
            (0.5, 0.75, 0.75, 1.0, 1.0)
        );
        let mut s: Vec<LoadStep> = steps();
        s.retain(|s| s.protocol == "tka");
        assert!(s
            .windows(2)
            .all(|w| w[1].thrust_fraction > w[0].thrust_fraction));
        assert!(s
            .windows(2)
            .all(|w| w[1].hip_arc_fraction > w[0].hip_arc_fraction));
        assert_eq!(at("tka", 12.0).unwrap().hip_arc_fraction, 1.0);
        assert!(at("acl", 3.0).is_none());
    }
}
