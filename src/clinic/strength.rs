//! The operated leg's strength per muscle group as a fraction of the other
//! side's (`data/strength_fractions.csv`), per protocol and weeks after
//! surgery: what bounds the operated leg's torques in its design and what
//! the report's intensity notes compare with.

use super::dose::csv_fields;
use crate::model::presets::Sex;
use crate::model::NSEG;
use serde::Serialize;

/// The shipped table.
pub const STRENGTH_FRACTIONS: &str = include_str!("../../data/strength_fractions.csv");

/// Which way a joint torque turns the joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// Positive joint torque: hip flexors, knee extensors, ankle dorsiflexors, toe extensors.
    Positive,
    /// Negative joint torque: hip extensors, knee flexors, ankle plantarflexors, toe flexors.
    Negative,
}

/// The muscle group that gives joint `j`'s torque in direction `d`
/// ("flexors", "extensors", "dorsiflexors", "plantarflexors").
pub fn muscles(j: usize, d: Direction) -> &'static str {
    match (j, d) {
        (0, Direction::Positive) | (1, Direction::Negative) => "flexors",
        (0, Direction::Negative) | (1, Direction::Positive) => "extensors",
        (2, Direction::Positive) => "dorsiflexors",
        (2, Direction::Negative) => "plantarflexors",
        (_, Direction::Positive) => "extensors",
        (_, Direction::Negative) => "flexors",
    }
}

/// The joint names of the table's `joint` column, hip first.
pub const JOINTS: [&str; NSEG] = ["hip", "knee", "ankle", "toes"];

/// One row of the table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StrengthRow {
    /// Protocol id.
    pub protocol: String,
    /// Joint index (hip 0 .. toes 3).
    pub joint: usize,
    /// Which torque direction the muscle group gives.
    pub direction: Direction,
    /// Weeks after surgery it applies to, `[from, to]` (inclusive).
    pub weeks: [f64; 2],
    /// Operated strength over the other side's; `None`: not sourced.
    pub fraction: Option<f64>,
    /// The finding (or why there is none).
    pub finding: String,
    /// The full source, or "none found".
    pub source: String,
    /// "sourced", "applied" or "unsourced".
    pub status: String,
}

impl StrengthRow {
    /// "knee flexors".
    pub fn group(&self) -> String {
        format!(
            "{} {}",
            JOINTS[self.joint],
            muscles(self.joint, self.direction)
        )
    }
}

/// The direction of muscle group `name` at joint `j`.
fn direction_of(j: usize, name: &str) -> Option<Direction> {
    [Direction::Positive, Direction::Negative]
        .into_iter()
        .find(|&d| muscles(j, d) == name)
}

/// Parse one data line.
fn row(line: &str) -> Option<StrengthRow> {
    let f = csv_fields(line);
    let num = |i: usize| f.get(i)?.trim().parse::<f64>().ok();
    let name = f.get(1)?.as_str();
    let joint = JOINTS.iter().position(|j| *j == name)?;
    Some(StrengthRow {
        protocol: f.first()?.clone(),
        joint,
        direction: direction_of(joint, f.get(2)?)?,
        weeks: [num(3)?, num(4)?],
        fraction: num(5),
        finding: f.get(6)?.clone(),
        source: f.get(7)?.clone(),
        status: f.get(8)?.clone(),
    })
}

/// Every row of the shipped table (a malformed row panics: the table ships
/// with the binary and `tests` parse it).
pub fn rows() -> Vec<StrengthRow> {
    STRENGTH_FRACTIONS
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .skip(1)
        .map(|l| row(l).unwrap_or_else(|| panic!("data/strength_fractions.csv: bad row {l}")))
        .collect()
}

/// Per joint and direction (`[positive, negative]`), the row that applies
/// at `week` of `protocol`, if any.
pub type StrengthTable = [[Option<StrengthRow>; 2]; NSEG];

/// The rows of `protocol` at `week`, per joint and direction.
pub fn at(protocol: &str, week: f64) -> StrengthTable {
    let mut t: StrengthTable = Default::default();
    for r in rows()
        .into_iter()
        .filter(|r| r.protocol == protocol && week >= r.weeks[0] && week <= r.weeks[1])
    {
        let k = match r.direction {
            Direction::Positive => 0,
            Direction::Negative => 1,
        };
        let (j, slot) = (r.joint, k);
        t[j][slot] = Some(r);
    }
    t
}

