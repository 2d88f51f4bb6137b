//! From a problem's `optimize` section to a transcribed NLP and its initial guess.

use super::spec::{GuessSpec, OcpSpec, ReferenceSpec};
use crate::io::error::InputError;
use crate::io::problem::{per_joint, resolve, vector, NSEG};
use crate::io::results::read_csv;
use crate::model::PlanarChain;
use crate::sqp::nlp::HessianModel;
use crate::sqp::SqpSettings;
use crate::transcription::nlp::{
    BoundaryConditions, CollocationNlp, CycleTerms, PathLimits, Reference,
};
use crate::transcription::{scheme, var, Scheme, ACC, PHI, TAU, W};
use nalgebra::SVector;
use std::path::Path;

/// `offset + amplitude sin(omega t + phase)`.
pub struct SinusoidReference {
    /// Offsets.
    pub offset: SVector<f64, NSEG>,
    /// Amplitudes.
    pub amplitude: SVector<f64, NSEG>,
    /// Angular frequency.
    pub omega: f64,
    /// Phases.
    pub phase: SVector<f64, NSEG>,
}

impl Reference for SinusoidReference {
    fn eval(&self, t: f64) -> (SVector<f64, NSEG>, SVector<f64, NSEG>) {
        let r = SVector::from_fn(|i, _| {
            self.offset[i] + self.amplitude[i] * (self.omega * t + self.phase[i]).sin()
        });
        let dr = SVector::from_fn(|i, _| {
            self.amplitude[i] * self.omega * (self.omega * t + self.phase[i]).cos()
        });
        (r, dr)
    }
}

/// A tabulated reference, linearly interpolated (rate from the slopes).
pub struct TableReference {
    /// Times.
    pub t: Vec<f64>,
    /// Angles per time.
    pub phi: Vec<SVector<f64, NSEG>>,
}

impl Reference for TableReference {
    fn eval(&self, t: f64) -> (SVector<f64, NSEG>, SVector<f64, NSEG>) {
        let n = self.t.len();
        if n == 1 {
            return (self.phi[0], SVector::zeros());
        }
        let k = self.t.partition_point(|&x| x <= t).clamp(1, n - 1) - 1;
        let h = self.t[k + 1] - self.t[k];
        let s = ((t - self.t[k]) / h).clamp(0.0, 1.0);
        let slope = (self.phi[k + 1] - self.phi[k]) / h;
        (self.phi[k] * (1.0 - s) + self.phi[k + 1] * s, slope)
    }
}

