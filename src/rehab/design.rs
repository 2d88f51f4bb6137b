//! One design loop for every leg, four-segment and amputated alike: solve
//! the leg's schedule, replay it on a Monte Carlo of perturbed legs, back
//! the limits off by what the samples cross and solve again (robust
//! rounds), then replay the last round nominally and write its report.
//! A leg says how it is solved ([`LegDesign`]); the rounds, the Monte
//! Carlo, the back-off and the report are the same for all.

use super::cosine::fit_mean_and_first_harmonic;
use super::problem::{Backoff, ScheduleKind};
use super::robust::{monte_carlo_n, repeat_table, replay_n, MonteCarlo};
use super::trace::{replay_trace, shown_cycles, PrescribedReplay};
use super::verdict::{joint_checks_named, role_name, CosineLaw, LegReport, ScheduleReport};
use super::RehabError;
use crate::clinic::protocol::ClinicalLimits;
use crate::clinic::Role;
use crate::model::{PlanarChain, NSEG};
use crate::ocp::Bounds;
use crate::spec::rehab::RehabSpec;
use crate::sqp::{SqpResult, SqpStatus};
use crate::torque::{CosineTorque, TableTorque, TorqueLaw};
use crate::transcription::nlp::CollocationNlp;
use crate::transcription::Layout;
use nalgebra::SVector;
use std::f64::consts::PI;

/// Where a run reports what it is doing (a spinner, or nothing).
pub type Say<'a> = &'a (dyn Fn(String) + Sync);

/// A robust round stops backing off after this many rounds.
pub const MAX_ROBUST_ROUNDS: usize = 4;

/// A limit some Monte Carlo sample crosses moves in by the crossing plus
/// this much (deg), so that the next round's samples clear it.
pub const BACKOFF_CLEARANCE_DEG: f64 = 0.5;

/// One solve of one round of a leg's schedule.
pub struct LegSolve<const N: usize, E> {
    /// The SQP's result (for a robust multi-scenario solve, the nominal
    /// leg's part).
    pub r: SqpResult,
    /// The mesh torques as a table, interpolated like the scheme.
    pub mesh: TableTorque<N>,
    /// SQP iterations of each solve of the round.
    pub solves: Vec<usize>,
    /// Their solve time (s).
    pub seconds: f64,
    /// What the leg keeps for its outputs (its NLP among them).
    pub extra: E,
}

/// A leg the design loop can design, of `N` segments (`D = 2 N + 3`: its
/// replay's state with the thrust, drag-work and power integrals).
pub trait LegDesign<const N: usize, const D: usize>: Sync {
    /// What a solve leaves for the leg's outputs besides the NLP solution.
    type Extra: Send;
    /// Operated or healthy.
    fn role(&self) -> Role;
    /// The leg's model.
    fn chain(&self) -> &PlanarChain<N>;
    /// Its clinical limits (deg).
    fn limits(&self) -> &ClinicalLimits;
    /// Per joint, what sets its limits.
    fn sources(&self) -> &[String];
    /// Per joint, its clinical motion ("hip flexion", ...).
    fn motions(&self) -> Vec<String>;
    /// Per joint, its name for its torque ("hip", "prosthetic knee", ...).
    fn joint_names(&self) -> Vec<String>;
    /// The rehab section.
    fn spec(&self) -> &RehabSpec;
    /// Kick period (s).
    fn period(&self) -> f64;
    /// Solve one round with the limits backed off by `backoff`, from
    /// `start` (else the leg's guess), in at most `budget` SQP iterations
    /// if given (else the problem's limit).
    fn solve(
        &self,
        kind: ScheduleKind,
        backoff: &Backoff,
        start: Option<Vec<f64>>,
        budget: Option<usize>,
        say: Say,
    ) -> LegSolve<N, Self::Extra>;
    /// The NLP a solve was solved on.
    fn nlp<'e>(&self, extra: &'e Self::Extra) -> &'e CollocationNlp<N>;
    /// The optimiser's own check of the mesh solution: `(safe, reason)`.
    fn check(
        &self,
        solve: &LegSolve<N, Self::Extra>,
        backoff: &Backoff,
    ) -> Result<(bool, String), RehabError>;
    /// Why no kick was found, for an infeasible solve.
    fn infeasible_reason(&self, kind: ScheduleKind, solve: &LegSolve<N, Self::Extra>) -> String;
}

