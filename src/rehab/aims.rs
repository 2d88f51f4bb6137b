//! The flutter kick's technique aims (`clinic::technique`, from
//! `data/kick_aims.csv`) as rows of a four-segment leg's collocation
//! problem, so that the design is the kick a physiotherapist teaches and
//! not only checked against it. In clinical degrees `h` (hip flexion) and
//! `k` (knee flexion) at mesh node `j` of `n`, with the problem's margin
//! `m` and the aim's threshold `v`:
//!
//! - hip near neutral: `|h(0)| <= v - m` (node 0 is the hip's turning
//!   point: its rate is held at zero there);
//! - knees nearly straight: `k(j) <= v - m` at every node;
//! - hip-driven: `|k(j) - k(0)| <= (h(n/2) - h(0) - m) / 2` at every node,
//!   so the knee's arc is at most `h(n/2) - h(0) - m`, less than the hip's;
//! - the stage's knee-extension goal (operated leg): `k(0) <= v - m`, the
//!   knee straight as the thigh comes back in line with the body.
//!
//! Where a limit the robust back-off raised leaves no room under an aim's
//! threshold, the row keeps 1 deg above the limit: the aim is then not met,
//! and the report's check of the replayed kick says so.

use crate::clinic::protocol::ClinicalLimits;
use crate::clinic::technique::Aim;
use crate::ocp::AngleRow;

/// Hip and knee: the joints the aims shape.
const HIP: usize = 0;
const KNEE: usize = 1;

/// The room an aim keeps above a limit's floor (deg) when the floor has
/// risen past the aim's threshold.
const ROOM_DEG: f64 = 1.0;

/// The kick's size: `h(n/2) - h(0) >= arc + m`, so that the hip's arc, with
/// the margin, is at least `arc_deg`.
pub fn hip_arc_row(arc_deg: f64, margin_deg: f64, intervals: usize) -> AngleRow {
    let terms = vec![(intervals / 2, HIP, 1.0), (0, HIP, -1.0)];
    row(terms, arc_deg + margin_deg, f64::INFINITY)
}

/// The rows of every aim in `aims` that this version knows, for a leg whose
/// limits (after any back-off) are `range`, with `margin_deg` inside every
/// limit and aim, on a mesh of `intervals`; `extension_goal` for the leg
/// whose stage asks for full knee extension.
pub fn aim_rows(
    aims: &[Aim],
    range: &ClinicalLimits,
    margin_deg: f64,
    intervals: usize,
    extension_goal: bool,
) -> Vec<AngleRow> {
    let floor = |joint: usize| range.get(joint).map(|[lo, _]| lo + margin_deg);
    let mut rows = Vec::new();
    for a in aims {
        let v = a.value_deg.map_or(0.0, |v| v - margin_deg);
        match a.key.as_str() {
            "hip_near_neutral" => {
                let top = v.max(floor(HIP).map_or(v, |f| f + ROOM_DEG));
                rows.push(row(vec![(0, HIP, 1.0)], -v, top));
            }
            "knee_peak_flexion" => {
                let top = v.max(floor(KNEE).map_or(v, |f| f + ROOM_DEG));
                // knee flexion is minus the relative angle q_1
                rows.extend(
                    (0..intervals).map(|j| row(vec![(j, KNEE, -1.0)], f64::NEG_INFINITY, top)),
                );
            }
            "hip_driven" => rows.extend(hip_driven_rows(margin_deg, intervals)),
            "knee_extension" if extension_goal => {
                let top = v.max(floor(KNEE).map_or(v, |f| f + ROOM_DEG));
                rows.push(row(vec![(0, KNEE, -1.0)], f64::NEG_INFINITY, top));
            }
            _ => {}
        }
    }
    rows
}

