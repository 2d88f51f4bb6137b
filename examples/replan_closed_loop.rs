//! Closed-loop re-planning of the freestyle kick design
//! (`problems/kick_freestyle_design.json`) under a disturbance:
//! `cargo run --release --example replan_closed_loop -- [OUT_DIR] [CYCLES] [JUMP]`.
//!
//! The plant is the leg of the problem simulated by RK4 (1 ms steps) under
//! the planned torques, one cycle after another. Halfway through cycle 2 an
//! impulsive disturbance makes the thigh's rate jump by JUMP rad/s (default
//! 1.5). Open loop, the leg is driven by the nominal (periodic) plan every
//! cycle. Re-planned, the state measured at the start of each cycle seeds a
//! one-cycle plan back onto the nominal orbit: the problem's limits and least
//! mean thrust, its initial state pinned to the measured one (its joint
//! angles clamped into the joint limits) and its final
//! state to the nominal start, solved by the real-time iteration from the
//! nominal plan ([`swimleg::record::replan`], at most 10 QPs); a re-plan
//! that does not converge is not used (the nominal plan drives that cycle).
//! Per cycle it prints the tracking error of both runs (the largest angle
//! difference from the nominal collocation trajectory over the cycle, and
//! at the cycle's end from the nominal start, degrees) and the re-plan's
//! QPs, status and time, and writes OUT_DIR/tracking_error.svg (default
//! results/replan_closed_loop/).

use nalgebra::SVector;
use std::path::{Path, PathBuf};
use std::time::Instant;
use swimleg::model::{PlanarChain, NSEG};
use swimleg::ocp::{Guess, SolutionTrajectory};
use swimleg::record::{mesh_rows, replan, solve};
use swimleg::safety::schedule;
use swimleg::simulate::{output_times, simulate, Method};
use swimleg::spec::ocp::{transcribe, BoundarySpec, OcpSpec};
use swimleg::spec::problem::parse;
use swimleg::sqp::SqpStatus;
use swimleg::torque::TorqueLaw;
use swimleg::transcription::Transcribed;

/// A state `(phi, dphi)`.
type State = (SVector<f64, NSEG>, SVector<f64, NSEG>);

/// RK4 step of the plant (s).
const STEP: f64 = 1e-3;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let out = PathBuf::from(
        args.get(1)
            .map(String::as_str)
            .unwrap_or("results/replan_closed_loop"),
    );
    let cycles: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(8);
    let jump: f64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1.5);
    let file = Path::new("problems/kick_freestyle_design.json");
    let text = std::fs::read_to_string(file).expect("run from the repository root");
    let p = parse(file, &text).expect("the shipped problem parses");
    let spec = p.optimize.clone().expect("an optimize problem");
    let chain = p.chain(file).expect("its leg");
    let nominal_t = transcribe(&spec, file, chain.clone()).expect("transcribes");
    let nominal = solve(&nominal_t);
    assert_eq!(nominal.status, SqpStatus::Converged, "{}", nominal.message);
    let rows = mesh_rows(&nominal_t, &nominal.x);
    let reference = SolutionTrajectory {
        time: nominal_t.nlp.times.clone(),
        phi: rows.phi,
        dphi: rows.dphi,
        torque: rows.torque,
        ddphi: Some(rows.ddphi),
    };
    let period = spec.duration;
    let start: State = (reference.phi[0].into(), reference.dphi[0].into());
    let nominal_law = TorqueLaw::Table(schedule(
        &nominal_t.nlp,
        nominal_t.scheme.as_ref(),
        &nominal.x,
    ));
    let plant = Plant {
        chain: &nominal_t.nlp.chain,
        convention: nominal_t.nlp.convention,
        period,
        reference: &reference,
        jump,
    };
    println!(
        "kick design N = {}, period {period} s, J {:.4}; thigh-rate jump {jump} rad/s halfway through cycle 2",
        spec.intervals, nominal.objective
    );
    println!("cycle  largest error deg: open loop  re-planned   at the cycle's end: open loop  re-planned   re-plan QPs  status          ms");
    let (mut open, mut closed) = (start, start);
    let (mut open_err, mut closed_err) = (Vec::new(), Vec::new());
    let (mut open_end, mut closed_end) = (Vec::new(), Vec::new());
    let end_error = |x: &State| (x.0 - start.0).amax().to_degrees();
    for k in 1..=cycles {
        let (x, e) = plant.cycle(&nominal_law, open, k == 2);
        open = x;
        open_err.push(e);
        open_end.push(end_error(&open));
        let clock = Instant::now();
        let plan = return_plan(&spec, file, chain.clone(), &reference, closed, start);
        let ms = clock.elapsed().as_secs_f64() * 1e3;
        let (law, qps, status) = match &plan {
            Some((t, r)) if r.status == SqpStatus::Converged => (
                TorqueLaw::Table(schedule(&t.nlp, t.scheme.as_ref(), &r.x)),
                r.iterations,
                r.status.to_string(),
            ),
            Some((_, r)) => (
                nominal_law.clone(),
                r.iterations,
                format!("{} (nominal used)", r.status),
            ),
            None => (nominal_law.clone(), 0, "no plan (nominal used)".into()),
        };
        let (x, e) = plant.cycle(&law, closed, k == 2);
        closed = x;
        closed_err.push(e);
        closed_end.push(end_error(&closed));
        println!(
            "{k:>5}  {:>29.3}  {:>10.3}  {:>29.3}  {:>10.3}  {qps:>12}  {status:<14}  {ms:>6.1}",
            open_err[k - 1],
            closed_err[k - 1],
            open_end[k - 1],
            closed_end[k - 1]
        );
    }
    let index: Vec<f64> = (1..=cycles).map(|k| k as f64).collect();
    let path = out.join("tracking_error.svg");
    swimleg::plot::line_plot(
        &path,
        "kick design under a disturbance: tracking error per cycle",
        "cycle",
        "angle error from the nominal kick (deg)",
        &[
            swimleg::plot::Series {
                name: "open loop (nominal plan)",
                x: &index,
                y: &open_err,
            },
            swimleg::plot::Series {
                name: "re-planned each cycle (real-time iteration)",
                x: &index,
                y: &closed_err,
            },
            swimleg::plot::Series {
                name: "open loop, at the cycle's end",
                x: &index,
                y: &open_end,
            },
            swimleg::plot::Series {
                name: "re-planned, at the cycle's end",
                x: &index,
                y: &closed_end,
            },
        ],
        &[],
    )
    .expect("the figure is written");
    println!("figure         {}", path.display());
}

