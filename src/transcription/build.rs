//! From a typed optimal-control problem ([`crate::ocp::ControlProblem`]) to a
//! transcribed NLP and its initial guess.

use super::nlp::{BoundaryConditions, CollocationNlp, CycleTerms, PathLimits, Reference};
use super::{scheme, var, Scheme, ACC, PHI, TAU, W};
use crate::model::{PlanarChain, NSEG};
use crate::ocp::{Boundary, ControlProblem, Guess};
use crate::sqp::SqpSettings;
use nalgebra::SVector;

impl Reference for crate::ocp::Reference {
    fn eval(&self, t: f64) -> (SVector<f64, NSEG>, SVector<f64, NSEG>) {
        crate::ocp::Reference::eval(self, t)
    }
}

/// Everything needed to solve and report an optimize problem.
pub struct Transcribed {
    /// The NLP.
    pub nlp: CollocationNlp,
    /// Initial guess.
    pub x0: Vec<f64>,
    /// The scheme.
    pub scheme: Box<dyn Scheme + Send + Sync>,
    /// SQP settings.
    pub settings: SqpSettings,
    /// Limits (for verification).
    pub limits: PathLimits,
    /// Boundary conditions.
    pub bc: BoundaryConditions,
}

/// Transcribe `problem` for `chain`.
pub fn transcribe(problem: &ControlProblem, chain: PlanarChain<NSEG>) -> Transcribed {
    let sch = scheme(problem.transcription);
    let l = problem.limits;
    let limits = PathLimits {
        relative: l.relative,
        absolute: l.absolute,
        rate: l.rate,
        torque: l.torque,
        at_interior_points: true,
        angle_rows: problem.angle_rows.clone(),
    };
    let bc = boundary_conditions(problem);
    let reference = problem.objective.tracking.as_ref().map(|t| &t.reference);
    let (wt, jw) = match &problem.objective.tracking {
        Some(t) => (t.weight, t.joint_weights),
        None => (0.0, SVector::repeat(1.0)),
    };
    let nlp = CollocationNlp::new(
        chain,
        problem.torque_convention,
        sch.as_ref(),
        problem.duration,
        problem.intervals,
        (problem.objective.effort, wt, jw),
        reference.map(|r| r as &dyn Reference),
        limits.clone(),
        &bc,
    )
    .with_cycle(CycleTerms {
        thrust_weight: problem.objective.thrust,
        power_weight: problem.objective.power,
        min_mean_thrust: problem.cycle.min_mean_thrust,
        max_mean_power: problem.cycle.max_mean_power,
    });
    let nlp = match problem.harmonic_torques {
        Some(w) => {
            // joints whose torque is not held at zero by its bounds
            let torque = l.torque;
            let active: [bool; NSEG] =
                std::array::from_fn(|i| !(torque.lower[i] == 0.0 && torque.upper[i] == 0.0));
            nlp.with_harmonic_torques(w, active)
        }
        None => nlp,
    };
    let x0 = initial_guess(problem, &nlp, reference);
    Transcribed {
        nlp,
        x0,
        scheme: sch,
        settings: problem.solver,
        limits,
        bc,
    }
}

/// The fixed boundary entries and periodicity of `problem`.
fn boundary_conditions(problem: &ControlProblem) -> BoundaryConditions {
    let (b0, b1) = (&problem.initial_state, &problem.final_state);
    let mut bc = BoundaryConditions {
        periodic: problem.periodic,
        ..Default::default()
    };
    for i in 0..NSEG {
        if let Some(v) = b0.0[i] {
            bc.initial.push((PHI, i, v));
        }
        if let Some(v) = b0.1[i] {
            bc.initial.push((W, i, v));
        }
        if let Some(v) = b1.0[i] {
            bc.last.push((PHI, i, v));
        }
        if let Some(v) = b1.1[i] {
            bc.last.push((W, i, v));
        }
    }
    bc
}

fn initial_guess(
    problem: &ControlProblem,
    nlp: &CollocationNlp,
    reference: Option<&crate::ocp::Reference>,
) -> Vec<f64> {
    let (b0, b1): (&Boundary, &Boundary) = (&problem.initial_state, &problem.final_state);
    let np = nlp.num_points();
    let mut x = vec![0.0; np * super::NV];
    let t_end = problem.duration;
    match &problem.initial_guess {
        Guess::Linear => {
            // each entry: from its initial value to its final value; a free
            // end takes the other end's value (or hanging / rest if both free)
            let hang = nlp.chain.pelvis_angle;
            for p in 0..np {
                let s = nlp.times[p] / t_end;
                for i in 0..NSEG {
                    for (off, b_start, b_end, dflt) in
                        [(PHI, b0.0[i], b1.0[i], hang), (W, b0.1[i], b1.1[i], 0.0)]
                    {
                        let a = b_start.or(b_end).unwrap_or(dflt);
                        let b = b_end.or(b_start).unwrap_or(dflt);
                        x[var(p, off, i)] = a + (b - a) * s;
                    }
                }
            }
        }
        Guess::Reference => {
            let r = reference.expect("validated: reference guess needs tracking");
            for p in 0..np {
                let (phi, dphi) = r.eval(nlp.times[p]);
                for i in 0..NSEG {
                    x[var(p, PHI, i)] = phi[i];
                    x[var(p, W, i)] = dphi[i];
                }
            }
        }
        Guess::Solution(sol) => {
            for p in 0..np {
                let (phi, dphi, tau) = sol.interpolate(nlp.times[p]);
                for i in 0..NSEG {
                    x[var(p, PHI, i)] = phi[i];
                    x[var(p, W, i)] = dphi[i];
                    x[var(p, TAU, i)] = tau[i];
                }
            }
            // the file's accelerations, else the rates' slopes
            let mut given = true;
            for p in 0..np {
                match sol.acceleration(nlp.times[p]) {
                    Some(a) => (0..NSEG).for_each(|i| x[var(p, ACC, i)] = a[i]),
                    None => given = false,
                }
            }
            for p in (0..np).filter(|_| !given) {
                let (q0, q1) = (p.saturating_sub(1), (p + 1).min(np - 1));
                let dt = nlp.times[q1] - nlp.times[q0];
                for i in 0..NSEG {
                    x[var(p, ACC, i)] = (x[var(q1, W, i)] - x[var(q0, W, i)]) / dt;
                }
            }
        }
    }
    x
}