/// `k(j) - k(0) <= (h(n/2) - h(0) - m) / 2` and `k(0) - k(j) <= ...` for
/// every node `j > 0`, with `k = -q_1`, `h = q_0`.
fn hip_driven_rows(margin_deg: f64, intervals: usize) -> Vec<AngleRow> {
    let half = intervals / 2;
    let hip_arc = [(half, HIP, -0.5), (0, HIP, 0.5)];
    let mut rows = Vec::new();
    for j in 1..intervals {
        for sign in [1.0, -1.0] {
            // sign (k(j) - k(0)) = sign (q_1(0) - q_1(j))
            let mut terms = vec![(j, KNEE, -sign), (0, KNEE, sign)];
            terms.extend_from_slice(&hip_arc);
            rows.push(row(terms, f64::NEG_INFINITY, -0.5 * margin_deg));
        }
    }
    rows
}

/// A row in degrees, its bounds in radians.
fn row(terms: Vec<(usize, usize, f64)>, lower_deg: f64, upper_deg: f64) -> AngleRow {
    AngleRow {
        terms,
        lower: lower_deg.to_radians(),
        upper: upper_deg.to_radians(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clinic::technique::aims;

    /// The rows' value at clinical hip and knee angles per node (deg).
    fn value(r: &AngleRow, hip: &[f64], knee: &[f64]) -> f64 {
        r.terms
            .iter()
            .map(|&(j, i, c)| c * if i == HIP { hip[j] } else { -knee[j] }.to_radians())
            .sum()
    }

    fn holds(rows: &[AngleRow], hip: &[f64], knee: &[f64]) -> bool {
        rows.iter().all(|r| {
            let v = value(r, hip, knee);
            v >= r.lower - 1e-12 && v <= r.upper + 1e-12
        })
    }

    /// A kick of hip arc `ha` from `h0` and knee arc `ka` from `k0`, sampled
    /// at `n` nodes with the hip's extreme at node 0.
    fn kick(n: usize, h0: f64, ha: f64, k0: f64, ka: f64) -> (Vec<f64>, Vec<f64>) {
        let s = |j: usize| 0.5 * (1.0 - (2.0 * std::f64::consts::PI * j as f64 / n as f64).cos());
        (
            (0..n).map(|j| h0 + ha * s(j)).collect(),
            (0..n).map(|j| k0 + ka * s(j)).collect(),
        )
    }

    #[test]
    fn a_hip_driven_kick_meets_the_rows_and_a_pedalling_one_does_not() {
        let limits = ClinicalLimits {
            hip_flexion: Some([-20.0, 120.0]),
            knee_flexion: Some([0.0, 110.0]),
            ..Default::default()
        };
        let rows = aim_rows(&aims(), &limits, 2.0, 20, true);
        // hip 0..30, knee 2..30 (its arc 28 <= 30 - 2), straight at node 0
        let (h, k) = kick(20, 0.0, 30.0, 2.0, 14.0);
        assert!(holds(&rows, &h, &k));
        // the knee's arc past the hip's less the margin
        let (h, k) = kick(20, 0.0, 30.0, 2.0, 29.0);
        assert!(!holds(&rows, &h, &k));
        // knee bent to 70 deg
        let (h, k) = kick(20, 0.0, 80.0, 2.0, 68.0);
        assert!(!holds(&rows, &h, &k));
        // hip never back to neutral
        let (h, k) = kick(20, 20.0, 30.0, 2.0, 10.0);
        assert!(!holds(&rows, &h, &k));
        // knee not straight when the hip is back in line
        let (h, k) = kick(20, 0.0, 30.0, 10.0, 10.0);
        assert!(!holds(&rows, &h, &k));
    }

    #[test]
    fn a_raised_floor_keeps_room_above_it() {
        let limits = ClinicalLimits {
            knee_flexion: Some([8.0, 110.0]),
            ..Default::default()
        };
        let rows = aim_rows(&aims(), &limits, 2.0, 20, true);
        let ext = rows.last().unwrap();
        assert_eq!(ext.terms, vec![(0, KNEE, -1.0)]);
        assert!((ext.upper.to_degrees() - 11.0).abs() < 1e-12);
    }
}
