//! Whether a 3D kick keeps its limits: the designed torques replayed on
//! legs drawn around the patient's (their segments' masses and lengths and
//! the water's density and coefficients, [`perturbed_chain`]), and every
//! joint angle of every sample checked against the limits without their
//! margin.

use super::model::{Coordinate, Leg3d, DOF, OUT_OF_PLANE};
use super::nlp::{Collocation3d, Range3d};
use super::replay::simulate_reduced;
use crate::model::uncertainty::perturbed_chain;
use crate::model::PlanarChain;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

/// How the Monte Carlo draws its legs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Uncertainty3d {
    /// Relative half-width of every uniform perturbation.
    pub relative: f64,
    /// Samples.
    pub samples: usize,
    /// Seed (ChaCha8).
    pub seed: u64,
    /// Kick cycles replayed per sample.
    pub cycles: usize,
}

/// What the Monte Carlo found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MonteCarlo3d {
    /// How the legs were drawn.
    pub uncertainty: Uncertainty3d,
    /// Largest crossing of a limit over every sample and point (rad;
    /// negative: every angle inside by that much; infinite: a failed replay).
    pub worst_crossing: f64,
    /// The coordinate of the worst crossing.
    pub worst_coordinate: &'static str,
    /// Samples that crossed a limit by more than the tolerance.
    pub unsafe_samples: usize,
    /// Per coordinate, the largest crossing of its upper limit (rad;
    /// negative: inside), over every sample.
    pub upper_crossing: [f64; DOF],
    /// The same for its lower limit.
    pub lower_crossing: [f64; DOF],
}

/// `leg`'s out-of-plane springs on another planar chain (a drawn leg).
fn same_springs(leg: &Leg3d, chain: &PlanarChain<4>) -> Option<Leg3d> {
    let springs = OUT_OF_PLANE.map(|k| (leg.stiffness[k], leg.damping[k]));
    Leg3d::from_planar(chain, Leg3d::cylinder_longitudinal(chain), springs)
}

/// Per coordinate the largest crossing of the upper and of the lower
/// limit by `angles` (rad; infinite for a failed replay).
fn crossings(angles: &[[f64; DOF]], limits: &Range3d) -> ([f64; DOF], [f64; DOF]) {
    let mut up = [f64::NEG_INFINITY; DOF];
    let mut lo = [f64::NEG_INFINITY; DOF];
    for q in angles {
        for k in 0..DOF {
            let (u, l) = (q[k] - limits.upper[k], limits.lower[k] - q[k]);
            up[k] = if u.is_nan() {
                f64::INFINITY
            } else {
                up[k].max(u)
            };
            lo[k] = if l.is_nan() {
                f64::INFINITY
            } else {
                lo[k].max(l)
            };
        }
    }
    (up, lo)
}

/// Replay the kick `x` of `nlp` (designed on `chain`'s leg) on
/// `u.samples` legs drawn around `chain`, and check every angle against
/// `limits` (rad) with `tolerance`.
pub fn monte_carlo(
    chain: &PlanarChain<4>,
    nlp: &Collocation3d,
    x: &[f64],
    limits: &Range3d,
    u: Uncertainty3d,
    tolerance: f64,
) -> MonteCarlo3d {
    let mut rng = ChaCha8Rng::seed_from_u64(u.seed);
    let drawn: Vec<PlanarChain<4>> = (0..u.samples)
        .map(|_| perturbed_chain(chain, u.relative, &mut rng))
        .collect();
    let failed = ([f64::INFINITY; DOF], [f64::INFINITY; DOF]);
    let results: Vec<([f64; DOF], [f64; DOF])> = drawn
        .par_iter()
        .map(|c| match same_springs(&nlp.problem.leg, c) {
            Some(leg) => crossings(&simulate_reduced(&leg, nlp, x, u.cycles, 10), limits),
            None => failed,
        })
        .collect();
    let worst_of = |r: &([f64; DOF], [f64; DOF])| {
        (0..DOF)
            .map(|k| (r.0[k].max(r.1[k]), k))
            .fold((f64::NEG_INFINITY, 0), |a, b| if b.0 > a.0 { b } else { a })
    };
    let worst = results
        .iter()
        .map(worst_of)
        .fold((f64::NEG_INFINITY, 0), |a, b| if b.0 > a.0 { b } else { a });
    let mut upper_crossing = [f64::NEG_INFINITY; DOF];
    let mut lower_crossing = [f64::NEG_INFINITY; DOF];
    for (up, lo) in &results {
        for k in 0..DOF {
            upper_crossing[k] = upper_crossing[k].max(up[k]);
            lower_crossing[k] = lower_crossing[k].max(lo[k]);
        }
    }
    MonteCarlo3d {
        uncertainty: u,
        worst_crossing: worst.0,
        worst_coordinate: Coordinate::ALL[worst.1].name(),
        unsafe_samples: results
            .iter()
            .filter(|r| worst_of(r).0.is_nan() || worst_of(r).0 > tolerance)
            .count(),
        upper_crossing,
        lower_crossing,
    }
}

/// Most back-off rounds of [`robust_design`].
pub const BACK_OFF_ROUNDS: usize = 4;

/// A robust design's result.
pub struct RobustDesign {
    /// The last round's NLP (its limits backed off).
    pub nlp: Collocation3d,
    /// Its solve.
    pub result: crate::sqp::SqpResult,
    /// Its Monte Carlo.
    pub monte_carlo: MonteCarlo3d,
    /// Rounds solved (1: the first design held).
    pub rounds: usize,
}

/// Solve `nlp` from `x0`, replay the kick on the drawn legs and, while a
/// leg crosses a limit, move that limit of the design in by the crossing
/// (plus the tolerance) and solve again from the last kick (from `x0` if
/// that does not converge), at most [`BACK_OFF_ROUNDS`] times; a round
/// that does not converge ends it.
pub fn robust_design(
    mut nlp: Collocation3d,
    x0: Vec<f64>,
    settings: &crate::sqp::SqpSettings,
    chain: &PlanarChain<4>,
    clinical: &Range3d,
    u: Uncertainty3d,
    tolerance: f64,
) -> RobustDesign {
    let mut result = crate::sqp::solve(&nlp, x0.clone(), settings);
    let mut mc = monte_carlo(chain, &nlp, &result.x, clinical, u, tolerance);
    let mut rounds = 1;
    while mc.unsafe_samples > 0
        && rounds <= BACK_OFF_ROUNDS
        && result.status == crate::sqp::SqpStatus::Converged
    {
        let mut p = nlp.problem.clone();
        for k in 0..DOF {
            let (up, lo) = (mc.upper_crossing[k], mc.lower_crossing[k]);
            if up > tolerance && up.is_finite() {
                p.angle.upper[k] -= up + tolerance;
            }
            if lo > tolerance && lo.is_finite() {
                p.angle.lower[k] += lo + tolerance;
            }
        }
        let next = Collocation3d::new(p);
        result = crate::sqp::solve(&next, result.x.clone(), settings);
        if result.status != crate::sqp::SqpStatus::Converged {
            // the last kick may be a poor start inside the new limits
            result = crate::sqp::solve(&next, x0.clone(), settings);
        }
        nlp = next;
        mc = monte_carlo(chain, &nlp, &result.x, clinical, u, tolerance);
        rounds += 1;
    }
    RobustDesign {
        nlp,
        result,
        monte_carlo: mc,
        rounds,
    }
}
