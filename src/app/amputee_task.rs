//! `optimize` with a `rehab.amputee` section: the amputated leg (1-4
//! segments, `spec::amputee`) and the intact one. The intact leg runs the
//! four-segment rehab path unchanged (`rehab_task::solve_leg_with`); the
//! amputated leg runs the same steps at its own segment count `N`: the
//! collocation NLP (`CollocationNlp<N>`) solved by the SQP for the
//! prescribed equation-(7) schedule and the free optimum, robust back-off
//! rounds, the nominal replay and the Monte Carlo (`robust::*_n`). Each
//! joint is named (hip, knee, or the prosthetic joint); prosthetic joints
//! are passive. Both legs' reports go into one verdict, and summary.md
//! reports each leg's share of the thrust and of the power.

use super::rehab_report::cosine_of;
use super::rehab_task::{
    leg_problem, robust_round, shares_md, solve_leg_with, summary_md, Effort, Kind, Progress,
    RehabReport,
};
use super::solution::write_outputs;
use super::{write_err, AppError};
use crate::io::results::write_json;
use crate::model::PlanarChain;
use crate::ocp::Bounds;
use crate::rehab::cosine::fit_mean_and_first_harmonic;
use crate::rehab::protocol::ClinicalLimits;
use crate::rehab::robust::{monte_carlo_n, repeat_table, replay_n, MonteCarlo};
use crate::rehab::verdict::{
    joint_checks_named, role_name, CosineLaw, LegReport, ScheduleReport, PRESCRIBED, REFERENCE,
};
use crate::report::{CosineLeg, LegReplay};
use crate::spec::amputee::AmputeeSetup;
use crate::spec::ocp::{SolverSpec, VerificationSpec};
use crate::spec::problem::Problem;
use crate::spec::rehab::{Backoff, Role};
use crate::sqp::nlp::Nlp;
use crate::sqp::{SqpResult, SqpStatus};
use crate::torque::{TableTorque, TorqueLaw};
use crate::transcription::nlp::{BoundaryConditions, CollocationNlp, CycleTerms, PathLimits};
use crate::transcription::Layout;
use nalgebra::SVector;
use serde::Serialize;
use std::f64::consts::{FRAC_PI_2, PI};
use std::path::Path;
use std::process::ExitCode;
use std::sync::Arc;

/// One designed schedule of the amputated leg.
struct Schedule<const N: usize> {
    report: ScheduleReport,
    nlp: CollocationNlp<N>,
    x: Vec<f64>,
}

/// The amputated leg's fixed data at segment count `N`.
struct Short<'a, const N: usize> {
    a: &'a AmputeeSetup,
    chain: PlanarChain<N>,
    limits: ClinicalLimits,
    sources: Vec<String>,
    motions: Vec<String>,
}

