//! The operated leg designed to its own strength: the healthy leg is
//! designed first; then each joint of the operated leg, in each direction
//! (flexors, extensors), may give at most the sourced fraction
//! (`clinic::strength`) of the healthy side's strength in that direction:
//! where `data/strength_capacity.csv` gives a healthy person's strength per
//! kilogram for the muscle group and the patient's sex, of that strength for
//! the patient's body mass (the fraction is of the other side's strength,
//! not of what the healthy leg happens to use in one kick: measured, a
//! taught TKA kick's healthy knee used 3.8-4.7 N m of extension, so the
//! operated knee got 2.2-2.7 N m and could not straighten); else of the
//! healthy leg's designed peak torque in that direction. Either within the
//! problem's caps, as torque bounds of its collocation problem. The
//! thrust target is per leg: the healthy leg gives its half, the operated
//! leg `f` of its half, `f` its weakest sourced fraction (halves when
//! nothing is sourced), so both legs together give less than the target
//! when a fraction is sourced. (Measured: giving the healthy leg the rest,
//! `1 / (1 + f)` of the target, left the healthy leg of rehab_hip and
//! rehab_knee_1hz_10n unconverged and the operated leg's bounds with it.)

use super::verdict::CosineLaw;
use crate::clinic::strength::{self, muscles, CapacityRow, Direction, StrengthTable};
use crate::model::NSEG;
use crate::ocp::Bounds;
use crate::spec::rehab::Body;
use nalgebra::SVector;
use serde::Serialize;
use std::f64::consts::PI;

/// What one four-segment leg is designed to give, and within what torques.
#[derive(Debug, Clone, PartialEq)]
pub struct LegLoad {
    /// The leg's mean thrust, at least (N).
    pub thrust: f64,
    /// Per joint torque bounds tighter than the problem's caps (N m), if any.
    pub torque: Option<Bounds>,
    /// The hip's arc per kick, at least (deg), for a taught kick
    /// (`rehab.kick.hip_arc`; the operated leg's is `f` of it, as its thrust).
    pub hip_arc: Option<f64>,
}

/// One joint and direction of the operated leg's strength bound.
#[derive(Debug, Clone, Serialize)]
pub struct JointBound {
    /// Joint index (hip 0).
    pub joint: usize,
    /// "knee flexors", ...
    pub muscles: String,
    /// Which sign of the joint torque.
    pub direction: Direction,
    /// The sourced fraction (`None`: not sourced, not bounded).
    pub fraction: Option<f64>,
    /// The healthy leg's designed peak torque in this direction (N m, >= 0).
    pub healthy_peak_nm: f64,
    /// What the fraction is of: the healthy side's strength for the
    /// patient's body, or the healthy leg's designed peak.
    pub basis: Basis,
    /// The healthy side's strength for the patient's body (N m; `None`:
    /// no row in `data/strength_capacity.csv`).
    pub healthy_strength_nm: Option<f64>,
    /// Where that strength comes from (empty without one).
    pub strength_source: String,
    /// The operated leg's bound in this direction (N m, >= 0; `None`: the cap only).
    pub bound_nm: Option<f64>,
    /// Why: the finding, or why there is none.
    pub finding: String,
    /// The full source.
    pub source: String,
    /// "sourced", "applied", "unsourced".
    pub status: String,
}

/// What an operated muscle group's fraction is taken of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Basis {
    /// The healthy side's strength for the patient's body
    /// (`data/strength_capacity.csv`).
    HealthyStrength,
    /// The healthy leg's designed peak torque in that direction.
    HealthyPeak,
}

/// The healthy side's strength (N m) of joint `j` in `direction` for `body`,
/// with its row, if the table has one.
pub fn healthy_strength(j: usize, direction: Direction, body: &Body) -> Option<(f64, CapacityRow)> {
    strength::capacity(j, direction, body.sex).map(|r| (r.nm_per_kg * body.body_mass, r))
}

/// How the operated leg was designed to its strength (solution.json `rehab.strength`).
#[derive(Debug, Clone, Serialize)]
pub struct StrengthDesign {
    /// The fraction the thrust split follows (the smallest sourced; 1 if none).
    pub split_fraction: f64,
    /// Thrust target of the operated leg, then the healthy leg (N).
    pub thrust_target_n: [f64; 2],
    /// Every joint and direction with a row in `data/strength_fractions.csv`.
    pub bounds: Vec<JointBound>,
}

/// The thrust targets (operated, healthy) of a total `target` with the
/// operated leg's weakest fraction `f`: `f` of a half, and a half.
pub fn split(target: f64, f: f64) -> [f64; 2] {
    [0.5 * target * f, 0.5 * target]
}

/// Peak torque of `b + A cos` in each direction, `[positive, negative]` (>= 0).
pub fn direction_peaks(offset: f64, amplitude: f64) -> [f64; 2] {
    [(offset + amplitude).max(0.0), (amplitude - offset).max(0.0)]
}

/// A bound `U` on mesh torques keeps the law's continuous peak within `U`
/// once both sides are moved in by this much: a cosine sampled every
/// `T / n` peaks at most `A (1 - cos(pi / n))` above its samples, and
/// `A <= (U + L) / (2 cos(pi / n))`.
fn sampling_allowance(upper: f64, lower: f64, intervals: usize) -> f64 {
    let c = (PI / intervals as f64).cos();
    (upper + lower) * (1.0 - c) / (2.0 * c)
}

