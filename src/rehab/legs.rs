//! The two kinds of leg the design loop designs: the four-segment leg
//! (its problem an optimize problem, transcribed and solved as any, with
//! the robust multi-scenario solve) and the amputated leg at its own
//! segment count (its collocation NLP built directly).

use super::design::{state, LegDesign, LegSolve, Say};
use super::problem::{four_segment_ocp, AmputatedLeg, Backoff, ScheduleKind};
use super::robust::replay_n;
use super::scenarios::solve_scenarios;
use super::strength::LegLoad;
use super::RehabError;
use crate::clinic::protocol::{ClinicalLimits, MOTIONS};
use crate::clinic::Role;
use crate::model::amputee::INTACT_JOINTS;
use crate::model::{PlanarChain, NSEG};
use crate::ocp::{Bounds, ControlProblem};
use crate::record::{solution_record, solve, Solution};
use crate::safety::schedule;
use crate::spec::ocp::{SolverSpec, VerificationSpec};
use crate::spec::rehab::{RehabSetup, RehabSpec};
use crate::sqp::{SqpResult, SqpStatus};
use crate::torque::{TableTorque, TorqueLaw};
use crate::transcription::nlp::CollocationNlp;
use crate::transcription::{transcribe, Layout, Transcribed};
use nalgebra::SVector;
use std::f64::consts::PI;

/// A four-segment leg of a rehab run: the operated one under the
/// protocol, or the healthy one.
pub struct FourSegmentLeg<'a> {
    setup: &'a RehabSetup,
    role: Role,
    sources: Vec<String>,
    load: LegLoad,
}

impl<'a> FourSegmentLeg<'a> {
    /// The leg of `role` in `setup`, designed for half the target thrust
    /// within the problem's torque caps.
    pub fn new(setup: &'a RehabSetup, role: Role) -> Self {
        let sources = setup.plan.limit_sources[index(role)].to_vec();
        Self {
            setup,
            role,
            sources,
            load: LegLoad {
                thrust: setup.spec.target_thrust / 2.0,
                torque: None,
                hip_arc: setup.spec.kick.hip_arc,
            },
        }
    }

    /// The same leg designed for `load` (its own thrust, tighter torques).
    pub fn with_load(mut self, load: LegLoad) -> Self {
        self.load = load;
        self
    }
}

/// Steps of the swimming speed by which a kick in an oncoming flow is
/// reached from still water ([`FourSegmentLeg::flow_continuation`]).
const FLOW_STEPS: usize = 4;

impl FourSegmentLeg<'_> {
    /// In an oncoming flow, a start for `ocp`: the kick solved in still water
    /// from the guess, then at `FLOW_STEPS - 1` rising fractions of the speed,
    /// each from the last, as far as they converge (measured: from the
    /// guess, the kick at 0.5 m/s ended at a motionless leg, locally
    /// infeasible). With its iterations per solve and seconds; `None` in still
    /// water or if the still-water kick does not converge.
    fn flow_continuation(
        &self,
        ocp: &ControlProblem,
        say: Say,
    ) -> (Option<Vec<f64>>, Vec<usize>, f64) {
        let speed = self
            .setup
            .chain
            .water
            .as_ref()
            .map_or(0.0, |w| w.settings.swimming_speed);
        let (mut x, mut solves, mut seconds) = (None, vec![], 0.0);
        if speed == 0.0 {
            return (x, solves, seconds);
        }
        for k in 0..FLOW_STEPS {
            let v = speed * k as f64 / FLOW_STEPS as f64;
            say(format!("starting from the kick at {v:.2} m/s"));
            let mut chain = self.setup.chain.clone();
            chain.water = chain.water.map(|w| w.with_swimming_speed(v));
            let mut t = transcribe(ocp, chain);
            if let Some(x0) = x.take() {
                t.x0 = x0;
            }
            let r = solve(&t);
            solves.push(r.iterations);
            seconds += r.seconds;
            if r.status != SqpStatus::Converged {
                x = (k > 0).then_some(t.x0);
                break;
            }
            x = Some(r.x);
        }
        (x, solves, seconds)
    }
}

/// The plan's index of a leg: operated first.
fn index(role: Role) -> usize {
    match role {
        Role::Operated => 0,
        Role::Healthy => 1,
    }
}

/// What a four-segment solve leaves for the leg's output files.
pub struct FourSegmentRound {
    /// The round's problem (limits with its back-off).
    pub ocp: ControlProblem,
    /// Its transcription.
    pub transcribed: Transcribed,
    /// The solution record (solution.json's contract fields).
    pub solution: Solution,
}

