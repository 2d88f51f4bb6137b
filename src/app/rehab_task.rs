//! `optimize` with a `rehab` section: a safe kick for the operated and the
//! healthy leg. Per leg the prescribed schedule (equation (7), `b + A
//! cos(omega t - tau)` per joint: what a person or a device can follow) is
//! designed (robustly in scenario mode, with back-off rounds), verified by
//! re-simulation and a Monte Carlo; the free optimum is solved as the
//! reference. The verdict (`rehab::verdict`) is the prescribed schedule's.

use super::solution::{solution_record, solve, write_outputs, Solution};
use super::{write_err, AppError};
use crate::io::results::write_json;
use crate::model::PlanarChain;
use crate::ocp::{Bounds, Problem as OcpSpec};
use crate::rehab::anatomy;
use crate::rehab::cosine::fit_mean_and_first_harmonic;
use crate::rehab::protocol::ClinicalLimits;
use crate::rehab::robust::MonteCarlo;
use crate::rehab::robust::{monte_carlo_with_progress, repeat_table, replay};
use crate::rehab::verdict::{
    joint_checks, role_name, CosineLaw, LegReport, ScheduleReport, Verdict, PRESCRIBED, REFERENCE,
};
use crate::safety::{schedule, state_at};
use crate::spec::problem::{JointsSpec, Problem, NSEG};
use crate::spec::rehab::{clinical_bounds, Backoff, RehabSpec, Role, Side};
use crate::sqp::{SqpResult, SqpStatus};
use crate::torque::TorqueLaw;
use crate::transcription::{transcribe, Transcribed};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::Serialize;
use std::io::IsTerminal;
use std::path::Path;
use std::process::ExitCode;
use std::time::{Duration, Instant};

pub use crate::spec::rehab::{setup, RehabSetup};