/// The operated leg's torque bounds from the table, the patient's `body`
/// (the healthy side's strength) or else the healthy leg's prescribed law,
/// and the caps of the problem.
pub fn operated_bounds(
    table: &StrengthTable,
    healthy: &CosineLaw,
    body: &Body,
    caps: &[f64],
    intervals: usize,
) -> (Bounds, Vec<JointBound>) {
    let mut up = SVector::<f64, NSEG>::from_fn(|i, _| caps[i]);
    let mut lo = up;
    let mut rows = Vec::new();
    for j in 0..NSEG {
        let peaks = direction_peaks(healthy.offset[j], healthy.amplitude[j]);
        for (k, direction) in [Direction::Positive, Direction::Negative]
            .into_iter()
            .enumerate()
        {
            let Some(r) = &table[j][k] else { continue };
            let row = joint_bound(r, j, direction, peaks[k], body, caps[j]);
            if let Some(b) = row.bound_nm {
                if k == 0 {
                    up[j] = b;
                } else {
                    lo[j] = b;
                }
            }
            rows.push(row);
        }
    }
    for j in 0..NSEG {
        let d = sampling_allowance(up[j], lo[j], intervals);
        (up[j], lo[j]) = ((up[j] - d).max(0.0), (lo[j] - d).max(0.0));
    }
    (
        Bounds {
            lower: -lo,
            upper: up,
        },
        rows,
    )
}

/// One joint and direction's bound: its fraction of the healthy side's
/// strength for `body` if known, else of the healthy leg's peak `peak`,
/// within `cap`.
fn joint_bound(
    r: &strength::StrengthRow,
    j: usize,
    direction: Direction,
    peak: f64,
    body: &Body,
    cap: f64,
) -> JointBound {
    let strength = healthy_strength(j, direction, body);
    let (basis, of) = match &strength {
        Some((nm, _)) => (Basis::HealthyStrength, *nm),
        None => (Basis::HealthyPeak, peak),
    };
    JointBound {
        joint: j,
        muscles: format!("{} {}", strength::JOINTS[j], muscles(j, direction)),
        direction,
        fraction: r.fraction,
        healthy_peak_nm: peak,
        basis,
        healthy_strength_nm: strength.as_ref().map(|s| s.0),
        strength_source: strength.map_or(String::new(), |s| s.1.source),
        bound_nm: r.fraction.map(|f| (f * of).min(cap)),
        finding: r.finding.clone(),
        source: r.source.clone(),
        status: r.status.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_and_peaks() {
        let [o, h] = split(4.0, 0.6);
        assert!((h - 2.0).abs() < 1e-12 && (o / h - 0.6).abs() < 1e-12);
        assert_eq!(direction_peaks(-20.0, 8.0), [0.0, 28.0]);
        assert_eq!(direction_peaks(2.0, 8.0), [10.0, 6.0]);
    }

    #[test]
    fn a_fraction_of_the_healthy_sides_strength_where_known() {
        use crate::model::presets::Sex;
        let table = strength::at("tka", 3.0);
        let body = Body {
            sex: Sex::Male,
            body_mass: 75.0,
            height: 1.75,
        };
        // a healthy kick that barely loads the knee extensors
        let law = CosineLaw {
            amplitude: vec![10.0, 8.0, 0.0, 0.0],
            delay: vec![0.0; 4],
            offset: vec![0.0, -4.0, 0.0, 0.0],
            omega: 1.0,
        };
        let (_, rows) = operated_bounds(&table, &law, &body, &[60.0, 40.0, 0.0, 0.0], 40);
        let ext = rows.iter().find(|r| r.muscles == "knee extensors").unwrap();
        let flex = rows.iter().find(|r| r.muscles == "knee flexors").unwrap();
        assert_eq!(ext.basis, Basis::HealthyStrength);
        assert_eq!(ext.healthy_peak_nm, 4.0);
        // 0.58 x 1.34 N m/kg x 75 kg = 58.3 N m, above the 40 N m cap
        assert!((ext.healthy_strength_nm.unwrap() - 100.5).abs() < 1e-9);
        assert_eq!(ext.bound_nm, Some(40.0));
        // 0.68 x 0.69 N m/kg x 75 kg = 35.19 N m
        assert!((flex.bound_nm.unwrap() - 0.68 * 0.69 * 75.0).abs() < 1e-9);
        // the hip after hip surgery has no strength row: the healthy leg's peak
        let tha = strength::at("tha_posterior", 3.0);
        let (_, rows) = operated_bounds(&tha, &law, &body, &[60.0, 40.0, 0.0, 0.0], 40);
        let hip = rows.iter().find(|r| r.muscles == "hip extensors").unwrap();
        assert_eq!(
            (hip.basis, hip.bound_nm),
            (Basis::HealthyPeak, Some(0.82 * 10.0))
        );
    }

    #[test]
    fn sampled_cosine_stays_within_the_bound() {
        let (u, l, n) = (10.0, 4.0, 40usize);
        let d = sampling_allowance(u, l, n);
        // the worst case: the widest cosine whose samples touch both moved-in bounds
        let c = (PI / n as f64).cos();
        let a = (u - d + l - d) / (2.0 * c);
        let b = (u - d) - a * c;
        assert!(b + a <= u + 1e-12);
    }
}
