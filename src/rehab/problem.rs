//! The leg problems of a rehab run: per leg and schedule, the collocation
//! problem the design loop (`rehab::design`) solves, with the protocol's
//! limits less the margin and any robust back-off. The four-segment leg's
//! is an optimal-control problem (`ocp::ControlProblem`, transcribed as any
//! optimize problem); the amputated leg's, at its own segment count, a
//! collocation NLP with the same rows. And the problem file of one
//! schedule, written back so that it runs on its own.

use crate::clinic::protocol::ClinicalLimits;
use crate::clinic::Role;
use crate::model::{PlanarChain, TorqueConvention, NSEG};
use crate::ocp::{
    Bounds, ControlProblem, Cycle, Guess, Limits, ObjectiveWeights, Reference, SinusoidReference,
    Tracking, VerificationSettings,
};
use crate::spec::amputee::AmputeeSetup;
use crate::spec::ocp::{SolverSpec, VerificationSpec};
use crate::spec::problem::JointsSpec;
use crate::spec::rehab::{RehabPlan, RehabSetup, RehabSpec, Technique};
use crate::transcription::nlp::{BoundaryConditions, CollocationNlp, CycleTerms, PathLimits};
use crate::transcription::Layout;
use nalgebra::SVector;
use std::f64::consts::{FRAC_PI_2, PI};

/// Robust back-off per joint (floor, ceiling), clinical degrees.
pub type Backoff = [[f64; 2]; NSEG];

/// The two schedules designed for every leg.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScheduleKind {
    /// Torques restricted to equation (7), `b + A cos(omega t - tau)` per
    /// joint: what a person or a device can follow, and what the verdict covers.
    Prescribed,
    /// Free torques: the reference it is compared with.
    Reference,
}

impl ScheduleKind {
    /// Its label in summary.md and solution.json.
    pub fn label(self) -> &'static str {
        match self {
            ScheduleKind::Prescribed => crate::rehab::verdict::PRESCRIBED,
            ScheduleKind::Reference => crate::rehab::verdict::REFERENCE,
        }
    }
}

/// The relative amplitudes and phases of the travelling wave of the
/// absolute angles, `pi + A_i sin(omega t + phase_i)`, that seeds every leg's
/// solve (hip, knee, ankle, toes).
const SEED_WAVE: ([f64; NSEG], [f64; NSEG]) = ([0.1, 0.3, 0.35, 0.4], [FRAC_PI_2, 0.6, 0.0, -0.6]);

/// A taught kick's seed (hip and knee flexion, deg): the hip from neutral
/// through `HIP_ARC`, the knee from `KNEE_FLOOR` through `KNEE_ARC`, in
/// phase, each from its turning point at t = 0, so that the seed meets the
/// technique aims' rows (`rehab::aims`). Unsourced: a start, not a target.
const TAUGHT_SEED_DEG: (f64, f64, f64) = (30.0, 3.0, 10.0);

/// The travelling wave of the absolute angles that seeds a leg's solve:
/// [`SEED_WAVE`] for the free kick; for the taught kick its foot and toes
/// with [`TAUGHT_SEED_DEG`]'s thigh and shank (the pelvis along pi).
fn seed_wave(technique: Technique, omega: f64) -> SinusoidReference {
    let mut wave = SinusoidReference {
        offset: SVector::repeat(PI),
        amplitude: SVector::from(SEED_WAVE.0),
        omega,
        phase: SVector::from(SEED_WAVE.1),
    };
    if technique == Technique::Taught {
        let (hip_arc, knee_floor, knee_arc) = TAUGHT_SEED_DEG;
        let (h, k0, k) = (
            hip_arc.to_radians() / 2.0,
            knee_floor.to_radians(),
            knee_arc.to_radians() / 2.0,
        );
        // phi_0 = pi + h (1 - cos), phi_1 = phi_0 - (k0 + k (1 - cos))
        wave.offset[0] = PI + h;
        wave.amplitude[0] = h;
        wave.offset[1] = PI + h - k0 - k;
        wave.amplitude[1] = h - k;
        wave.phase[0] = -FRAC_PI_2;
        wave.phase[1] = -FRAC_PI_2;
    }
    wave
}