impl<const N: usize> Short<'_, N> {
    /// Relative-angle bounds of the clinical limits, less the margin and
    /// `backoff` (none: without margin).
    fn bounds(&self, margin: Option<(f64, &Backoff)>) -> Bounds<N> {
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
        SVector::from_column_slice(&self.a.caps())
    }

    /// The collocation NLP of one round (the same rows as `leg_ocp`: a hip
    /// turning point at t = 0, periodic, mean thrust per leg at least half
    /// the target, minimum effort).
    fn nlp(&self, kind: Kind, backoff: &Backoff) -> CollocationNlp<N> {
        let s = &self.a.rehab.spec;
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
        };
        let bc = BoundaryConditions {
            initial: vec![(Layout::<N>::W, 0, 0.0)],
            last: vec![],
            periodic: true,
        };
        let scheme = crate::transcription::scheme(s.transcription);
        let nlp = CollocationNlp::new(
            self.chain.clone(),
            crate::model::TorqueConvention::Joint,
            scheme.as_ref(),
            self.a.rehab.plan.period,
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
            Kind::Cosine => {
                let active: [bool; N] = std::array::from_fn(|i| caps[i] != 0.0);
                nlp.with_harmonic_torques(self.omega(), active)
            }
            Kind::Free => nlp,
        }
    }

    fn omega(&self) -> f64 {
        2.0 * PI / self.a.rehab.plan.period
    }

    /// The start: `leg_ocp`'s travelling wave of the absolute angles,
    /// `pi + A_i sin(omega t + phase_i)`, with its rates and accelerations.
    fn guess(&self, nlp: &CollocationNlp<N>) -> Vec<f64> {
        let (amp, phase) = ([0.1, 0.3, 0.35, 0.4], [FRAC_PI_2, 0.6, 0.0, -0.6]);
        let w = self.omega();
        let var = Layout::<N>::var;
        let mut x = vec![0.0; nlp.num_vars()];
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

/// The mesh torques as a table, interpolated like the scheme.
fn table<const N: usize>(
    nlp: &CollocationNlp<N>,
    spec_scheme: crate::ocp::Scheme,
    x: &[f64],
) -> TableTorque<N> {
    TableTorque {
        times: nlp.times.clone(),
        values: (0..nlp.num_points())
            .map(|p| SVector::from_fn(|i, _| x[Layout::<N>::var(p, Layout::<N>::TAU, i)]))
            .collect(),
        interpolation: crate::transcription::scheme(spec_scheme).interpolation(),
    }
}

/// The state of point `p`.
fn state<const N: usize>(x: &[f64], p: usize) -> (SVector<f64, N>, SVector<f64, N>) {
    let var = Layout::<N>::var;
    (
        SVector::from_fn(|i, _| x[var(p, Layout::<N>::PHI, i)]),
        SVector::from_fn(|i, _| x[var(p, Layout::<N>::W, i)]),
    )
}

/// Design one schedule (robust back-off rounds for the prescribed one),
/// replay it and run the Monte Carlo.
fn design<const N: usize, const D: usize>(
    leg: &Short<N>,
    kind: Kind,
    start: Option<&[f64]>,
    progress: &mut Progress,
) -> Result<Schedule<N>, AppError> {
    let s = &leg.a.rehab.spec;
    let (period, u) = (leg.a.rehab.plan.period, &s.uncertainty);
    let clinical = leg.bounds(None);
    let label = if kind == Kind::Cosine {
        PRESCRIBED
    } else {
        REFERENCE
    };
    let settings = SolverSpec {
        max_iterations: s.max_iterations,
        hessian: s
            .amputee
            .as_ref()
            .and_then(|a| a.hessian)
            .unwrap_or(s.hessian),
        ..Default::default()
    }
    .settings();
    let mut backoff: Backoff = [[0.0; 2]; 4];
    let (mut rounds, mut solves, mut seconds) = (0usize, Vec::new(), 0.0f64);
    let mut previous: Option<Vec<f64>> = start.map(<[f64]>::to_vec);
    loop {
        let nlp = leg.nlp(kind, &backoff);
        progress.say(format!(
            "operated leg, {label}: solving (round {})",
            rounds + 1
        ));
        let x0 = previous.take().unwrap_or_else(|| leg.guess(&nlp));
        let t0 = std::time::Instant::now();
        let r = crate::sqp::solve(&nlp, x0, &settings);
        solves.push(r.iterations);
        seconds += t0.elapsed().as_secs_f64();
        let mesh = table(&nlp, s.transcription, &r.x);
        let cosine = (kind == Kind::Cosine).then(|| {
            fit_mean_and_first_harmonic(&nlp.times, &nlp.weights, &mesh.values, leg.omega())
        });
        let law = match &cosine {
            Some(c) => TorqueLaw::Cosine(c.clone()),
            None => TorqueLaw::Table(repeat_table(&mesh, period, u.cycles)),
        };
        let x0 = state::<N>(&r.x, 0);
        let mc = monte_carlo_n::<N, D>(&leg.chain, &law, x0, period, u, &clinical, &mut |k| {
            progress.say(format!(
                "operated leg, {label}: Monte Carlo {k}/{}",
                u.samples
            ))
        });
        if let Some(b) = robust_round(s, kind, &r, rounds, &leg.limits, &mc, &backoff) {
            backoff = b;
            rounds += 1;
            previous = Some(r.x.clone());
            continue;
        }
        let round = Round {
            nlp,
            r,
            mesh,
            law,
            cosine,
            mc,
        };
        let effort = Effort {
            solves,
            seconds,
            rounds,
            backoff,
        };
        return finish::<N, D>(leg, label, round, effort);
    }
}

/// The last round of a schedule's design.
struct Round<const N: usize> {
    nlp: CollocationNlp<N>,
    r: SqpResult,
    mesh: TableTorque<N>,
    law: TorqueLaw<N>,
    cosine: Option<crate::torque::CosineTorque<N>>,
    mc: MonteCarlo,
}

/// Replay the last round nominally, verify it and write its report;
/// `effort` is what the rounds took.
fn finish<const N: usize, const D: usize>(
    leg: &Short<N>,
    label: &str,
    round: Round<N>,
    effort: Effort,
) -> Result<Schedule<N>, AppError> {
    let s = &leg.a.rehab.spec;
    let (period, cycles) = (leg.a.rehab.plan.period, s.uncertainty.cycles);
    let Round {
        nlp,
        r,
        mesh,
        law,
        cosine,
        mc,
    } = round;
    let Effort {
        solves,
        seconds,
        rounds,
        backoff,
    } = effort;
    let x0 = state::<N>(&r.x, 0);
    let nominal = replay_n::<N, D>(&leg.chain, &law, x0, period, cycles, &leg.bounds(None))
        .map_err(|e| AppError::Failed(e.to_string()))?;
    let verification = verify::<N, D>(leg, &nlp, &mesh, &r, &backoff)?;
    let cosine_law = cosine.map(|c| CosineLaw {
        amplitude: c.amplitude.iter().copied().collect(),
        delay: c.delay.iter().copied().collect(),
        offset: c.offset.iter().copied().collect(),
        omega: leg.omega(),
    });
    let mut report = ScheduleReport {
        label: label.to_string(),
        status: r.status,
        message: r.message.clone(),
        iterations: solves.iter().sum(),
        solve_iterations: solves,
        solve_seconds: seconds,
        objective: r.objective,
        robust_rounds: rounds,
        margin_deg: s.margin_deg,
        backoff_deg: backoff[..N].to_vec(),
        peak_torque: (0..N)
            .map(|i| mesh.values.iter().map(|v| v[i].abs()).fold(0.0, f64::max))
            .collect(),
        joint_names: leg.a.leg.joint_names(),
        mean_power: nlp.mean_power(&r.x),
        mean_thrust: nlp.mean_thrust(&r.x),
        verification_safe: verification.0,
        verification_reason: verification.1,
        joints: joint_checks_named(&leg.limits, &leg.sources, &leg.motions, &nominal, &mc),
        nominal,
        monte_carlo: mc,
        cosine: cosine_law,
        safe: false,
        reasons: vec![],
    };
    report.reasons = report.find_reasons();
    if r.status == SqpStatus::Infeasible {
        report.reasons[0] = format!(
            "no feasible kick found at {:.2} N thrust for the amputated leg: the closest the solver got gives {:.2} N ({})",
            s.target_thrust / 2.0,
            report.mean_thrust,
            r.message
        );
    }
    report.safe = report.reasons.is_empty();
    Ok(Schedule {
        report,
        nlp,
        x: r.x,
    })
}

/// The optimiser's own check of the mesh solution: its torque table,
/// interpolated like the scheme, re-simulated for one cycle against the
/// limits with margin and back-off (the tolerance of `optimize`), and
/// periodic; `(safe, reason)`.
fn verify<const N: usize, const D: usize>(
    leg: &Short<N>,
    nlp: &CollocationNlp<N>,
    mesh: &TableTorque<N>,
    r: &SqpResult,
    backoff: &Backoff,
) -> Result<(bool, String), AppError> {
    let s = &leg.a.rehab.spec;
    let tol = VerificationSpec::default().tolerance;
    if r.status != SqpStatus::Converged {
        return Ok((false, "the solver did not converge".into()));
    }
    let b = leg.bounds(Some((s.margin_deg, backoff)));
    let law = TorqueLaw::Table(mesh.clone());
    let one = replay_n::<N, D>(
        &nlp.chain,
        &law,
        state::<N>(&r.x, 0),
        leg.a.rehab.plan.period,
        1,
        &b,
    );
    Ok(match one {
        Err(e) => (false, format!("re-simulation failed: {e}")),
        Ok(rep) if rep.max_crossing > tol => (
            false,
            format!(
                "re-simulated motion crosses a limit by {:.3e} rad (tolerance {tol:.1e})",
                rep.max_crossing
            ),
        ),
        Ok(_) => (true, String::new()),
    })
}

/// The amputated leg's two schedules: the free optimum, then the
/// prescribed one from the guess and, if that does not converge, from the
/// free optimum (as `rehab_task::solve_leg_with`).
fn solve_amputated<const N: usize, const D: usize>(
    a: &AmputeeSetup,
    progress: &mut Progress,
) -> Result<Amputated, AppError> {
    let (limits, sources) = a.operated_limits();
    let leg = Short::<N> {
        a,
        chain: a.chain::<N>(),
        limits,
        sources,
        motions: (0..N).map(|i| a.motion(i)).collect(),
    };
    let reference = design::<N, D>(&leg, Kind::Free, None, progress)?;
    let mut prescribed = design::<N, D>(&leg, Kind::Cosine, None, progress)?;
    if prescribed.report.status != SqpStatus::Converged {
        let first = prescribed.report.clone();
        prescribed = design::<N, D>(&leg, Kind::Cosine, Some(&reference.x), progress)?;
        prescribed.report.count_earlier_attempt(&first);
    }
    let mut limit_sources: [String; 4] = Default::default();
    for (i, s) in leg.sources.iter().enumerate() {
        limit_sources[i] = s.clone();
    }
    let report = LegReport {
        role: Role::Operated,
        side: a.rehab.spec.operated_side,
        allowed: leg.limits,
        limit_sources,
        segments: N,
        safe: prescribed.report.safe,
        reason: prescribed.report.reasons.join("; "),
        prescribed: prescribed.report.clone(),
        reference: reference.report.clone(),
    };
    let records = [
        LegRecord::of(&leg, &prescribed),
        LegRecord::of(&leg, &reference),
    ];
    let replay = CosineLeg::<N, D>::shared(
        leg.chain.clone(),
        cosine_of(&report)?,
        state::<N>(&prescribed.x, 0),
    );
    Ok(Amputated {
        report,
        records,
        replay,
    })
}

/// The amputated leg solved: its report, its trajectories and its
/// prescribed schedule on its own model (for the report's replay).
struct Amputated {
    report: LegReport,
    records: [LegRecord; 2],
    replay: Arc<dyn LegReplay>,
}

/// The amputated leg's trajectory of one schedule (operated/solution.json).
#[derive(Debug, Clone, Serialize)]
pub struct LegRecord {
    /// [`PRESCRIBED`] or [`REFERENCE`].
    pub schedule: String,
    /// Joint names, proximal first.
    pub joints: Vec<String>,
    /// Segments: length, mass, CoM, inertia (SI).
    pub segments: Vec<crate::model::Segment>,
    /// Collocation point times (s).
    pub t: Vec<f64>,
    /// Absolute segment angles per point (rad).
    pub phi: Vec<Vec<f64>>,
    /// Their rates (rad/s).
    pub dphi: Vec<Vec<f64>>,
    /// Clinical joint angles per point (deg; knee flexion, ankle dorsiflexion...).
    pub clinical_deg: Vec<Vec<f64>>,
    /// Joint torques per point (N m).
    pub torque: Vec<Vec<f64>>,
    /// The schedule's report.
    pub report: ScheduleReport,
}

impl LegRecord {
    fn of<const N: usize>(leg: &Short<N>, s: &Schedule<N>) -> Self {
        let np = s.nlp.num_points();
        let mut rec = LegRecord {
            schedule: s.report.label.clone(),
            joints: leg.a.leg.joint_names(),
            segments: leg.chain.segments.to_vec(),
            t: s.nlp.times.clone(),
            phi: vec![],
            dphi: vec![],
            clinical_deg: vec![],
            torque: vec![],
            report: s.report.clone(),
        };
        for p in 0..np {
            let (phi, w) = state::<N>(&s.x, p);
            let q = leg.chain.relative_angles(&phi);
            rec.phi.push(phi.iter().copied().collect());
            rec.dphi.push(w.iter().copied().collect());
            rec.clinical_deg.push(
                (0..N)
                    .map(|i| crate::rehab::protocol::clinical_deg(i, q[i]))
                    .collect(),
            );
            rec.torque.push(
                (0..N)
                    .map(|i| s.x[Layout::<N>::var(p, Layout::<N>::TAU, i)])
                    .collect(),
            );
        }
        rec
    }
}

/// The amputated leg as recorded in solution.json.
#[derive(Debug, Clone, Serialize)]
pub struct AmputeeRecord {
    /// The section as given.
    pub spec: crate::spec::amputee::AmputeeSpec,
    /// Joint names, proximal first.
    pub joints: Vec<String>,
    /// Which joints are prosthetic (passive).
    pub prosthetic: Vec<bool>,
    /// Segments (length, mass, CoM, inertia; SI), displaced volume (m^3).
    pub segments: Vec<(crate::model::Segment, f64)>,
    /// Mass (kg) and displaced volume (m^3) of the amputated and the intact leg.
    pub mass_and_volume: [(f64, f64); 2],
}

/// solution.json of an amputee run.
#[derive(Serialize)]
struct AmputeeSolution<'a> {
    rehab: &'a RehabReport,
    amputee: &'a AmputeeRecord,
    prescription: &'a crate::report::prescription::Prescription,
}