/// The sourced fraction of joint `j` in direction slot `k` (0 positive, 1 negative).
pub fn fraction(t: &StrengthTable, j: usize, k: usize) -> Option<f64> {
    t.get(j)?.get(k)?.as_ref()?.fraction
}

/// The smallest fraction of the table (1 if none): the share of the
/// thrust the operated leg gives is `f / (1 + f)` of the target.
pub fn smallest(t: &StrengthTable) -> f64 {
    t.iter()
        .flatten()
        .filter_map(|r| r.as_ref()?.fraction)
        .fold(1.0, f64::min)
}

/// The shipped table of the healthy side's strength per kilogram of body mass.
pub const STRENGTH_CAPACITY: &str = include_str!("../../data/strength_capacity.csv");

/// One row of `data/strength_capacity.csv`: a healthy person's maximal
/// isometric torque of one muscle group, per kilogram of body mass.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CapacityRow {
    /// Joint index (hip 0 .. toes 3).
    pub joint: usize,
    /// Which torque direction the muscle group gives.
    pub direction: Direction,
    /// Whose figure.
    pub sex: Sex,
    /// Strength (N m per kg of body mass).
    pub nm_per_kg: f64,
    /// The figure and why it was chosen.
    pub finding: String,
    /// The full source.
    pub source: String,
    /// "sourced", "applied" or "unsourced".
    pub status: String,
}

/// Parse one data line of the strength table.
fn capacity_row(line: &str) -> Option<CapacityRow> {
    let f = csv_fields(line);
    let name = f.first()?.as_str();
    let joint = JOINTS.iter().position(|j| *j == name)?;
    let sex = match f.get(2)?.as_str() {
        "male" => Sex::Male,
        "female" => Sex::Female,
        _ => return None,
    };
    Some(CapacityRow {
        joint,
        direction: direction_of(joint, f.get(1)?)?,
        sex,
        nm_per_kg: f.get(3)?.trim().parse().ok().filter(|v: &f64| *v > 0.0)?,
        finding: f.get(4)?.clone(),
        source: f.get(5)?.clone(),
        status: f.get(6)?.clone(),
    })
}

/// Every row of the shipped strength table (a malformed row panics: the
/// table ships with the binary and `tests` parse it).
pub fn capacity_rows() -> Vec<CapacityRow> {
    STRENGTH_CAPACITY
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .skip(1)
        .map(|l| {
            capacity_row(l).unwrap_or_else(|| panic!("data/strength_capacity.csv: bad row {l}"))
        })
        .collect()
}

/// The healthy strength of joint `joint`'s muscles in `direction` for a
/// person of `sex`, if the table has it.
pub fn capacity(joint: usize, direction: Direction, sex: Sex) -> Option<CapacityRow> {
    capacity_rows()
        .into_iter()
        .find(|r| r.joint == joint && r.direction == direction && r.sex == sex)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_rows_parse() {
        let r = rows();
        assert!(r.len() >= 5);
        assert!(r.iter().all(|r| r
            .fraction
            .map_or(r.status == "unsourced", |f| f > 0.0 && f <= 1.0)));
        let t = at("tka", 3.0);
        assert_eq!(fraction(&t, 1, 0), Some(0.58));
        assert_eq!(fraction(&t, 1, 1), Some(0.68));
        assert_eq!(fraction(&t, 0, 0), None);
        assert_eq!(smallest(&t), 0.58);
        assert_eq!(t[1][1].as_ref().unwrap().group(), "knee flexors");
    }

    #[test]
    fn shipped_strength_rows_parse() {
        let r = capacity_rows();
        assert_eq!(r.len(), 4);
        let ext = capacity(1, Direction::Positive, Sex::Male).unwrap();
        assert_eq!(ext.nm_per_kg, 1.34);
        assert_eq!(
            capacity(1, Direction::Negative, Sex::Female)
                .unwrap()
                .nm_per_kg,
            0.46
        );
        assert!(capacity(0, Direction::Positive, Sex::Male).is_none());
        assert!(r
            .iter()
            .all(|r| r.source.contains("2021") && r.status == "applied"));
    }
}