/// The collocation problem of one leg, with each limit's floor and
/// ceiling moved in by `backoff_deg[joint]` (clinical deg, robust
/// rounds) beyond the margin.
pub fn four_segment_ocp(
    spec: &RehabSpec,
    plan: &RehabPlan,
    role: Role,
    backoff_deg: &Backoff,
) -> ControlProblem {
    let s = spec;
    let range = match role {
        Role::Operated => plan.ranges[0],
        Role::Healthy => plan.ranges[1],
    };
    let shrunk = range.shrunk(backoff_deg);
    let b = shrunk
        .to_bounds(s.margin_deg)
        .unwrap_or_else(|_| range.to_bounds(s.margin_deg).expect("checked by plan"));
    let peak = SVector::<f64, NSEG>::from_fn(|i, _| s.intensity.peak_torque[i]);
    let w = 2.0 * PI * s.kick.frequency;
    // weight 0: the travelling wave only seeds the solver
    let wave = seed_wave(s.technique, w);
    let solver = SolverSpec {
        max_iterations: s.max_iterations,
        hessian: s.hessian,
        ..Default::default()
    };
    ControlProblem {
        torque_convention: TorqueConvention::Joint,
        duration: plan.period,
        intervals: s.intervals,
        transcription: s.transcription,
        // the phase: a hip turning point at t = 0
        initial_state: ([None; NSEG], [Some(0.0), None, None, None]),
        final_state: Default::default(),
        periodic: true,
        objective: ObjectiveWeights {
            effort: 1.0,
            tracking: Some(Tracking {
                weight: 0.0,
                joint_weights: SVector::repeat(1.0),
                reference: Reference::Sinusoid(wave),
            }),
            thrust: 0.0,
            power: 0.0,
        },
        limits: Limits {
            relative: b,
            torque: Bounds {
                lower: -peak,
                upper: peak,
            },
            ..Default::default()
        },
        cycle: Cycle {
            min_mean_thrust: Some(s.target_thrust / 2.0),
            max_mean_power: s.intensity.max_mean_power,
        },
        harmonic_torques: None,
        angle_rows: technique_rows(s, plan, role, &shrunk),
        initial_guess: Guess::Reference,
        solver: solver.settings(),
        verification: VerificationSettings {
            tolerance: VerificationSpec::default().tolerance,
        },
    }
}

/// The technique aims' rows of a four-segment leg (`rehab::aims`), none
/// when the problem asks for the free kick.
fn technique_rows(
    spec: &RehabSpec,
    plan: &RehabPlan,
    role: Role,
    range: &ClinicalLimits,
) -> Vec<crate::ocp::AngleRow> {
    if spec.technique == Technique::Free {
        return Vec::new();
    }
    let goal = role == Role::Operated && plan.stage.knee_extension_goal;
    let aims = crate::clinic::technique::aims();
    super::aims::aim_rows(&aims, range, spec.margin_deg, spec.intervals, goal)
}

/// The amputated leg's fixed data at its segment count `N` (`D = 2 N + 3`,
/// its replay's state).
pub struct AmputatedLeg<'a, const N: usize, const D: usize> {
    /// The checked problem.
    pub setup: &'a AmputeeSetup,
    /// The leg in the kick's posture.
    pub chain: PlanarChain<N>,
    /// Its clinical limits (none on prosthetic joints).
    pub limits: ClinicalLimits,
    /// Per joint, what sets its limits.
    pub sources: Vec<String>,
    /// Per joint, its clinical motion ("residual knee flexion", ...).
    pub motions: Vec<String>,
}

impl<'a, const N: usize, const D: usize> AmputatedLeg<'a, N, D> {
    /// The amputated leg of `setup`, which has `N` segments.
    pub fn new(setup: &'a AmputeeSetup) -> Self {
        let (limits, sources) = setup.operated_limits();
        Self {
            setup,
            chain: setup.chain::<N>(),
            limits,
            sources,
            motions: (0..N).map(|i| setup.motion(i)).collect(),
        }
    }

    /// Relative-angle bounds of the clinical limits, less the margin and
    /// `backoff` (none: without margin).
    pub fn bounds(&self, margin: Option<(f64, &Backoff)>) -> Bounds<N> {
        let b = match margin {
            Some((m, back)) => self
                .limits
                .shrunk(back)
                .to_bounds(m)
                .unwrap_or_else(|_| self.limits.to_bounds(m).expect("checked by plan")),
            None => self.limits.to_bounds(0.0).expect("non-empty ranges"),
        };
        Bounds {
            lower: SVector::from_fn(|i, _| b.lower[i]),
            upper: SVector::from_fn(|i, _| b.upper[i]),
        }
    }