/// A finished amputee run.
pub struct AmputeeRun {
    /// The rehab section of solution.json (verdict, both legs, shares).
    pub report: RehabReport,
    /// summary.md as written.
    pub summary: String,
}

/// Run, print the summary, exit 0 only if the verdict is SAFE.
pub fn run_cli(problem: &Problem, file: &Path, out: &Path) -> Result<ExitCode, AppError> {
    let done = run(problem, file, out)?;
    print!("{}", done.summary);
    println!("results        {}", out.display());
    Ok(if done.report.safe {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// Run and write every output of an amputee rehab problem into `out`.
pub fn run(problem: &Problem, file: &Path, out: &Path) -> Result<AmputeeRun, AppError> {
    let a = crate::spec::amputee::setup(problem, file)?;
    let progress = Progress::new();
    // the legs are independent problems: solve them in parallel (rayon)
    let (mut p1, mut p2) = (progress.clone(), progress.clone());
    let (amputated, healthy) = rayon::join(
        || match a.leg.len() {
            1 => solve_amputated::<1, 5>(&a, &mut p1),
            2 => solve_amputated::<2, 7>(&a, &mut p1),
            3 => solve_amputated::<3, 9>(&a, &mut p1),
            _ => solve_amputated::<4, 11>(&a, &mut p1),
        },
        || solve_leg_with(&a.rehab, Role::Healthy, &mut p2),
    );
    let (amputated, healthy) = (amputated?, healthy?);
    let (operated, records) = (amputated.report, amputated.records);
    progress.finish();
    let dir = out.join(role_name(Role::Operated));
    for (rec, sub) in records.iter().zip([dir.clone(), dir.join("reference")]) {
        std::fs::create_dir_all(&sub).map_err(write_err(&sub))?;
        let p = sub.join("solution.json");
        write_json(&p, rec).map_err(write_err(&p))?;
    }
    let dir = out.join(role_name(Role::Healthy));
    for (s, sub, tag) in [
        (&healthy.prescribed, dir.clone(), "healthy".to_string()),
        (
            &healthy.reference,
            dir.join("reference"),
            "healthy_reference".into(),
        ),
    ] {
        let p = leg_problem(problem, &a.rehab, &s.ocp, &tag);
        write_outputs(&p, &s.transcribed, &s.solution, &sub)?;
    }
    let report = RehabReport::new(&a.rehab, vec![operated, healthy.report]);
    let record = AmputeeRecord {
        spec: a.rehab.spec.amputee.clone().expect("an amputee problem"),
        joints: a.leg.joint_names(),
        prosthetic: a.prosthetic.clone(),
        segments: a
            .leg
            .segments
            .iter()
            .map(|s| (s.segment, s.volume))
            .collect(),
        mass_and_volume: [a.leg.mass_and_volume(), {
            let c = &a.rehab.chain;
            let m = c.segments.iter().map(|s| s.mass).sum();
            let v = c.water.as_ref().map_or(0.0, |w| w.volume.sum());
            (m, v)
        }],
    };
    std::fs::create_dir_all(out).map_err(write_err(out))?;
    let p = out.join("problem.json");
    write_json(&p, problem).map_err(write_err(&p))?;
    let leg_section = leg_md(&a, &record, &report);
    let leg = leg_section.clone() + &shares_md(&report, crate::rehab::verdict::amputee_role_name);
    let sol = &healthy.prescribed.solution;
    let (prescription, prescription_md) = super::amputee_report::write(
        problem,
        &a,
        &report,
        amputated.replay,
        (sol.phi[0], sol.dphi[0]),
        &leg,
        out,
    )?;
    let p = out.join("solution.json");
    write_json(
        &p,
        &AmputeeSolution {
            rehab: &report,
            amputee: &record,
            prescription: &prescription,
        },
    )
    .map_err(write_err(&p))?;
    let md = summary_md(problem, &a.rehab, &report) + &leg_section + &prescription_md;
    let p = out.join("summary.md");
    crate::io::write_atomic(&p, md.as_bytes()).map_err(write_err(&p))?;
    Ok(AmputeeRun {
        report,
        summary: md,
    })
}

/// The amputated leg in words: level, segments, prosthesis, pool entry,
/// and the thrust split.
fn leg_md(a: &AmputeeSetup, rec: &AmputeeRecord, r: &RehabReport) -> String {
    let spec = &rec.spec;
    let mut m = format!(
        "## The amputated leg\n\n{:?} amputation, residual {:.0}% of the intact segment, {} ({} segments: {}). Pool entry: wound healed, confirmed in the problem file (rehab.amputee.wound_healed); {}.\n\n",
        spec.level,
        100.0 * spec.residual_fraction,
        if spec.prosthesis.is_empty() { "bare residual limb".to_string() } else { format!("with a swim prosthesis of {} pieces", spec.prosthesis.len()) },
        a.leg.len(),
        rec.joints.join(", "),
        a.rehab.plan.protocol.pool_entry_source
    );
    m.push_str("| joint | segment length (m) | mass (kg) | CoM (m) | inertia (kg m^2) | volume (l) | kind |\n|---|---|---|---|---|---|---|\n");
    for (i, (s, v)) in rec.segments.iter().enumerate() {
        m.push_str(&format!(
            "| {} | {:.3} | {:.3} | {:.3} | {:.4} | {:.2} | {} |\n",
            a.joint(i),
            s.length,
            s.mass,
            s.com,
            s.inertia,
            1000.0 * v,
            if rec.prosthetic[i] {
                "prosthetic, passive"
            } else {
                "anatomical"
            }
        ));
    }
    let [(ma, va), (mi, vi)] = rec.mass_and_volume;
    m.push_str(&format!(
        "\nAmputated leg {ma:.2} kg, {:.1} l; intact leg {mi:.2} kg, {:.1} l. Prosthetic joints have no clinical limit (their stops are part of the dynamics) and no active torque.\n\n",
        1000.0 * va,
        1000.0 * vi
    ));
    if let Some(h) = r.shares.iter().find(|s| s.role == Role::Healthy) {
        if h.thrust_share > 0.6 {
            m.push_str(&format!("Note: the intact leg gives {:.0}% of the thrust. Each leg is designed for half the target, so a larger share means the amputated leg falls short of its half.\n\n", 100.0 * h.thrust_share));
        }
    }
    m
}