impl LegDesign<NSEG, { 2 * NSEG + 3 }> for FourSegmentLeg<'_> {
    type Extra = FourSegmentRound;

    fn role(&self) -> Role {
        self.role
    }

    fn chain(&self) -> &PlanarChain<NSEG> {
        &self.setup.chain
    }

    fn limits(&self) -> &ClinicalLimits {
        &self.setup.plan.ranges[index(self.role)]
    }

    fn sources(&self) -> &[String] {
        &self.sources
    }

    fn motions(&self) -> Vec<String> {
        MOTIONS.iter().map(|m| m.to_string()).collect()
    }

    fn joint_names(&self) -> Vec<String> {
        INTACT_JOINTS.iter().map(|n| n.to_string()).collect()
    }

    fn spec(&self) -> &RehabSpec {
        &self.setup.spec
    }

    fn period(&self) -> f64 {
        self.setup.plan.period
    }

    fn solve(
        &self,
        kind: ScheduleKind,
        backoff: &Backoff,
        start: Option<Vec<f64>>,
        budget: Option<usize>,
        say: Say,
    ) -> LegSolve<NSEG, FourSegmentRound> {
        let (spec, plan) = (&self.setup.spec, &self.setup.plan);
        let mut ocp = four_segment_ocp(spec, plan, self.role, backoff);
        // a kick at the wall sized by its hip arc has no thrust row
        let sized = spec.sized_hip_arc().is_some();
        ocp.cycle.min_mean_thrust = (!sized).then_some(self.load.thrust);
        if let Some(b) = self.load.torque {
            ocp.limits.torque = b;
        }
        if let Some(arc) = self.load.hip_arc {
            let row = super::aims::hip_arc_row(arc, spec.margin_deg, spec.intervals);
            ocp.angle_rows.push(row);
        }
        if kind == ScheduleKind::Prescribed {
            ocp.harmonic_torques = Some(2.0 * PI / plan.period);
        }
        let (start, mut solves, mut seconds) = match start {
            Some(x) => (Some(x), vec![], 0.0),
            None => self.flow_continuation(&ocp, say),
        };
        let mut t = transcribe(&ocp, self.setup.chain.clone());
        if let Some(x) = start {
            t.x0 = x;
        }
        if let Some(n) = budget {
            t.settings.max_iterations = t.settings.max_iterations.min(n);
        }
        let mut r = solve(&t);
        solves.push(r.iterations);
        seconds += r.seconds;
        if spec.scenarios > 0 && r.status == SqpStatus::Converged {
            say(format!("{} scenarios at once", spec.scenarios + 1));
            let (rs, n) = solve_scenarios(self.setup, &ocp, &r.x);
            solves.push(n);
            seconds += rs.seconds;
            r = rs;
        }
        let solution = solution_record(&t, &r, ocp.verification.tolerance);
        let mesh = schedule(&t.nlp, t.scheme.as_ref(), &r.x);
        LegSolve {
            r,
            mesh,
            solves,
            seconds,
            extra: FourSegmentRound {
                ocp,
                transcribed: t,
                solution,
            },
        }
    }

    fn nlp<'e>(&self, extra: &'e FourSegmentRound) -> &'e CollocationNlp<NSEG> {
        &extra.transcribed.nlp
    }

    fn check(
        &self,
        solve: &LegSolve<NSEG, FourSegmentRound>,
        _backoff: &Backoff,
    ) -> Result<(bool, String), RehabError> {
        let v = &solve.extra.solution.verification;
        Ok((v.safe, v.reason.clone()))
    }

    fn infeasible_reason(
        &self,
        kind: ScheduleKind,
        solve: &LegSolve<NSEG, FourSegmentRound>,
    ) -> String {
        let starts = if kind == ScheduleKind::Prescribed {
            "from the guess and from the free optimum"
        } else {
            "from the guess"
        };
        let FourSegmentRound {
            transcribed: t,
            solution: sol,
            ..
        } = &solve.extra;
        let asked = match self.load.hip_arc {
            Some(arc) if self.setup.spec.sized_hip_arc().is_some() => {
                format!("a hip arc of {arc:.0} deg")
            }
            _ => format!("{:.2} N thrust", self.load.thrust),
        };
        format!(
            "no feasible kick found at {asked} for this leg{} ({starts}): the closest the solver got gives {:.2} N with {} reached ({})",
            if self.load.torque.is_some() { " within its strength" } else { "" },
            sol.mean_thrust.unwrap_or(0.0),
            binding_limits(&self.setup.chain, &t.limits.relative, &sol.phi),
            solve.r.message
        )
    }
}

/// A mesh solution touches a limit within this much (rad).
const BINDING_TOLERANCE: f64 = 1e-4;