    /// Torque caps: the section's on anatomical joints, 0 on prosthetic ones.
    fn caps(&self) -> SVector<f64, N> {
        SVector::from_column_slice(&self.setup.caps())
    }

    /// Kick angular frequency (rad/s).
    pub fn omega(&self) -> f64 {
        2.0 * PI / self.setup.rehab.plan.period
    }

    /// The collocation NLP of one round (the same rows as
    /// [`four_segment_ocp`]: a hip turning point at t = 0, periodic, mean
    /// thrust per leg at least half the target, minimum effort).
    pub fn nlp(&self, kind: ScheduleKind, backoff: &Backoff) -> CollocationNlp<N> {
        let s = &self.setup.rehab.spec;
        let caps = self.caps();
        let free = Bounds::<N>::free();
        let limits = PathLimits {
            relative: self.bounds(Some((s.margin_deg, backoff))),
            absolute: free,
            rate: free,
            torque: Bounds {
                lower: -caps,
                upper: caps,
            },
            at_interior_points: true,
            angle_rows: Vec::new(),
        };
        let bc = BoundaryConditions {
            initial: vec![(Layout::<N>::W, 0, 0.0)],
            last: vec![],
            periodic: true,
        };
        let scheme = crate::transcription::scheme(s.transcription);
        let nlp = CollocationNlp::new(
            self.chain.clone(),
            TorqueConvention::Joint,
            scheme.as_ref(),
            self.setup.rehab.plan.period,
            s.intervals,
            (1.0, 0.0, SVector::repeat(1.0)),
            None,
            limits,
            &bc,
        )
        .with_cycle(CycleTerms {
            min_mean_thrust: Some(s.target_thrust / 2.0),
            max_mean_power: s.intensity.max_mean_power,
            ..Default::default()
        });
        match kind {
            ScheduleKind::Prescribed => {
                let active: [bool; N] = std::array::from_fn(|i| caps[i] != 0.0);
                nlp.with_harmonic_torques(self.omega(), active)
            }
            ScheduleKind::Reference => nlp,
        }
    }

    /// The start: [`four_segment_ocp`]'s travelling wave of the absolute
    /// angles, with its rates and accelerations.
    pub fn guess(&self, nlp: &CollocationNlp<N>) -> Vec<f64> {
        let (amp, phase) = SEED_WAVE;
        let w = self.omega();
        let var = Layout::<N>::var;
        let mut x = vec![0.0; crate::sqp::nlp::Nlp::num_vars(nlp)];
        for (p, &t) in nlp.times.iter().enumerate() {
            for i in 0..N {
                let (sn, cs) = (w * t + phase[i]).sin_cos();
                x[var(p, Layout::<N>::PHI, i)] = PI + amp[i] * sn;
                x[var(p, Layout::<N>::W, i)] = amp[i] * w * cs;
                x[var(p, Layout::<N>::ACC, i)] = -amp[i] * w * w * sn;
            }
        }
        x
    }
}

/// The problem file of one schedule of one four-segment leg, runnable on
/// its own: named `<name>_<tag>` so that its results go to their own
/// folder, with the rehab run's posture, springs (anatomical rest) and water.
pub fn leg_problem(
    problem: &crate::spec::problem::Problem,
    setup: &RehabSetup,
    ocp: &ControlProblem,
    tag: &str,
) -> crate::spec::problem::Problem {
    let mut p = problem.clone();
    p.name = format!("{}_{tag}", problem.name);
    p.description = Some(format!(
        "{} of the rehab problem `{}`, written back by its run",
        tag.replace('_', " "),
        problem.name
    ));
    p.rehab = None;
    p.posture = Some(setup.plan.posture);
    let j = setup.chain.joints;
    p.joints = Some(JointsSpec {
        stiffness: Some(j.stiffness.iter().copied().collect()),
        damping: Some(j.damping.iter().copied().collect()),
        rest: Some(j.rest.iter().copied().collect()),
    });
    p.optimize = crate::spec::ocp::OcpSpec::from_problem(ocp);
    p
}