/// The simulated leg and what its cycles are measured against.
struct Plant<'a> {
    chain: &'a PlanarChain<NSEG>,
    convention: swimleg::model::TorqueConvention,
    period: f64,
    reference: &'a SolutionTrajectory,
    jump: f64,
}

impl Plant<'_> {
    /// One cycle under `law` from `x0` (with the disturbance halfway when
    /// `disturbed`): the end state and the largest angle error (deg) from
    /// the reference.
    fn cycle(&self, law: &TorqueLaw<NSEG>, x0: State, disturbed: bool) -> (State, f64) {
        let half = 0.5 * self.period;
        let (x_half, e1) = self.piece(law, x0, 0.0, half);
        let mut x_half = x_half;
        if disturbed {
            x_half.1[0] += self.jump;
        }
        let (x1, e2) = self.piece(law, x_half, half, self.period);
        (x1, e1.max(e2))
    }

    /// RK4 from `x0` at `t0` to `t1`: the end state and the largest angle
    /// error (deg) at the 1 ms samples.
    fn piece(&self, law: &TorqueLaw<NSEG>, x0: State, t0: f64, t1: f64) -> (State, f64) {
        let t_out = output_times(t0, t1, STEP);
        let tr = simulate::<NSEG, { 2 * NSEG }>(
            self.chain,
            law,
            self.convention,
            t0,
            x0.0,
            x0.1,
            &t_out,
            Method::Rk4 { step: STEP },
        )
        .expect("the plant integrates");
        let err =
            tr.t.iter()
                .zip(&tr.phi)
                .map(|(&t, phi)| {
                    let r = self.reference.interpolate(t).0;
                    (SVector::<f64, NSEG>::from(*phi) - r).amax().to_degrees()
                })
                .fold(0.0, f64::max);
        let n = tr.t.len() - 1;
        ((tr.phi[n].into(), tr.dphi[n].into()), err)
    }
}

/// The angles `phi` with their joint angles clamped into the problem's
/// joint limits (a plan cannot start outside them; the nominal kick touches
/// them at its turning points, and the simulated leg passes them by round-off
/// or by a disturbance).
fn inside_limits(
    spec: &OcpSpec,
    file: &Path,
    chain: &PlanarChain<NSEG>,
    phi: SVector<f64, NSEG>,
) -> Option<SVector<f64, NSEG>> {
    let [relative, ..] = spec.all_bounds(file).ok()?;
    let q = chain.relative_angles(&phi);
    let q = SVector::<f64, NSEG>::from_fn(|i, _| q[i].clamp(relative.lower[i], relative.upper[i]));
    let mut out = q;
    out[0] += chain.pelvis_angle;
    for i in 1..NSEG {
        out[i] += out[i - 1];
    }
    Some(out)
}

/// The one-cycle plan from the measured state `x` back to the nominal
/// start `goal`, by the real-time iteration from the nominal plan; `None`
/// when the problem cannot be built.
fn return_plan(
    spec: &OcpSpec,
    file: &Path,
    chain: PlanarChain<NSEG>,
    nominal: &SolutionTrajectory,
    x: State,
    goal: State,
) -> Option<(Transcribed, swimleg::sqp::SqpResult)> {
    let pinned = |s: &State| BoundarySpec {
        phi: Some(s.0.iter().map(|&v| Some(v)).collect()),
        dphi: Some(s.1.iter().map(|&v| Some(v)).collect()),
    };
    let mut spec = spec.clone();
    spec.periodic = false;
    spec.initial_state = pinned(&(inside_limits(&spec, file, &chain, x.0)?, x.1));
    spec.final_state = pinned(&goal);
    let mut cp = spec
        .problem(file, &chain)
        .map_err(|e| eprintln!("no re-plan: {e}"))
        .ok()?;
    cp.initial_guess = Guess::Solution(nominal.clone());
    let t = swimleg::transcription::transcribe(&cp, chain);
    let r = replan(&t, None, 10);
    Some((t, r))
}