/// One designed schedule of a leg.
pub struct Designed<const N: usize, E> {
    /// What summary.md and solution.json say of it.
    pub report: ScheduleReport,
    /// The last round's solve.
    pub solve: LegSolve<N, E>,
    /// The prescribed schedule replayed for the report (none for the
    /// reference).
    pub replay: Option<PrescribedReplay>,
}

/// One designed leg: the prescribed schedule and the reference.
pub struct DesignedLeg<const N: usize, E> {
    /// The leg's verdict and both schedules' reports.
    pub report: LegReport,
    /// The prescribed schedule.
    pub prescribed: Designed<N, E>,
    /// The free optimum.
    pub reference: Designed<N, E>,
}

/// Design a leg: the free optimum from the guess; the prescribed schedule
/// from the guess, and if that does not converge from the free optimum
/// (measured: rehab_hip's healthy leg ends at a local minimum of the
/// violation after 15 iterations from the guess and converges in 17 from
/// the free optimum; rehab_knee's healthy leg is the other way round, 291
/// iterations from the guess, over 800 from the free optimum). The leg's
/// verdict is the prescribed schedule's.
pub fn design_leg<const N: usize, const D: usize, L: LegDesign<N, D>>(
    leg: &L,
    say: Say,
) -> Result<DesignedLeg<N, L::Extra>, RehabError> {
    let reference = design::<N, D, L>(leg, ScheduleKind::Reference, None, say)?;
    let mut prescribed = design::<N, D, L>(leg, ScheduleKind::Prescribed, None, say)?;
    if prescribed.report.status != SqpStatus::Converged {
        let first = prescribed.report.clone();
        let start = Some(reference.solve.r.x.clone());
        prescribed = design::<N, D, L>(leg, ScheduleKind::Prescribed, start, say)?;
        prescribed.report.count_earlier_attempt(&first);
    }
    let mut limit_sources: [String; NSEG] = Default::default();
    for (i, s) in leg.sources().iter().enumerate() {
        limit_sources[i] = s.clone();
    }
    let spec = leg.spec();
    let report = LegReport {
        role: leg.role(),
        side: match leg.role() {
            Role::Operated => spec.operated_side,
            Role::Healthy => spec.operated_side.other(),
        },
        allowed: *leg.limits(),
        limit_sources,
        segments: N,
        safe: prescribed.report.safe,
        reason: prescribed.report.reasons.join("; "),
        prescribed: prescribed.report.clone(),
        reference: reference.report.clone(),
    };
    Ok(DesignedLeg {
        report,
        prescribed,
        reference,
    })
}

/// The last round of a schedule's design.
struct Round<const N: usize, E> {
    solve: LegSolve<N, E>,
    law: TorqueLaw<N>,
    cosine: Option<CosineTorque<N>>,
    x0: (SVector<f64, N>, SVector<f64, N>),
    mc: MonteCarlo,
}

/// What the design of a schedule took, over its rounds.
struct Effort {
    solves: Vec<usize>,
    seconds: f64,
    rounds: usize,
    backoff: Backoff,
}

