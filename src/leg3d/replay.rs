//! A 3D kick replayed in the SE(3) model of [`crate::full3d`]: the same
//! segments as free rigid bodies, joined by stiff flexible joints of the
//! leg's kinds (a ball hip, hinge knee, universal ankle, hinge toes), driven
//! open loop by the collocated torques. An independent check of the
//! reduced-coordinate dynamics and of the collocation's accuracy.

use super::model::{Coordinate, Leg3d, DOF, SEGMENTS};
use super::nlp::{Collocation3d, TAU};
use crate::full3d::build::{couplings_from_frequency, Segment3d};
use crate::full3d::{simulate, stable_step, BodyState, Joint, JointKind, Model3d, Parent};
use crate::integrate::{rk4_step, Ode};
use crate::torque::TableTorque;
use crate::transcription::scheme;
use nalgebra::{Matrix3, Rotation3, SVector, UnitQuaternion, Vector3};

/// Each coordinate's sign in the SE(3) model's joint angles (its Euler
/// angles about `+z`, `+y`, `+x`): the leg's axis signs.
pub fn se3_signs() -> [f64; DOF] {
    Coordinate::ALL.map(|c| c.axis().1)
}

/// The joint kind at each segment's proximal joint.
fn kind(segment: usize) -> JointKind {
    match segment {
        0 => JointKind::Ball,
        2 => JointKind::Universal,
        _ => JointKind::Hinge,
    }
}

/// `leg` as SE(3) bodies with joints stiff: couplings of natural frequency
/// `frequency` (Hz) and damping ratio `zeta`
/// ([`couplings_from_frequency`]), the leg's springs on every coordinate.
pub fn se3_model(leg: &Leg3d, frequency: f64, zeta: f64) -> Model3d {
    let segs: [Segment3d; SEGMENTS] = std::array::from_fn(|i| {
        let b = &leg.bodies[i];
        Segment3d {
            length: b.length,
            mass: b.mass,
            com: b.com,
            inertia: b.inertia,
        }
    });
    // each joint's first coordinate and the rest
    let first = |i: usize| {
        (0..DOF)
            .find(|&k| Coordinate::ALL[k].segment() == i)
            .unwrap()
    };
    let hinge_k: [f64; SEGMENTS] = std::array::from_fn(|i| leg.stiffness[first(i)]);
    let hinge_c: [f64; SEGMENTS] = std::array::from_fn(|i| leg.damping[first(i)]);
    let couplings = couplings_from_frequency(&segs, frequency, zeta, &hinge_k, &hinge_c);
    let (s, c) = leg.pelvis_angle.sin_cos();
    let axes = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
    let joints = (0..SEGMENTS)
        .map(|i| {
            let f = first(i);
            let extra = std::array::from_fn(|e| {
                let k = f + 1 + e;
                let own = k < DOF && Coordinate::ALL[k].segment() == i;
                if own {
                    (leg.stiffness[k], leg.damping[k])
                } else {
                    (0.0, 0.0)
                }
            });
            let mut coupling = couplings[i];
            coupling.hinge_rest = leg.rest[f];
            Joint {
                parent: match i {
                    0 => Parent::Pelvis {
                        hip: Vector3::zeros(),
                        axes,
                    },
                    _ => Parent::Segment(i - 1),
                },
                child: i,
                parent_offset: match i {
                    0 => Vector3::zeros(),
                    _ => leg.bodies[i - 1].distal(),
                },
                child_offset: leg.bodies[i].proximal(),
                coupling,
                kind: kind(i),
                extra_springs: extra,
            }
        })
        .collect();
    Model3d {
        bodies: leg.bodies.to_vec(),
        water: leg.water.to_vec(),
        joints,
        gravity: leg.gravity,
        pelvis_angle: leg.pelvis_angle,
        pelvis_roll: None,
    }
}

/// The SE(3) state of the leg at `(q, q')`, every joint closed.
pub fn se3_state(leg: &Leg3d, q: &[f64; DOF], v: &[f64; DOF]) -> Vec<BodyState> {
    leg.segment_states(q, v)
        .iter()
        .map(|s| {
            let r = Matrix3::from_fn(|i, j| s.rotation[i][j]);
            let rot = Rotation3::from_matrix_unchecked(r);
            BodyState {
                x: Vector3::from(s.com),
                q: UnitQuaternion::from_rotation_matrix(&rot).into_inner(),
                v: Vector3::from(s.v_body),
                w: Vector3::from(s.w_body),
            }
        })
        .collect()
}

/// What a replay found.
#[derive(Debug, Clone, PartialEq)]
pub struct Replay {
    /// Largest difference of a joint angle from the collocated one at the
    /// collocation points (rad), and its coordinate.
    pub max_angle_error: (f64, usize),
    /// RK4 steps taken.
    pub steps: u64,
}