/// A spinner on stderr, shown only on a terminal and once a run passes 2 s;
/// clones share it (the two legs are solved in parallel).
#[derive(Clone)]
pub struct Progress {
    bar: ProgressBar,
    start: Instant,
    shown: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

impl Progress {
    /// Hidden until [`Progress::say`] finds the run long and stderr a terminal.
    pub fn new() -> Self {
        let bar = ProgressBar::hidden();
        bar.set_style(
            ProgressStyle::with_template("{spinner} rehab {elapsed}: {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_spinner()),
        );
        Self {
            bar,
            start: Instant::now(),
            shown: Default::default(),
        }
    }

    /// Report what the run is doing.
    pub fn say(&mut self, msg: impl Into<String>) {
        use std::sync::atomic::Ordering;
        if !self.shown.load(Ordering::Relaxed)
            && self.start.elapsed() > Duration::from_secs(2)
            && std::io::stderr().is_terminal()
            && !self.shown.swap(true, Ordering::Relaxed)
        {
            self.bar.set_draw_target(ProgressDrawTarget::stderr());
            self.bar.enable_steady_tick(Duration::from_millis(200));
        }
        self.bar.set_message(msg.into());
    }

    /// Clear the line.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

impl Default for Progress {
    fn default() -> Self {
        Self::new()
    }
}

/// Which schedule to design.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Kind {
    /// Torques restricted to equation (7): the prescribed schedule.
    Cosine,
    /// Free torques: the reference.
    Free,
}

/// One solved schedule: its report, its final optimal-control problem, the
/// solution record and the transcription it was solved on.
pub struct SolvedSchedule {
    /// What summary.md and solution.json say of it.
    pub report: ScheduleReport,
    /// The last round's problem (limits with any back-off).
    pub ocp: OcpSpec,
    /// The solution record (contract fields).
    pub solution: Solution,
    /// The transcription of `ocp`, for the output files.
    pub transcribed: Transcribed,
    /// The NLP solution (a start for the next schedule).
    pub x: Vec<f64>,
}

/// One solved leg: the prescribed schedule and the reference.
pub struct SolvedLeg {
    /// The leg's verdict and both schedules' reports.
    pub report: LegReport,
    /// The prescribed schedule.
    pub prescribed: SolvedSchedule,
    /// The free optimum.
    pub reference: SolvedSchedule,
}

/// The operated side and the other one.
fn side_of(spec: &RehabSpec, role: Role) -> Side {
    match (role, spec.operated_side) {
        (Role::Operated, s) => s,
        (Role::Healthy, Side::Left) => Side::Right,
        (Role::Healthy, Side::Right) => Side::Left,
    }
}

/// Solve one leg: the prescribed schedule, then the reference; the leg's
/// verdict is the prescribed schedule's.
pub fn solve_leg(setup: &RehabSetup, role: Role) -> Result<SolvedLeg, AppError> {
    solve_leg_with(setup, role, &mut Progress::new())
}

/// [`solve_leg`] reporting to `progress`.
pub fn solve_leg_with(
    setup: &RehabSetup,
    role: Role,
    progress: &mut Progress,
) -> Result<SolvedLeg, AppError> {
    // The free optimum from the problem's guess; the prescribed schedule
    // from the guess too, and if that does not converge from the free
    // optimum (measured: rehab_hip's healthy leg ends at a local minimum of
    // the violation after 15 iterations from the guess and converges in 17
    // from the free optimum; rehab_knee's healthy leg is the other way round,
    // 291 iterations from the guess, over 800 from the free optimum).
    let reference = solve_schedule(setup, role, Kind::Free, None, progress)?;
    let mut prescribed = solve_schedule(setup, role, Kind::Cosine, None, progress)?;
    if prescribed.report.status != SqpStatus::Converged {
        let first = prescribed.report.clone();
        prescribed = solve_schedule(setup, role, Kind::Cosine, Some(&reference.x), progress)?;
        prescribed.report.count_earlier_attempt(&first);
    }
    let i = match role {
        Role::Operated => 0,
        Role::Healthy => 1,
    };
    let report = LegReport {
        role,
        side: side_of(&setup.spec, role),
        allowed: setup.plan.ranges[i],
        limit_sources: setup.plan.limit_sources[i].clone(),
        segments: NSEG,
        safe: prescribed.report.safe,
        reason: prescribed.report.reasons.join("; "),
        prescribed: prescribed.report.clone(),
        reference: reference.report.clone(),
    };
    Ok(SolvedLeg {
        report,
        prescribed,
        reference,
    })
}

/// Design one schedule of one leg (with robust back-off rounds for the
/// prescribed one), then replay it and run the Monte Carlo.
fn solve_schedule(
    setup: &RehabSetup,
    role: Role,
    kind: Kind,
    start: Option<&[f64]>,
    progress: &mut Progress,
) -> Result<SolvedSchedule, AppError> {
    let (spec, plan, chain) = (&setup.spec, &setup.plan, &setup.chain);
    let i = match role {
        Role::Operated => 0,
        Role::Healthy => 1,
    };
    let range = plan.ranges[i];
    let clinical = clinical_bounds(&range);
    let u = &spec.uncertainty;
    let omega = 2.0 * std::f64::consts::PI / plan.period;
    let label = if kind == Kind::Cosine {
        PRESCRIBED
    } else {
        REFERENCE
    };
    let mut backoff: Backoff = [[0.0; 2]; NSEG];
    let (mut rounds, mut solves, mut seconds) = (0usize, Vec::new(), 0.0f64);
    let mut previous: Option<Vec<f64>> = start.map(<[f64]>::to_vec);
    loop {
        let mut ocp = spec.leg_ocp(plan, role, &backoff);
        if kind == Kind::Cosine {
            ocp.harmonic_torques = Some(omega);
        }
        let what = format!("{} leg, {label}", role_name(role));
        progress.say(format!("{what}: solving (round {})", rounds + 1));
        let mut t = transcribe(&ocp, chain.clone());
        // from `start`, a robust round from the previous round's solution
        if let Some(x) = previous.take() {
            t.x0 = x;
        }
        let mut r = solve(&t);
        solves.push(r.iterations);
        seconds += r.seconds;
        if spec.scenarios > 0 && r.status == SqpStatus::Converged {
            progress.say(format!("{what}: {} scenarios at once", spec.scenarios + 1));
            let (rs, n) = solve_scenarios(setup, &ocp, &r.x)?;
            solves.push(n);
            seconds += rs.seconds;
            r = rs;
        }
        let sol = solution_record(&t, &r, ocp.verification.tolerance);
        let x0 = state_at(&r.x, 0);
        let table = schedule(&t.nlp, t.scheme.as_ref(), &r.x);
        let cosine = (kind == Kind::Cosine).then(|| {
            // the torques lie in span{1, cos, sin}: the weighted fit is exact
            fit_mean_and_first_harmonic(&t.nlp.times, &t.nlp.weights, &table.values, omega)
        });
        let law = match &cosine {
            Some(c) => TorqueLaw::Cosine(c.clone()),
            None => TorqueLaw::Table(repeat_table(&table, plan.period, u.cycles)),
        };
        let mc = monte_carlo_with_progress(chain, &law, x0, plan.period, u, &clinical, &mut |k| {
            progress.say(format!("{what}: Monte Carlo {k}/{}", u.samples))
        });
        if let Some(b) = robust_round(spec, kind, &r, rounds, &range, &mc, &backoff) {
            backoff = b;
            rounds += 1;
            previous = Some(r.x.clone());
            continue;
        }
        let round = Round {
            ocp,
            t,
            r,
            sol,
            law,
            cosine,
            x0,
            mc,
        };
        let effort = Effort {
            solves,
            seconds,
            rounds,
            backoff,
        };
        return finish_schedule(setup, role, kind, round, effort);
    }
}

/// The last round of a schedule's design.
struct Round {
    ocp: OcpSpec,
    t: Transcribed,
    r: crate::sqp::SqpResult,
    sol: Solution,
    law: TorqueLaw<NSEG>,
    cosine: Option<crate::torque::CosineTorque<NSEG>>,
    x0: (nalgebra::SVector<f64, NSEG>, nalgebra::SVector<f64, NSEG>),
    mc: MonteCarlo,
}

/// What the design of a schedule took, over its rounds.
pub(crate) struct Effort {
    /// SQP iterations of each solve.
    pub solves: Vec<usize>,
    /// Solve time (s).
    pub seconds: f64,
    /// Robust back-off rounds run.
    pub rounds: usize,
    /// The last round's back-off.
    pub backoff: Backoff,
}

/// Replay the last round nominally and write its report and reasons.
fn finish_schedule(
    setup: &RehabSetup,
    role: Role,
    kind: Kind,
    round: Round,
    effort: Effort,
) -> Result<SolvedSchedule, AppError> {
    let (spec, plan, chain) = (&setup.spec, &setup.plan, &setup.chain);
    let i = match role {
        Role::Operated => 0,
        Role::Healthy => 1,
    };
    let range = plan.ranges[i];
    let clinical = clinical_bounds(&range);
    let Round {
        ocp,
        t,
        r,
        sol,
        law,
        cosine,
        x0,
        mc,
    } = round;
    let nominal = replay(
        chain,
        &law,
        x0,
        plan.period,
        spec.uncertainty.cycles,
        &clinical,
    )
    .map_err(|e| AppError::Failed(e.to_string()))?;
    let peak: Vec<f64> = (0..NSEG)
        .map(|i| {
            sol.torque
                .iter()
                .map(|row| row[i].abs())
                .fold(0.0, f64::max)
        })
        .collect();
    let v = &sol.verification;
    let mut report = ScheduleReport {
        label: if kind == Kind::Cosine {
            PRESCRIBED
        } else {
            REFERENCE
        }
        .to_string(),
        status: r.status,
        message: r.message.clone(),
        iterations: effort.solves.iter().sum(),
        solve_iterations: effort.solves,
        solve_seconds: effort.seconds,
        objective: r.objective,
        robust_rounds: effort.rounds,
        margin_deg: spec.margin_deg,
        backoff_deg: effort.backoff.to_vec(),
        peak_torque: peak,
        joint_names: crate::model::amputee::INTACT_JOINTS
            .iter()
            .map(|n| n.to_string())
            .collect(),
        mean_power: sol.mean_power,
        mean_thrust: sol.mean_thrust.unwrap_or(0.0),
        verification_safe: v.safe,
        verification_reason: v.reason.clone(),
        joints: joint_checks(&range, &plan.limit_sources[i], &nominal, &mc),
        nominal,
        monte_carlo: mc,
        cosine: cosine.map(|c| CosineLaw {
            amplitude: c.amplitude.iter().copied().collect(),
            delay: c.delay.iter().copied().collect(),
            offset: c.offset.iter().copied().collect(),
            omega: 2.0 * std::f64::consts::PI / plan.period,
        }),
        safe: false,
        reasons: vec![],
    };
    report.reasons = report.find_reasons();
    if r.status == SqpStatus::Infeasible {
        report.reasons[0] = infeasible_reason(setup, kind, &t, &r, &sol);
    }
    report.safe = report.reasons.is_empty();
    Ok(SolvedSchedule {
        report,
        ocp,
        solution: sol,
        transcribed: t,
        x: r.x,
    })
}

/// Why no kick was found, with the thrust reached and the limits that bind.
fn infeasible_reason(
    setup: &RehabSetup,
    kind: Kind,
    t: &Transcribed,
    r: &crate::sqp::SqpResult,
    sol: &Solution,
) -> String {
    let starts = if kind == Kind::Cosine {
        "from the guess and from the free optimum"
    } else {
        "from the guess"
    };
    format!(
        "no feasible kick found at {:.2} N thrust per leg ({starts}): the closest the solver got gives {:.2} N with {} reached ({})",
        setup.spec.target_thrust / 2.0,
        sol.mean_thrust.unwrap_or(0.0),
        binding_limits(&setup.chain, &t.limits.relative, &sol.phi),
        r.message
    )
}

/// The back-off of the next robust round, if the schedule gets one: only
/// the prescribed schedule, with `robust` on, converged, crossed by some
/// Monte Carlo sample (none failing), within four rounds, and only while
/// the shrunk limits still leave a range inside the margin. One rule for
/// the four-segment legs and the amputated leg (`amputee_task`).
pub(super) fn robust_round(
    spec: &RehabSpec,
    kind: Kind,
    r: &SqpResult,
    rounds: usize,
    limits: &ClinicalLimits,
    mc: &MonteCarlo,
    now: &Backoff,
) -> Option<Backoff> {
    if kind != Kind::Cosine
        || !spec.robust
        || r.status != SqpStatus::Converged
        || mc.safe
        || rounds >= 4
        || mc.failed_samples > 0
    {
        return None;
    }
    more_backoff(limits, mc, now).filter(|b| limits.shrunk(b).to_bounds(spec.margin_deg).is_ok())
}

/// The back-off after a Monte Carlo: each floor or ceiling some sample
/// crosses moves in by the crossing plus 0.5 deg; `None` if none is crossed.
fn more_backoff(limits: &ClinicalLimits, mc: &MonteCarlo, now: &Backoff) -> Option<Backoff> {
    if mc.samples == 0 {
        return None;
    }
    let mut b = *now;
    let mut any = false;
    for (i, r) in mc.joints_deg.iter().enumerate() {
        let Some([lo, hi]) = limits.get(i) else {
            continue;
        };
        for (k, over) in [(0, lo - r[0]), (1, r[1] - hi)] {
            if over > 0.0 {
                b[i][k] += over + 0.5;
                any = true;
            }
        }
    }
    any.then_some(b)
}

/// The joint limits a mesh solution touches (within 1e-4 rad), in words.
fn binding_limits(chain: &PlanarChain<NSEG>, b: &Bounds, phi: &[[f64; NSEG]]) -> String {
    let mut hit = Vec::new();
    for (i, name) in crate::rehab::protocol::MOTIONS.iter().enumerate() {
        let q: Vec<f64> = phi
            .iter()
            .map(|p| chain.relative_angles(&(*p).into())[i])
            .collect();
        let lo = q
            .iter()
            .any(|&v| b.lower[i].is_finite() && v <= b.lower[i] + 1e-4);
        let hi = q
            .iter()
            .any(|&v| b.upper[i].is_finite() && v >= b.upper[i] - 1e-4);
        // knee flexion is -q_2: its lower q bound is the flexion ceiling
        let (lo_name, hi_name) = if i == 1 {
            ("ceiling", "floor")
        } else {
            ("floor", "ceiling")
        };
        if lo {
            hit.push(format!("the {name} {lo_name}"));
        }
        if hi {
            hit.push(format!("the {name} {hi_name}"));
        }
    }
    if hit.is_empty() {
        "no joint".to_string()
    } else {
        hit.join(" and ")
    }
}

/// Solve the leg across the nominal and `spec.scenarios` perturbed legs at
/// once from the nominal solution `x_nominal`; the result's `x` is the
/// nominal scenario's (its torques are the shared schedule). An
/// equation-(7) restriction stays on the nominal part only: the linking
/// rows carry it to the others.
fn solve_scenarios(
    setup: &RehabSetup,
    ocp: &OcpSpec,
    x_nominal: &[f64],
) -> Result<(SqpResult, usize), AppError> {
    use crate::rehab::robust::perturbed;
    use crate::rehab::scenarios::MultiScenarioNlp;
    use rand::SeedableRng;
    let (spec, chain) = (&setup.spec, &setup.chain);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(spec.uncertainty.seed.wrapping_add(1));
    // the schedule's effort, shared by all, counted once: 1/(K+1) in each
    let mut scaled = ocp.clone();
    scaled.objective.effort /= (spec.scenarios + 1) as f64;
    let nominal = transcribe(&scaled, chain.clone());
    let settings = nominal.settings;
    let mut parts = vec![nominal.nlp];
    let mut other = scaled.clone();
    other.initial_state = Default::default();
    other.harmonic_torques = None;
    for _ in 0..spec.scenarios {
        let c = perturbed(chain, spec.uncertainty.relative, &mut rng);
        parts.push(transcribe(&other, c).nlp);
    }
    let multi = MultiScenarioNlp::new(parts);
    let mut r = crate::sqp::solve(&multi, multi.stacked(x_nominal), &settings);
    let n = r.iterations;
    r.x = multi.part_x(&r.x, 0).to_vec();
    r.lambda.clear();
    r.message = format!(
        "{} scenarios at once{}{}",
        spec.scenarios + 1,
        if r.message.is_empty() { "" } else { ": " },
        r.message
    );
    Ok((r, n))
}

/// The inputs that shaped the result, as recorded in solution.json and summary.md.
#[derive(Debug, Clone, Serialize)]
pub struct RehabInputs {
    /// Target mean thrust of both legs (N).
    pub target_thrust: f64,
    /// Peak torque caps per joint (N m; 0 = passive).
    pub peak_torque: Vec<f64>,
    /// Mean power cap per leg (W), if any.
    pub max_mean_power: Option<f64>,
    /// Safety margin (deg).
    pub margin_deg: f64,
    /// The surgeon's limits, if given (clinical deg).
    pub extra_limits: Option<crate::rehab::protocol::ClinicalLimits>,
    /// Their source.
    pub extra_limits_source: Option<String>,
    /// Source and quality of the healthy leg's ranges.
    pub healthy_source: String,
    /// See `healthy_source`.
    pub healthy_quality: String,
    /// Source of the anatomical limits on every joint.
    pub anatomical_source: String,
    /// The passive springs' rest angles (clinical deg per joint).
    pub rest_deg: [f64; NSEG],
    /// The uncertainty of the Monte Carlo.
    pub uncertainty: crate::rehab::robust::UncertaintySpec,
    /// Robust-design scenarios besides the nominal leg.
    pub scenarios: usize,
    /// Back-off rounds allowed.
    pub robust: bool,
    /// Mesh intervals per cycle.
    pub intervals: usize,
}

/// The rehab section of solution.json.
#[derive(Debug, Clone, Serialize)]
pub struct RehabReport {
    /// Protocol id.
    pub protocol: String,
    /// The operation.
    pub condition: String,
    /// Weeks since surgery.
    pub week: f64,
    /// Source of the stage's limits.
    pub source: String,
    /// How the week relates to the protocol's stages, when past its end.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stage_note: Option<String>,
    /// Precautions the sagittal model cannot enforce.
    pub precautions: Vec<String>,
    /// Kick frequency (Hz).
    pub frequency: f64,
    /// The inputs that shaped the result.
    pub inputs: RehabInputs,
    /// Both legs' mean thrust with the prescribed schedule (N).
    pub total_mean_thrust: f64,
    /// Each leg's share of the thrust and of the power (operated first):
    /// an intact leg carrying the kick shows here.
    pub shares: Vec<LegShare>,
    /// The verdict (the prescribed schedule's, both legs).
    pub verdict: Verdict,
    /// `verdict.safe`.
    pub safe: bool,
    /// Operated leg first.
    pub legs: Vec<LegReport>,
}

impl RehabReport {
    /// The report of a run from its setup and both legs.
    pub fn new(setup: &RehabSetup, legs: Vec<LegReport>) -> Self {
        let (p, s) = (&setup.plan, &setup.spec);
        let table = crate::rehab::protocol::shipped();
        let verdict = Verdict::of(&legs, s.uncertainty.samples);
        let rest = setup.chain.joints.rest;
        RehabReport {
            protocol: p.protocol.id.clone(),
            condition: p.protocol.condition.clone(),
            week: p.week,
            source: p.stage.source.clone(),
            stage_note: p.stage_note.clone(),
            precautions: p.protocol.precautions.clone(),
            frequency: s.kick.frequency,
            inputs: RehabInputs {
                target_thrust: s.target_thrust,
                peak_torque: s.intensity.peak_torque.clone(),
                max_mean_power: s.intensity.max_mean_power,
                margin_deg: s.margin_deg,
                extra_limits: s.extra_limits,
                extra_limits_source: s.extra_limits.map(|_| {
                    s.extra_limits_source
                        .clone()
                        .unwrap_or_else(|| "not stated in the problem file".into())
                }),
                healthy_source: table.healthy.source.clone(),
                healthy_quality: table.healthy.quality.clone(),
                anatomical_source: anatomy::SOURCE.to_string(),
                rest_deg: std::array::from_fn(|i| crate::rehab::protocol::clinical_deg(i, rest[i])),
                uncertainty: s.uncertainty.clone(),
                scenarios: s.scenarios,
                robust: s.robust,
                intervals: s.intervals,
            },
            total_mean_thrust: legs.iter().map(|l| l.prescribed.mean_thrust).sum(),
            shares: LegShare::of(&legs),
            safe: verdict.safe,
            verdict,
            legs,
        }
    }
}

/// One leg's part of the kick with the prescribed schedule.
#[derive(Debug, Clone, Serialize)]
pub struct LegShare {
    /// Operated or healthy.
    pub role: crate::spec::rehab::Role,
    /// Segments of the leg.
    pub segments: usize,
    /// Mean thrust on the mesh (N).
    pub mean_thrust: f64,
    /// Its share of both legs' mean thrust (0-1; NaN-free: 0 when the total is 0).
    pub thrust_share: f64,
    /// Mean thrust of the last re-simulated cycle (N).
    pub replay_mean_thrust: f64,
    /// Mean mechanical power of the torques on the mesh (W).
    pub mean_power: f64,
    /// Its share of both legs' mean power (0-1).
    pub power_share: f64,
    /// Largest peak torque over the leg's joints (N m).
    pub peak_torque: f64,
}

impl LegShare {
    /// The shares of the legs' prescribed schedules.
    pub fn of(legs: &[LegReport]) -> Vec<Self> {
        let share = |x: f64, total: f64| if total > 0.0 { x / total } else { 0.0 };
        let thrust: f64 = legs.iter().map(|l| l.prescribed.mean_thrust).sum();
        let power: f64 = legs.iter().map(|l| l.prescribed.mean_power).sum();
        legs.iter()
            .map(|l| {
                let p = &l.prescribed;
                LegShare {
                    role: l.role,
                    segments: l.segments,
                    mean_thrust: p.mean_thrust,
                    thrust_share: share(p.mean_thrust, thrust),
                    replay_mean_thrust: p.nominal.mean_thrust_last_cycle,
                    mean_power: p.mean_power,
                    power_share: share(p.mean_power, power),
                    peak_torque: p.peak_torque.iter().copied().fold(0.0, f64::max),
                }
            })
            .collect()
    }
}

/// The thrust and power split between the legs, as a table, each leg
/// named by `leg_name` ("operated" / "healthy", or "amputated" / "intact").
pub fn shares_md(
    r: &RehabReport,
    leg_name: fn(crate::spec::rehab::Role) -> &'static str,
) -> String {
    let mut m = String::from("Thrust and power per leg (prescribed schedule):\n\n| leg | segments | mean thrust (N) | share of thrust | thrust, replay (N) | mean power (W) | share of power | largest peak torque (N m) |\n|---|---|---|---|---|---|---|---|\n");
    for s in &r.shares {
        m.push_str(&format!(
            "| {} | {} | {:.2} | {:.0}% | {:.2} | {:.1} | {:.0}% | {:.1} |\n",
            leg_name(s.role),
            s.segments,
            s.mean_thrust,
            100.0 * s.thrust_share,
            s.replay_mean_thrust,
            s.mean_power,
            100.0 * s.power_share,
            s.peak_torque
        ));
    }
    m.push('\n');
    m
}

/// solution.json of a rehab run: the operated leg's prescribed schedule's
/// contract fields, then the rehab report.
#[derive(Serialize)]
struct RehabSolution<'a> {
    #[serde(flatten)]
    operated: &'a Solution,
    rehab: &'a RehabReport,
    prescription: &'a crate::report::prescription::Prescription,
}

/// The problem file of one schedule of one leg, runnable on its own: named
/// `<name>_<leg>[_reference]` so that its results go to their own folder,
/// with the rehab run's posture, springs (anatomical rest) and water.
pub(crate) fn leg_problem(
    problem: &Problem,
    setup: &RehabSetup,
    ocp: &OcpSpec,
    tag: &str,
) -> Problem {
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

/// Run, write `operated/` and `healthy/` (each the prescribed schedule's
/// full optimize output, the reference in `reference/` inside it),
/// problem.json, solution.json and summary.md; print the summary; exit 0
/// only if the verdict is SAFE.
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

/// A finished rehab run: what solution.json and summary.md hold.
pub struct RehabRun {
    /// The rehab section of solution.json (verdict, both legs).
    pub report: RehabReport,
    /// The prescription.
    pub prescription: crate::report::prescription::Prescription,
    /// summary.md as written.
    pub summary: String,
}

/// Run and write every output of a rehab problem into `out`, quietly.
pub fn run(problem: &Problem, file: &Path, out: &Path) -> Result<RehabRun, AppError> {
    let setup = setup(problem, file)?;
    let progress = Progress::new();
    let mut legs = Vec::new();
    let mut top: Option<Solution> = None;
    let mut starts = Vec::new();
    // the legs are independent problems: solve them in parallel (rayon)
    let (mut p1, mut p2) = (progress.clone(), progress.clone());
    let (operated, healthy) = rayon::join(
        || solve_leg_with(&setup, Role::Operated, &mut p1),
        || solve_leg_with(&setup, Role::Healthy, &mut p2),
    );
    for (role, leg) in [(Role::Operated, operated?), (Role::Healthy, healthy?)] {
        let dir = out.join(role_name(role));
        for (s, sub, tag) in [
            (&leg.prescribed, dir.clone(), role_name(role).to_string()),
            (
                &leg.reference,
                dir.join("reference"),
                format!("{}_reference", role_name(role)),
            ),
        ] {
            let p = leg_problem(problem, &setup, &s.ocp, &tag);
            write_outputs(&p, &s.transcribed, &s.solution, &sub)?;
        }
        let sol = &leg.prescribed.solution;
        starts.push((sol.phi[0], sol.dphi[0]));
        top.get_or_insert(leg.prescribed.solution);
        legs.push(leg.report);
    }
    progress.finish();
    let report = RehabReport::new(&setup, legs);
    // the contract's verdict is the whole verdict: both legs' prescribed
    // schedules, their replays and Monte Carlo
    let mut top = top.expect("two legs solved");
    top.verification.safe = report.safe;
    top.verification.reason = report.verdict.reasons.join("; ");
    let p = out.join("problem.json");
    write_json(&p, problem).map_err(write_err(&p))?;
    let (prescription, prescription_md) =
        super::rehab_report::write(problem, &setup, &report, &starts, out)?;
    let sol_path = out.join("solution.json");
    write_json(
        &sol_path,
        &RehabSolution {
            operated: &top,
            rehab: &report,
            prescription: &prescription,
        },
    )
    .map_err(write_err(&sol_path))?;
    let md = summary_md(problem, &setup, &report) + &prescription_md;
    let md_path = out.join("summary.md");
    crate::io::write_atomic(&md_path, md.as_bytes()).map_err(write_err(&md_path))?;
    Ok(RehabRun {
        report,
        prescription,
        summary: md,
    })
}

fn range_text(r: Option<[f64; 2]>) -> String {
    match r {
        Some([a, b]) => format!("{a:.0} to {b:.0}"),
        None => "not limited".to_string(),
    }
}

fn pair(r: [f64; 2]) -> String {
    format!("{:.1} to {:.1}", r[0], r[1])
}

/// The joint table of both legs and both schedules.
fn ranges_md(r: &RehabReport) -> String {
    let mut m = String::from("| leg | schedule | joint | allowed (deg) | set by | nominal (deg) | Monte Carlo (deg) | worst vs limit (deg) |\n|---|---|---|---|---|---|---|---|\n");
    for l in &r.legs {
        for s in [&l.prescribed, &l.reference] {
            for j in &s.joints {
                let worst = match j.worst_limit_deg {
                    Some(lim) if j.crosses() => {
                        format!("**beyond {lim:.0} by {:.1}**", j.worst_excursion_deg)
                    }
                    Some(lim) => format!("{:.1} inside {lim:.0}", -j.worst_excursion_deg),
                    None => "-".into(),
                };
                m.push_str(&format!(
                    "| {} | {} | {} | {} | {} | {} | {} | {worst} |\n",
                    role_name(l.role),
                    s.label,
                    j.joint,
                    range_text(j.allowed_deg),
                    j.limit_source,
                    pair(j.nominal_deg),
                    j.monte_carlo_deg.map_or("no samples".into(), pair),
                ));
            }
        }
    }
    m
}

/// The margin and any robust back-off, in words.
fn backoff_text(s: &ScheduleReport) -> String {
    let mut parts = vec![format!("{:.1}", s.margin_deg)];
    for (i, b) in s.backoff_deg.iter().enumerate() {
        let name = crate::rehab::protocol::MOTIONS[i];
        // knee flexion's floor is full extension
        for (k, side) in [(0, "floor"), (1, "ceiling")] {
            if b[k] > 0.0 {
                parts.push(format!("{name} {side} {:.1}", b[k]));
            }
        }
    }
    parts.join(" + ")
}

/// The effort table of both legs and both schedules.
fn effort_md(r: &RehabReport) -> String {
    let mut m = String::from("| leg | schedule | status | margin + robust back-off (deg) | peak torque per joint (N m) | mean power (W) | thrust, mesh / replay (N) | Monte Carlo |\n|---|---|---|---|---|---|---|---|\n");
    for l in &r.legs {
        for s in [&l.prescribed, &l.reference] {
            let mc = &s.monte_carlo;
            let mc_text = if mc.samples == 0 {
                "no samples".to_string()
            } else {
                format!(
                    "{} of {} inside, thrust {:.2}-{:.2} N",
                    mc.samples - mc.unsafe_samples,
                    mc.samples,
                    mc.thrust_range[0],
                    mc.thrust_range[1]
                )
            };
            let torques: Vec<String> = s
                .joint_names
                .iter()
                .zip(&s.peak_torque)
                .map(|(n, t)| format!("{n} {t:.1}"))
                .collect();
            m.push_str(&format!(
                "| {} | {} | {} ({}, {:.1} s) | {} | {} | {:.1} | {:.2} / {:.2} | {mc_text} |\n",
                role_name(l.role),
                s.label,
                s.status,
                s.iterations_text(),
                s.solve_seconds,
                backoff_text(s),
                torques.join(", "),
                s.mean_power,
                s.mean_thrust,
                s.nominal.mean_thrust_last_cycle
            ));
        }
    }
    m
}

/// The inputs that shaped the result, in words.
fn inputs_md(r: &RehabReport) -> String {
    let i = &r.inputs;
    let mut m = format!(
        "Inputs: target thrust {:.2} N (both legs); torque caps hip / knee / ankle / toes {} N m (0 = passive){}; margin {:.1} deg inside every limit.\n\n",
        i.target_thrust,
        i.peak_torque
            .iter()
            .map(|v| format!("{v:.0}"))
            .collect::<Vec<_>>()
            .join(" / "),
        i.max_mean_power
            .map_or(String::new(), |p| format!("; at most {p:.0} W mean power per leg")),
        i.margin_deg
    );
    if let Some(x) = &i.extra_limits {
        let given: Vec<String> = (0..NSEG)
            .filter_map(|k| {
                x.get(k).map(|v| {
                    format!(
                        "{} {}",
                        crate::rehab::protocol::MOTIONS[k],
                        range_text(Some(v))
                    )
                })
            })
            .collect();
        m.push_str(&format!(
            "Surgeon's limits (operated leg): {} deg; source: {}.\n\n",
            given.join(", "),
            i.extra_limits_source.as_deref().unwrap_or("not stated")
        ));
    }
    m.push_str(&format!(
        "Healthy-leg ranges: {} (quality: {}). Anatomical limits on every joint of both legs: {}. Passive springs at the anatomical rest (hip {:.0}, knee {:.0}, ankle dorsiflexion {:.0}, toe extension {:.0} deg).\n\n",
        i.healthy_source, i.healthy_quality, i.anatomical_source, i.rest_deg[0], i.rest_deg[1], i.rest_deg[2], i.rest_deg[3]
    ));
    m
}

/// The clinician-readable summary.
pub fn summary_md(problem: &Problem, setup: &RehabSetup, r: &RehabReport) -> String {
    let s = &setup.spec;
    let mut m = format!(
        "# {}: {} kick after {}, {}\n\n",
        problem.name,
        format!("{:?}", s.kick.style).to_lowercase(),
        r.condition,
        crate::rehab::protocol::since_surgery(r.week)
    );
    m.push_str(&format!("**Verdict: {}**\n\n", r.verdict.headline()));
    m.push_str(&format!(
        "The verdict is about the {} schedule, b + A cos(omega t - tau) per joint (what a person or a device can follow), re-simulated for {} cycles and checked on {} perturbed legs (SAFE needs at least {}: {}). The {} schedule is shown for comparison only.\n\n",
        PRESCRIBED, s.uncertainty.cycles, r.verdict.samples, r.verdict.min_samples, r.verdict.min_samples_reason, REFERENCE
    ));
    m.push_str(&format!("Protocol `{}`: {}\n\n", r.protocol, r.source));
    if let Some(n) = &r.stage_note {
        m.push_str(&format!("Note: {n}.\n\n"));
    }
    if !r.precautions.is_empty() {
        m.push_str(&format!(
            "Precautions not modelled in the sagittal plane: {}.\n\n",
            r.precautions.join("; ")
        ));
    }
    m.push_str(&format!(
        "Kick {:.2} Hz per leg, legs in antiphase, target thrust {:.2} N (both legs), achieved {:.2} N with the prescribed schedule. Operated leg: {:?}.\n\n",
        s.kick.frequency, s.target_thrust, r.total_mean_thrust, s.operated_side
    ));
    m.push_str(&inputs_md(r));
    m.push_str(&ranges_md(r));
    m.push('\n');
    m.push_str(&effort_md(r));
    m.push('\n');
    let leg_name = match s.amputee {
        Some(_) => crate::rehab::verdict::amputee_role_name,
        None => role_name,
    };
    m.push_str(&shares_md(r, leg_name));
    m.push_str("\nPrescribed schedule per leg (N m, t in s):\n\n");
    for l in &r.legs {
        if let Some(c) = &l.prescribed.cosine {
            let names = &l.prescribed.joint_names;
            let terms: Vec<String> = (0..c.amplitude.len())
                .filter(|&k| c.amplitude[k] != 0.0 || c.offset[k] != 0.0)
                .map(|k| {
                    format!(
                        "{} {:.1} + {:.1} cos({:.2} (t - {:.3}))",
                        names[k], c.offset[k], c.amplitude[k], c.omega, c.delay[k]
                    )
                })
                .collect();
            m.push_str(&format!(
                "- {} leg: {}\n",
                role_name(l.role),
                terms.join("; ")
            ));
        }
    }
    m.push_str(&format!("\nUncertainty: every segment's mass and length and the water's density, C_d and C_a drawn independently within +/-{:.0}% ({} samples, seed {}, {} cycles each; {} robust-design scenarios).\n\n", 100.0 * s.uncertainty.relative, s.uncertainty.samples, s.uncertainty.seed, s.uncertainty.cycles, s.scenarios));
    m.push_str("What would make it unsafe:\n\n");
    for l in &r.legs {
        let role = role_name(l.role);
        if !l.safe {
            m.push_str(&format!("- {role} leg: {}\n", l.reason));
            continue;
        }
        let closest = l
            .prescribed
            .joints
            .iter()
            .max_by(|a, b| a.worst_excursion_deg.total_cmp(&b.worst_excursion_deg));
        if let Some(j) = closest {
            m.push_str(&format!("- {role} leg: the closest approach to a limit under uncertainty leaves {:.1} deg of {}; larger parameter deviations, a higher thrust target or a stiffer joint than modelled eat into it.\n", -j.worst_excursion_deg, j.joint));
        }
    }
    m.push('\n');
    m
}

/// Whether a problem is a rehab one whose `--intervals` / `--transcription`
/// overrides go to its `rehab` section.
pub fn apply_overrides(
    problem: &mut Problem,
    intervals: Option<usize>,
    transcription: Option<crate::ocp::Scheme>,
) -> bool {
    let Some(r) = problem.rehab.as_mut() else {
        return false;
    };
    if let Some(n) = intervals {
        r.intervals = n;
    }
    if let Some(t) = transcription {
        r.transcription = t;
    }
    true
}