/// The reference of the tracking term, if any.
pub fn reference(spec: &OcpSpec, file: &Path) -> Result<Option<Box<dyn Reference>>, InputError> {
    let Some(tr) = &spec.objective.tracking else {
        return Ok(None);
    };
    let f = "optimize.objective.tracking.reference";
    Ok(Some(match &tr.reference {
        ReferenceSpec::Sinusoid {
            offset,
            amplitude,
            omega,
            phase,
        } => Box::new(SinusoidReference {
            offset: per_joint(file, &format!("{f}.sinusoid.offset"), offset)?,
            amplitude: per_joint(file, &format!("{f}.sinusoid.amplitude"), amplitude)?,
            omega: *omega,
            phase: per_joint(file, &format!("{f}.sinusoid.phase"), phase)?,
        }),
        ReferenceSpec::Table(p) => {
            let full = resolve(file, p);
            let text = std::fs::read_to_string(&full).map_err(|e| {
                InputError::new(
                    file,
                    format!("{f}.table"),
                    format!("cannot read data file {} ({e})", full.display()),
                    "fix the path (relative to the problem file)",
                )
            })?;
            let tab = read_csv(&full, &text)?;
            if tab.header.len() != NSEG + 1 || tab.header[0] != "time" || tab.rows.len() < 2 {
                return Err(InputError::new(
                    &full,
                    "header",
                    "a reference table needs `time,phi1,phi2,phi3,phi4` and at least 2 rows",
                    "fix the table",
                ));
            }
            let mut t = Vec::new();
            let mut phi = Vec::new();
            for (r, row) in tab.rows.iter().enumerate() {
                if t.last().is_some_and(|&p: &f64| row[0] <= p) {
                    return Err(InputError::new(
                        &full,
                        format!("time (row {})", r + 1),
                        "does not increase",
                        "sort the rows by time",
                    ));
                }
                t.push(row[0]);
                phi.push(SVector::from_fn(|i, _| row[i + 1]));
            }
            Box::new(TableReference { t, phi })
        }
    }))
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

/// Transcribe the problem's `optimize` section for `chain`.
pub fn transcribe(
    spec: &OcpSpec,
    file: &Path,
    chain: PlanarChain<NSEG>,
) -> Result<Transcribed, InputError> {
    spec.validate(file, &chain)?;
    let sch = scheme(spec.transcription);
    let [relative, absolute, rate, torque] = spec.all_bounds(file)?;
    let limits = PathLimits {
        relative,
        absolute,
        rate,
        torque,
        at_interior_points: true,
    };
    let (b0, b1) = spec.boundaries(file)?;
    let mut bc = BoundaryConditions {
        periodic: spec.periodic,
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
    let reference = reference(spec, file)?;
    let (wt, jw) = match &spec.objective.tracking {
        Some(t) => (
            t.weight,
            match &t.joint_weights {
                Some(w) => vector(file, "optimize.objective.tracking.joint_weights", w)?,
                None => SVector::repeat(1.0),
            },
        ),
        None => (0.0, SVector::repeat(1.0)),
    };
    let nlp = CollocationNlp::new(
        chain,
        spec.torque_convention,
        sch.as_ref(),
        spec.duration,
        spec.intervals,
        (spec.objective.effort, wt, jw),
        reference.as_deref(),
        limits,
        &bc,
    )
    .with_cycle({
        let c = spec.cycle.clone().unwrap_or_default();
        CycleTerms {
            thrust_weight: spec.objective.thrust,
            power_weight: spec.objective.power,
            min_mean_thrust: c.min_mean_thrust,
            max_mean_power: c.max_mean_power,
        }
    });
    let nlp = match spec.harmonic_torques {
        Some(w) => {
            // joints whose torque is not held at zero by its bounds
            let active: [bool; NSEG] =
                std::array::from_fn(|i| !(torque.lower[i] == 0.0 && torque.upper[i] == 0.0));
            nlp.with_harmonic_torques(w, active)
        }
        None => nlp,
    };
    let x0 = initial_guess(spec, file, &nlp, &b0, &b1, reference.as_deref())?;
    let settings = SqpSettings {
        max_iterations: spec.solver.max_iterations,
        tol_primal: spec.solver.tol_primal,
        tol_dual: spec.solver.tol_dual,
        hessian: match spec.solver.hessian {
            super::spec::HessianKind::ExactClipped => HessianModel::ExactConvexified,
            super::spec::HessianKind::Exact => HessianModel::Exact,
            super::spec::HessianKind::GaussNewton => HessianModel::GaussNewton,
        },
        ..Default::default()
    };
    Ok(Transcribed {
        nlp,
        x0,
        scheme: sch,
        settings,
        limits,
        bc,
    })
}

fn initial_guess(
    spec: &OcpSpec,
    file: &Path,
    nlp: &CollocationNlp,
    b0: &super::spec::Boundary,
    b1: &super::spec::Boundary,
    reference: Option<&dyn Reference>,
) -> Result<Vec<f64>, InputError> {
    let np = nlp.num_points();
    let mut x = vec![0.0; np * crate::transcription::NV];
    let t_end = spec.duration;
    match &spec.initial_guess {
        GuessSpec::Linear => {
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
        GuessSpec::Reference => {
            let r = reference.expect("validated: reference guess needs tracking");
            for p in 0..np {
                let (phi, dphi) = r.eval(nlp.times[p]);
                for i in 0..NSEG {
                    x[var(p, PHI, i)] = phi[i];
                    x[var(p, W, i)] = dphi[i];
                }
            }
        }
        GuessSpec::Solution(path) => {
            let full = resolve(file, path);
            let sol = crate::io::solution::read_solution(&full, file)?;
            for p in 0..np {
                let (phi, dphi, tau) = sol.interpolate(nlp.times[p]);
                for i in 0..NSEG {
                    x[var(p, PHI, i)] = phi[i];
                    x[var(p, W, i)] = dphi[i];
                    x[var(p, TAU, i)] = tau[i];
                }
            }
            // accelerations from the rates' slopes
            for p in 0..np {
                let (q0, q1) = (p.saturating_sub(1), (p + 1).min(np - 1));
                let dt = nlp.times[q1] - nlp.times[q0];
                for i in 0..NSEG {
                    x[var(p, ACC, i)] = (x[var(q1, W, i)] - x[var(q0, W, i)]) / dt;
                }
            }
        }
    }
    Ok(x)
}