/// The joint limits a mesh solution touches (within [`BINDING_TOLERANCE`]), in words.
fn binding_limits(chain: &PlanarChain<NSEG>, b: &Bounds, phi: &[[f64; NSEG]]) -> String {
    let mut hit = Vec::new();
    for (i, name) in MOTIONS.iter().enumerate() {
        let q: Vec<f64> = phi
            .iter()
            .map(|p| chain.relative_angles(&(*p).into())[i])
            .collect();
        let lo = q
            .iter()
            .any(|&v| b.lower[i].is_finite() && v <= b.lower[i] + BINDING_TOLERANCE);
        let hi = q
            .iter()
            .any(|&v| b.upper[i].is_finite() && v >= b.upper[i] - BINDING_TOLERANCE);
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

impl<const N: usize, const D: usize> LegDesign<N, D> for AmputatedLeg<'_, N, D> {
    type Extra = CollocationNlp<N>;

    fn role(&self) -> Role {
        Role::Operated
    }

    fn chain(&self) -> &PlanarChain<N> {
        &self.chain
    }

    fn limits(&self) -> &ClinicalLimits {
        &self.limits
    }

    fn sources(&self) -> &[String] {
        &self.sources
    }

    fn motions(&self) -> Vec<String> {
        self.motions.clone()
    }

    fn joint_names(&self) -> Vec<String> {
        self.setup.leg.joint_names()
    }

    fn spec(&self) -> &RehabSpec {
        &self.setup.rehab.spec
    }

    fn period(&self) -> f64 {
        self.setup.rehab.plan.period
    }

    fn solve(
        &self,
        kind: ScheduleKind,
        backoff: &Backoff,
        start: Option<Vec<f64>>,
        budget: Option<usize>,
        _say: Say,
    ) -> LegSolve<N, CollocationNlp<N>> {
        let s = &self.setup.rehab.spec;
        let settings = SolverSpec {
            max_iterations: budget.map_or(s.max_iterations, |n| n.min(s.max_iterations)),
            hessian: s
                .amputee
                .as_ref()
                .and_then(|a| a.hessian)
                .unwrap_or(s.hessian),
            ..Default::default()
        }
        .settings();
        let nlp = self.nlp(kind, backoff);
        let x0 = start.unwrap_or_else(|| self.guess(&nlp));
        let t0 = std::time::Instant::now();
        let r = crate::sqp::solve(&nlp, x0, &settings);
        let seconds = t0.elapsed().as_secs_f64();
        let mesh = mesh_table(&nlp, s.transcription, &r.x);
        LegSolve {
            solves: vec![r.iterations],
            r,
            mesh,
            seconds,
            extra: nlp,
        }
    }

    fn nlp<'e>(&self, extra: &'e CollocationNlp<N>) -> &'e CollocationNlp<N> {
        extra
    }

    fn check(
        &self,
        solve: &LegSolve<N, CollocationNlp<N>>,
        backoff: &Backoff,
    ) -> Result<(bool, String), RehabError> {
        Ok(check_one_cycle::<N, D>(
            self,
            &solve.extra,
            &solve.mesh,
            &solve.r,
            backoff,
        ))
    }

    fn infeasible_reason(
        &self,
        _kind: ScheduleKind,
        solve: &LegSolve<N, CollocationNlp<N>>,
    ) -> String {
        format!(
            "no feasible kick found at {:.2} N thrust for the amputated leg: the closest the solver got gives {:.2} N ({})",
            self.setup.rehab.spec.target_thrust / 2.0,
            solve.extra.mean_thrust(&solve.r.x),
            solve.r.message
        )
    }
}

/// The optimiser's own check of an amputated leg's mesh solution: its
/// torque table, interpolated like the scheme, re-simulated for one cycle
/// against the limits with margin and back-off (the tolerance of
/// `optimize`), and periodic; `(safe, reason)`.
fn check_one_cycle<const N: usize, const D: usize>(
    leg: &AmputatedLeg<N, D>,
    nlp: &CollocationNlp<N>,
    mesh: &TableTorque<N>,
    r: &SqpResult,
    backoff: &Backoff,
) -> (bool, String) {
    let s = &leg.setup.rehab.spec;
    let tol = VerificationSpec::default().tolerance;
    if r.status != SqpStatus::Converged {
        return (false, "the solver did not converge".into());
    }
    let b = leg.bounds(Some((s.margin_deg, backoff)));
    let law = TorqueLaw::Table(mesh.clone());
    let period = leg.setup.rehab.plan.period;
    let one = replay_n::<N, D>(&nlp.chain, &law, state::<N>(&r.x, 0), period, 1, &b)
        .map(|r| r.max_crossing);
    match one {
        Err(e) => (false, format!("re-simulation failed: {e}")),
        Ok(crossing) if crossing > tol => (
            false,
            format!(
                "re-simulated motion crosses a limit by {crossing:.3e} rad (tolerance {tol:.1e})"
            ),
        ),
        Ok(_) => (true, String::new()),
    }
}

/// The mesh torques as a table, interpolated like the scheme.
fn mesh_table<const N: usize>(
    nlp: &CollocationNlp<N>,
    scheme: crate::ocp::Scheme,
    x: &[f64],
) -> TableTorque<N> {
    TableTorque {
        times: nlp.times.clone(),
        values: (0..nlp.num_points())
            .map(|p| SVector::from_fn(|i, _| x[Layout::<N>::var(p, Layout::<N>::TAU, i)]))
            .collect(),
        interpolation: crate::transcription::scheme(scheme).interpolation(),
    }
}