/// Replay the collocated kick `x` of `nlp` in the SE(3) model with joints
/// of coupling frequency `frequency` (Hz, damping ratio 0.7): from the
/// first point's state, under the collocated torques (interpolated as the
/// scheme assumes), compared at every collocation point.
pub fn replay(nlp: &Collocation3d, x: &[f64], frequency: f64) -> Replay {
    let leg = &nlp.problem.leg;
    let model = se3_model(leg, frequency, 0.7);
    let signs = se3_signs();
    let table = torque_table(nlp, x, &signs);
    let s0 = nlp.joint_state(&nlp.state(x, 0));
    let (q0, v0): ([f64; DOF], [f64; DOF]) = (
        std::array::from_fn(|k| s0[k]),
        std::array::from_fn(|k| s0[DOF + k]),
    );
    let torque = |t: f64, tau: &mut [f64]| tau.copy_from_slice(table.at(t).as_slice());
    let h = stable_step(&model);
    let tr = simulate(&model, torque, se3_state(leg, &q0, &v0), &nlp.times, h);
    let angles = tr.states.iter().enumerate().map(|(p, states)| {
        let coords = model.coordinates(tr.t[p], states);
        std::array::from_fn(|k| signs[k] * coords[k].0)
    });
    let mut worst = largest_error(nlp, x, angles);
    if tr.states.len() < nlp.num_points() {
        worst = (f64::INFINITY, 0);
    }
    Replay {
        max_angle_error: worst,
        steps: tr.steps,
    }
}

/// The collocated torques of `x` times `signs`, interpolated as the scheme
/// assumes.
fn torque_table(nlp: &Collocation3d, x: &[f64], signs: &[f64; DOF]) -> TableTorque<DOF> {
    TableTorque {
        times: nlp.times.clone(),
        values: (0..nlp.num_points())
            .map(|p| SVector::from_fn(|k, _| signs[k] * x[super::nlp::var(p, TAU, k)]))
            .collect(),
        interpolation: scheme(nlp.problem.scheme).interpolation(),
    }
}

/// The largest difference of `angles` (one row per collocation point, from
/// the first) from the collocated joint angles of `x`, and its coordinate;
/// a NaN (a failed replay) counts as the worst.
fn largest_error(
    nlp: &Collocation3d,
    x: &[f64],
    angles: impl Iterator<Item = [f64; DOF]>,
) -> (f64, usize) {
    let mut worst = (0.0, 0);
    for (p, q) in angles.enumerate() {
        let want = nlp.joint_angles(x, p);
        for k in 0..DOF {
            let e = (q[k] - want[k]).abs();
            if e.is_nan() || e > worst.0 {
                worst = (e, k);
            }
        }
    }
    worst
}

/// Replay the collocated kick `x` of `nlp` in the reduced model itself (RK4
/// on its forward dynamics, `steps_per_interval` steps between points):
/// the collocation's own accuracy, against which [`replay`] measures the
/// SE(3) model's.
pub fn replay_reduced(nlp: &Collocation3d, x: &[f64], steps_per_interval: usize) -> Replay {
    let angles = simulate_reduced(&nlp.problem.leg, nlp, x, 1, steps_per_interval);
    Replay {
        max_angle_error: largest_error(nlp, x, angles.into_iter()),
        steps: (steps_per_interval * (nlp.num_points() - 1)) as u64,
    }
}

/// The 3D leg's motion under muscle torques as a first-order ODE in
/// `(q, q')`.
pub struct LegOde<'a> {
    /// The leg.
    pub leg: &'a Leg3d,
    /// The muscle torques at a time.
    pub torque: &'a dyn Fn(f64) -> [f64; DOF],
}

impl Ode<{ 2 * DOF }> for LegOde<'_> {
    fn rhs(&self, t: f64, x: &SVector<f64, { 2 * DOF }>) -> SVector<f64, { 2 * DOF }> {
        let q = std::array::from_fn(|k| x[k]);
        let v = std::array::from_fn(|k| x[DOF + k]);
        let tau = (self.torque)(t);
        let a = self
            .leg
            .accelerations(&q, &v, &tau)
            .unwrap_or([f64::NAN; DOF]);
        SVector::from_fn(|i, _| if i < DOF { v[i] } else { a[i - DOF] })
    }
}

/// The joint angles of `leg` at every collocation point of `cycles`
/// repetitions of the periodic kick `x` of `nlp` (its torques repeated,
/// from its first point's state), by RK4 with `steps_per_interval` steps
/// between points; NaN after a failure (a singular mass matrix).
pub fn simulate_reduced(
    leg: &Leg3d,
    nlp: &Collocation3d,
    x: &[f64],
    cycles: usize,
    steps_per_interval: usize,
) -> Vec<[f64; DOF]> {
    let table = torque_table(nlp, x, &[1.0; DOF]);
    let torque = |t: f64| table.at(t).into();
    let ode = LegOde {
        leg,
        torque: &torque,
    };
    let s0 = nlp.joint_state(&nlp.state(x, 0));
    let mut state = SVector::<f64, { 2 * DOF }>::from_fn(|i, _| s0[i]);
    let angles = |s: &SVector<f64, { 2 * DOF }>| std::array::from_fn(|k| s[k]);
    let mut out = vec![angles(&state)];
    for _ in 0..cycles {
        for p in 1..nlp.num_points() {
            // the table's own time within the cycle
            let (t0, t1) = (nlp.times[p - 1], nlp.times[p]);
            let h = (t1 - t0) / steps_per_interval as f64;
            for s in 0..steps_per_interval {
                state = rk4_step(&ode, t0 + s as f64 * h, &state, h);
            }
            out.push(angles(&state));
        }
    }
    out
}