/// Design one schedule of one leg (with robust back-off rounds for the
/// prescribed one), replay it and run the Monte Carlo.
fn design<const N: usize, const D: usize, L: LegDesign<N, D>>(
    leg: &L,
    kind: ScheduleKind,
    start: Option<Vec<f64>>,
    say: Say,
) -> Result<Designed<N, L::Extra>, RehabError> {
    let (spec, period) = (leg.spec(), leg.period());
    let u = &spec.uncertainty;
    let clinical = clinical_bounds::<N>(leg.limits());
    let omega = 2.0 * PI / period;
    let what = format!("{} leg, {}", role_name(leg.role()), kind.label());
    let mut backoff: Backoff = [[0.0; 2]; NSEG];
    let (mut rounds, mut solves, mut seconds) = (0usize, Vec::new(), 0.0f64);
    let mut previous = start;
    loop {
        say(format!("{what}: solving (round {})", rounds + 1));
        let round_say = |m: String| say(format!("{what}: {m}"));
        let solve = solve_round(leg, kind, &backoff, previous.take(), rounds > 0, &round_say);
        solves.extend_from_slice(&solve.solves);
        seconds += solve.seconds;
        let nlp = leg.nlp(&solve.extra);
        // the torques lie in span{1, cos, sin}: the weighted fit is exact
        let cosine = (kind == ScheduleKind::Prescribed).then(|| {
            fit_mean_and_first_harmonic(&nlp.times, &nlp.weights, &solve.mesh.values, omega)
        });
        let law = match &cosine {
            Some(c) => TorqueLaw::Cosine(c.clone()),
            None => TorqueLaw::Table(repeat_table(&solve.mesh, period, u.cycles)),
        };
        let x0 = state::<N>(&solve.r.x, 0);
        let mc = monte_carlo_n::<N, D>(leg.chain(), &law, x0, period, u, &clinical, &mut |k| {
            say(format!("{what}: Monte Carlo {k}/{}", u.samples))
        });
        if let Some(b) = robust_round(spec, kind, &solve.r, rounds, leg.limits(), &mc, &backoff) {
            backoff = b;
            rounds += 1;
            previous = Some(solve.r.x.clone());
            continue;
        }
        let round = Round {
            solve,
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
        return finish::<N, D, L>(leg, kind, round, effort);
    }
}

/// A back-off round started from the last round's solution gets this many
/// SQP iterations before it starts again from the guess (measured: the warm
/// starts that converge take 20-60; rehab_knee_programme's week 3, operated
/// leg, third round, cycled for all 800 from the second round's solution and
/// converged in 20 from the guess; a taught rehab_knee at 1 Hz likewise, 800
/// then 26).
pub const WARM_START_BUDGET: usize = 150;

/// One round's solve from `start`; in a back-off round (`back_off`) whose
/// start, the last round's solution, does not lead to convergence within
/// [`WARM_START_BUDGET`] iterations, again from the leg's guess with the full
/// budget, that solve kept. The returned solve's `solves` and `seconds`
/// count both.
fn solve_round<const N: usize, const D: usize, L: LegDesign<N, D>>(
    leg: &L,
    kind: ScheduleKind,
    backoff: &Backoff,
    start: Option<Vec<f64>>,
    back_off: bool,
    say: Say,
) -> LegSolve<N, L::Extra> {
    let warm = back_off && start.is_some();
    let budget = warm.then_some(WARM_START_BUDGET);
    let first = leg.solve(kind, backoff, start, budget, say);
    if !warm || first.r.status == SqpStatus::Converged {
        return first;
    }
    say("starting again from the guess".into());
    let mut fresh = leg.solve(kind, backoff, None, None, say);
    fresh.solves = [first.solves.as_slice(), fresh.solves.as_slice()].concat();
    fresh.seconds += first.seconds;
    fresh
}

/// Replay the last round nominally, check it and write its report.
fn finish<const N: usize, const D: usize, L: LegDesign<N, D>>(
    leg: &L,
    kind: ScheduleKind,
    round: Round<N, L::Extra>,
    effort: Effort,
) -> Result<Designed<N, L::Extra>, RehabError> {
    let (spec, period) = (leg.spec(), leg.period());
    let u = &spec.uncertainty;
    let Round {
        solve,
        law,
        cosine,
        x0,
        mc,
    } = round;
    let clinical = clinical_bounds::<N>(leg.limits());
    let nominal = replay_n::<N, D>(leg.chain(), &law, x0, period, u.cycles, &clinical)?;
    let (verification_safe, verification_reason) = leg.check(&solve, &effort.backoff)?;
    let replay = match &cosine {
        Some(c) => Some(prescribed_replay::<N, D, L>(leg, c, x0, &mc)?),
        None => None,
    };
    let nlp = leg.nlp(&solve.extra);
    let mut report = ScheduleReport {
        label: kind.label().to_string(),
        status: solve.r.status,
        message: solve.r.message.clone(),
        iterations: effort.solves.iter().sum(),
        solve_iterations: effort.solves,
        solve_seconds: effort.seconds,
        objective: solve.r.objective,
        robust_rounds: effort.rounds,
        margin_deg: spec.margin_deg,
        backoff_deg: effort.backoff[..N].to_vec(),
        peak_torque: (0..N)
            .map(|i| {
                solve
                    .mesh
                    .values
                    .iter()
                    .map(|v| v[i].abs())
                    .fold(0.0, f64::max)
            })
            .collect(),
        joint_names: leg.joint_names(),
        mean_power: nlp.mean_power(&solve.r.x),
        mean_thrust: nlp.mean_thrust(&solve.r.x),
        verification_safe,
        verification_reason,
        joints: joint_checks_named(leg.limits(), leg.sources(), &leg.motions(), &nominal, &mc),
        nominal,
        monte_carlo: mc,
        cosine: cosine.map(|c| CosineLaw {
            amplitude: c.amplitude.iter().copied().collect(),
            delay: c.delay.iter().copied().collect(),
            offset: c.offset.iter().copied().collect(),
            omega: 2.0 * PI / period,
        }),
        safe: false,
        reasons: vec![],
    };
    report.reasons = report.find_reasons();
    if solve.r.status == SqpStatus::Infeasible {
        report.reasons[0] = leg.infeasible_reason(kind, &solve);
    }
    report.safe = report.reasons.is_empty();
    Ok(Designed {
        report,
        solve,
        replay,
    })
}

/// The prescribed law `c` replayed on the nominal leg over the cycles the
/// report shows, with the Monte Carlo's envelope.
fn prescribed_replay<const N: usize, const D: usize, L: LegDesign<N, D>>(
    leg: &L,
    c: &CosineTorque<N>,
    x0: (SVector<f64, N>, SVector<f64, N>),
    mc: &MonteCarlo,
) -> Result<PrescribedReplay, RehabError> {
    let law = TorqueLaw::Cosine(c.clone());
    let cycles = shown_cycles(&leg.spec().uncertainty);
    let trace = replay_trace::<N, D>(leg.chain(), &law, x0, leg.period(), cycles)
        .map_err(RehabError::Replay)?;
    let column = |v: &SVector<f64, N>| v.iter().copied().collect::<Vec<f64>>();
    Ok(PrescribedReplay {
        trace,
        envelope: mc.envelope.clone(),
        law: [column(&c.offset), column(&c.amplitude), column(&c.delay)],
        start: (column(&x0.0), column(&x0.1)),
    })
}

/// The back-off of the next robust round, if the schedule gets one: only
/// the prescribed schedule, with `robust` on, converged, crossed by some
/// Monte Carlo sample (none failing), within [`MAX_ROBUST_ROUNDS`], and
/// only while the shrunk limits still leave a range inside the margin.
fn robust_round(
    spec: &RehabSpec,
    kind: ScheduleKind,
    r: &SqpResult,
    rounds: usize,
    limits: &ClinicalLimits,
    mc: &MonteCarlo,
    now: &Backoff,
) -> Option<Backoff> {
    if kind != ScheduleKind::Prescribed
        || !spec.robust
        || r.status != SqpStatus::Converged
        || mc.safe
        || rounds >= MAX_ROBUST_ROUNDS
        || mc.failed_samples > 0
    {
        return None;
    }
    more_backoff(limits, mc, now).filter(|b| limits.shrunk(b).to_bounds(spec.margin_deg).is_ok())
}

/// The back-off after a Monte Carlo: each floor or ceiling some sample
/// crosses moves in by the crossing plus [`BACKOFF_CLEARANCE_DEG`]; `None`
/// if none is crossed.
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
                b[i][k] += over + BACKOFF_CLEARANCE_DEG;
                any = true;
            }
        }
    }
    any.then_some(b)
}

/// The clinical limits of a leg as relative-angle bounds without margin.
pub fn clinical_bounds<const N: usize>(limits: &ClinicalLimits) -> Bounds<N> {
    let b = limits
        .to_bounds(0.0)
        .expect("a non-empty range stays non-empty without margin");
    Bounds {
        lower: SVector::from_fn(|i, _| b.lower[i]),
        upper: SVector::from_fn(|i, _| b.upper[i]),
    }
}

/// The state `(phi, phi')` of collocation point `p`.
pub fn state<const N: usize>(x: &[f64], p: usize) -> (SVector<f64, N>, SVector<f64, N>) {
    let var = Layout::<N>::var;
    (
        SVector::from_fn(|i, _| x[var(p, Layout::<N>::PHI, i)]),
        SVector::from_fn(|i, _| x[var(p, Layout::<N>::W, i)]),
    )
}
