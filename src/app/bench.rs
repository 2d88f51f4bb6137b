//! `optimize bench`: simulation throughput and (when available) solve times,
//! printed as a table or one JSON object.  The benchmark problems are
//! embedded, so it runs anywhere; the fit row is `fit_task::bench_b3`.
//! `optimize bench --problem FILE` times one optimize problem instead
//! ([`repeated_solve`]).

use super::kick_grid::{KICK_DESIGN, KICK_DESIGN_FILE};
use super::solution::solve;
use super::AppError;
use crate::integrate::{rk4_step, Dopri5Settings};
use crate::model::NSEG;
use crate::model::{presets, TorqueConvention};
use crate::simulate::{join, output_times, simulate, LegOde, Method};
use crate::spec::ocp::{transcribe, OcpSpec};
use crate::spec::problem::{Problem, Task};
use crate::spec::InputError;
use crate::sqp::SqpResult;
use crate::torque::{b3_truth_law, CosineTorque, TorqueLaw};
use nalgebra::SVector;
use serde::Serialize;
use std::f64::consts::{FRAC_PI_2, PI};
use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

/// Everything `bench` measures.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// RK4 steps per second, 4-link Model P under B3's torques.
    pub rk4_steps_per_second: f64,
    /// Nanoseconds per RK4 step.
    pub rk4_ns_per_step: f64,
    /// Wall seconds of B3's 10 s run with the adaptive integrator at rtol = atol = 1e-12.
    pub adaptive_b3_seconds: f64,
    /// Accepted adaptive steps of that run.
    pub adaptive_b3_steps: u64,
    /// Right-hand-side evaluations of that run.
    pub adaptive_b3_evaluations: u64,
    /// RK4 steps per second, Model W in water (added mass, drag) under W2's torques.
    pub rk4_water_steps_per_second: f64,
    /// Wall seconds of W2 (5 s) with the adaptive integrator at rtol = atol = 1e-12.
    pub adaptive_w2_seconds: f64,
    /// Accepted adaptive steps of that run.
    pub adaptive_w2_steps: u64,
    /// Group-RK4 steps per second of the 48-DOF full3d model (both adult
    /// legs in water, `problems/full3d_kick.json`).
    pub full3d_steps_per_second: f64,
    /// Wall seconds of that problem's 30 s flutter kick (best of three).
    pub full3d_kick_seconds: f64,
    /// RK4 steps of that run.
    pub full3d_kick_steps: u64,
    /// Its RK4 step (s).
    pub full3d_step: f64,
    /// Threads the independent work runs on (rayon): a rehab programme's
    /// weeks and a prescription's Monte Carlo envelope run in parallel.
    pub parallel_threads: usize,
    /// Collocation solves.
    pub solves: Vec<SolveRow>,
    /// Per-QP time of the structured QP against Clarabel's ([`qp_rows`]).
    pub qp_solvers: Vec<QpTimeRow>,
    /// Re-plans of the kick design after a change of its least thrust ([`replan_rows`]).
    pub replan: Vec<ReplanRow>,
    /// B3 parameter fit from the benchmark's start, against the scipy peer.
    pub fit_b3: Option<crate::app::fit_task::FitBenchRow>,
}

/// One optimisation benchmark row.
#[derive(Debug, Clone, Serialize)]
pub struct SolveRow {
    /// Benchmark name (B1, B2).
    pub problem: String,
    /// Scheme.
    pub transcription: String,
    /// Mesh intervals.
    pub intervals: usize,
    /// SQP iterations.
    pub iterations: usize,
    /// KKT factorisations: the QPs' interior-point iterations and the
    /// working-set factorisations ([`crate::sqp::factorizations`]).
    pub factorizations: u64,
    /// Solve wall time (s).
    pub solve_seconds: f64,
    /// Final objective.
    pub objective: f64,
    /// Solver status.
    pub status: crate::sqp::SqpStatus,
}

impl SolveRow {
    /// The row of one solve `r` of `problem` on `spec`'s mesh.
    fn of(problem: &str, spec: &OcpSpec, r: &SqpResult) -> Self {
        Self {
            problem: problem.to_string(),
            transcription: spec.transcription.name().to_string(),
            intervals: spec.intervals,
            iterations: r.iterations,
            factorizations: crate::sqp::factorizations(&r.history),
            solve_seconds: r.seconds,
            objective: r.objective,
            status: r.status,
        }
    }
}

/// One SQP run on the structured QP with every plain QP solved by
/// Clarabel too ([`crate::sqp::SqpSettings::check_structured_qps`]): the
/// two solvers' mean time per QP on the same QPs, at the SQP's tolerances.
#[derive(Debug, Clone, Serialize)]
pub struct QpTimeRow {
    /// Benchmark name (B1, B2, KICK).
    pub problem: String,
    /// Scheme.
    pub transcription: String,
    /// Mesh intervals.
    pub intervals: usize,
    /// SQP status of the run.
    pub status: crate::sqp::SqpStatus,
    /// QPs timed by both solvers.
    pub qps: usize,
    /// Mean wall time of the structured QP per QP (ms).
    pub structured_ms: f64,
    /// Mean wall time of Clarabel per QP (ms).
    pub clarabel_ms: f64,
    /// Largest relative difference of the QP objectives (both solved at
    /// the tight gap tolerance).
    pub objective_difference: f64,
    /// Largest relative difference of the steps (max norm).
    pub step_difference: f64,
    /// QPs left out of the comparison: a solve at the tight tolerance failed.
    pub tight_failures: usize,
    /// Structured QPs that failed in the run and went to Clarabel.
    pub fallbacks: usize,
}

/// The per-QP rows: B1 and B2 with both schemes at N = 100, and the kick
/// design on its own mesh.
pub fn qp_rows() -> Vec<QpTimeRow> {
    let mut out = Vec::new();
    let kick = ("KICK", KICK_DESIGN, None);
    let runs = BENCH_PROBLEMS
        .iter()
        .flat_map(|&(name, text)| {
            [
                crate::ocp::Scheme::HermiteSimpson,
                crate::ocp::Scheme::Trapezoidal,
            ]
            .map(|s| (name, text, Some((s, 100))))
        })
        .chain([kick]);
    for (name, text, mesh) in runs {
        let file = match name {
            "KICK" => Path::new(KICK_DESIGN_FILE).to_path_buf(),
            _ => Path::new("problems").join(format!("bench_{}.json", name.to_lowercase())),
        };
        if let Some(row) = qp_row(name, &file, text, mesh) {
            out.push(row);
        }
    }
    out
}

/// The per-QP row of one problem (on the mesh `mesh`, else its own).
fn qp_row(
    name: &str,
    file: &Path,
    text: &str,
    mesh: Option<(crate::ocp::Scheme, usize)>,
) -> Option<QpTimeRow> {
    let p = crate::spec::problem::parse(file, text).ok()?;
    let mut spec = p.optimize.clone()?;
    if let Some((scheme, n)) = mesh {
        spec.transcription = scheme;
        spec.intervals = n;
    }
    let t = transcribe(&spec, file, p.chain(file).ok()?).ok()?;
    let mut s = t.settings;
    s.qp_solver = crate::sqp::QpSolver::Structured;
    s.check_structured_qps = true;
    let r = crate::sqp::solve(&t.nlp, t.x0.clone(), &s);
    let c = r.qp.check?;
    let (ours, theirs) = c.seconds_per_qp();
    Some(QpTimeRow {
        problem: name.to_string(),
        transcription: spec.transcription.name().to_string(),
        intervals: spec.intervals,
        status: r.status,
        qps: c.qps,
        structured_ms: ours * 1e3,
        clarabel_ms: theirs * 1e3,
        objective_difference: c.objective,
        step_difference: c.step,
        tight_failures: c.failures,
        fallbacks: r.qp.fallbacks,
    })
}

/// The per-QP rows as a plain-text table.
pub fn qp_table(rows: &[QpTimeRow]) -> String {
    let mut s = String::from(
        "
QP solvers per QP (the same QPs of one SQP run on the structured QP)
",
    );
    s.push_str("  problem  scheme           N     QPs  structured ms  Clarabel ms  ratio   |dJ|     |dd|     tight fail  fallbacks  status
");
    for r in rows {
        s.push_str(&format!(
            "  {:<8} {:<16} {:>5} {:>6} {:>14.2} {:>12.2} {:>6.2}  {:>7.1e}  {:>7.1e}  {:>10} {:>10}  {}\n",
            r.problem,
            r.transcription,
            r.intervals,
            r.qps,
            r.structured_ms,
            r.clarabel_ms,
            r.structured_ms / r.clarabel_ms,
            r.objective_difference,
            r.step_difference,
            r.tight_failures,
            r.fallbacks,
            r.status
        ));
    }
    s
}

/// One re-plan row: the kick design solved at N intervals, then re-planned
/// ([`super::replan_task::replan`], the real-time iteration) after a
/// change of its least mean thrust, [`REPLAN_REPEATS`] times.
#[derive(Debug, Clone, Serialize)]
pub struct ReplanRow {
    /// Benchmark name (KICK).
    pub problem: String,
    /// Scheme.
    pub transcription: String,
    /// Mesh intervals.
    pub intervals: usize,
    /// The change: the least mean thrust's relative change (0.1: +10 %).
    pub thrust_change: f64,
    /// Median wall time of the re-plan (ms): from the previous solution to
    /// the new one, the changed problem's transcription included.
    pub median_ms: f64,
    /// Of it, the median transcription time (ms).
    pub transcribe_ms: f64,
    /// Re-plans timed.
    pub repeats: usize,
    /// QPs (SQP steps) the re-plan took.
    pub qps: usize,
    /// Of them, working-set Newton steps.
    pub newton_steps: usize,
    /// KKT factorisations of the re-plan ([`crate::sqp::factorizations`]).
    pub factorizations: u64,
    /// Whether the re-plan ended at a KKT point.
    pub converged: bool,
    /// Its J.
    pub objective: f64,
    /// The changed problem solved from scratch (its own initial guess): wall time (ms).
    pub full_solve_ms: f64,
    /// Its SQP iterations.
    pub full_iterations: usize,
    /// Its J.
    pub full_objective: f64,
}

/// Re-plans timed per row.
pub const REPLAN_REPEATS: usize = 11;

/// The re-plan rows: the kick design (Hermite-Simpson) at N = 25 and 50,
/// re-planned after a 10 % higher least mean thrust.
pub fn replan_rows() -> Vec<ReplanRow> {
    [25, 50]
        .into_iter()
        .filter_map(|n| replan_row(n, 0.1))
        .collect()
}

/// The re-plan row of the kick design at `n` intervals after the least
/// mean thrust's relative change `change`.
fn replan_row(n: usize, change: f64) -> Option<ReplanRow> {
    use super::replan_task::{newton_steps, previous_of, replan, Change};
    let file = Path::new(KICK_DESIGN_FILE);
    let mut p = crate::spec::problem::parse(file, KICK_DESIGN).ok()?;
    let spec = p.optimize.as_mut()?;
    spec.intervals = n;
    let thrust = spec.cycle.as_ref()?.min_mean_thrust? * (1.0 + change);
    let spec = spec.clone();
    let t = transcribe(&spec, file, p.chain(file).ok()?).ok()?;
    let previous = previous_of(&t, &solve(&t));
    let mut times = Vec::new();
    let mut transcribe_times = Vec::new();
    let mut last = None;
    for _ in 0..REPLAN_REPEATS {
        let r = replan(&p, file, (&previous, file), Change::Thrust(thrust), 10).ok()?;
        times.push(r.seconds * 1e3);
        transcribe_times.push(r.transcribe_seconds * 1e3);
        last = Some(r);
    }
    let r = last?;
    let full_t = transcribe(r.problem.optimize.as_ref()?, file, p.chain(file).ok()?).ok()?;
    let full = solve(&full_t);
    let s = &r.result;
    Some(ReplanRow {
        problem: "KICK".into(),
        transcription: spec.transcription.name().to_string(),
        intervals: n,
        thrust_change: change,
        median_ms: median(&times),
        transcribe_ms: median(&transcribe_times),
        repeats: REPLAN_REPEATS,
        qps: s.iterations,
        newton_steps: newton_steps(s),
        factorizations: crate::sqp::factorizations(&s.history),
        converged: s.status == crate::sqp::SqpStatus::Converged,
        objective: s.objective,
        full_solve_ms: full.seconds * 1e3,
        full_iterations: full.iterations,
        full_objective: full.objective,
    })
}

/// The re-plan rows as a plain-text table.
pub fn replan_table(rows: &[ReplanRow]) -> String {
    let mut s = String::from(
        "
re-planning (real-time iteration from the previous solution)
",
    );
    s.push_str("  problem  scheme           N   change   median ms  transcr. ms  QPs  Newton  factor.  converged  J              full solve ms  iter  full J
");
    for r in rows {
        s.push_str(&format!(
            "  {:<8} {:<16} {:>3}  {:>+6.0}%  {:>10.2} {:>12.2} {:>4} {:>7} {:>8}  {:<9}  {:<14.8} {:>13.1} {:>5}  {:.8}\n",
            r.problem,
            r.transcription,
            r.intervals,
            100.0 * r.thrust_change,
            r.median_ms,
            r.transcribe_ms,
            r.qps,
            r.newton_steps,
            r.factorizations,
            r.converged,
            r.objective,
            r.full_solve_ms,
            r.full_iterations,
            r.full_objective
        ));
    }
    s
}

/// W2's torques (benchmarks.md): hip `30 cos(2 pi 1.6 t)`, knee `10 cos(2 pi 1.6 t - 1)` N m.
pub fn w2_law() -> TorqueLaw<NSEG> {
    let w = 2.0 * PI * 1.6;
    TorqueLaw::Cosine(CosineTorque {
        amplitude: SVector::from([30.0, 10.0, 0.0, 0.0]),
        omega: SVector::repeat(w),
        delay: SVector::from([0.0, 1.0 / w, 0.0, 0.0]),
        offset: SVector::zeros(),
    })
}

/// Measure RK4 throughput over `steps` steps (best of three runs).
pub fn rk4_throughput(steps: usize) -> f64 {
    let chain = presets::paper();
    rk4_throughput_of(
        &chain,
        &b3_truth_law(),
        TorqueConvention::Absolute,
        -FRAC_PI_2,
        steps,
    )
}

/// RK4 steps per second of `chain` under `law` from rest at `phi = start`.
fn rk4_throughput_of(
    chain: &crate::model::PlanarChain<NSEG>,
    law: &TorqueLaw<NSEG>,
    conv: TorqueConvention,
    start: f64,
    steps: usize,
) -> f64 {
    let ode = LegOde::<NSEG, { 2 * NSEG }>::new(chain, law, conv);
    let x0 = join::<NSEG, { 2 * NSEG }>(&SVector::repeat(start), &SVector::zeros());
    let h = 1e-3;
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let mut x = x0;
        let start = Instant::now();
        for k in 0..steps {
            x = rk4_step(&ode, k as f64 * h, black_box(&x), h);
        }
        black_box(x);
        best = best.min(start.elapsed().as_secs_f64());
    }
    steps as f64 / best
}

/// Run the simulation benchmarks (and the solve rows given by `solves`).
pub fn run(solves: Vec<SolveRow>) -> BenchReport {
    let rate = rk4_throughput(2_000_000);
    let chain = presets::paper();
    let law = b3_truth_law();
    let t_out = output_times(0.0, 10.0, 0.01);
    let settings = Dopri5Settings {
        rtol: 1e-12,
        atol: 1e-12,
        ..Default::default()
    };
    let mut best = f64::INFINITY;
    let mut stats = Default::default();
    for _ in 0..3 {
        let start = Instant::now();
        let tr = simulate::<NSEG, { 2 * NSEG }>(
            &chain,
            &law,
            TorqueConvention::Absolute,
            0.0,
            SVector::repeat(-FRAC_PI_2),
            SVector::zeros(),
            &t_out,
            Method::Adaptive(settings),
        )
        .expect("B3 truth run integrates");
        best = best.min(start.elapsed().as_secs_f64());
        stats = tr.stats;
    }
    let water = presets::model_w();
    let wlaw = w2_law();
    let rate_w = rk4_throughput_of(&water, &wlaw, TorqueConvention::Joint, PI, 200_000);
    let (mut best_w, mut stats_w) = (f64::INFINITY, Default::default());
    let t_w = output_times(0.0, 5.0, 0.01);
    for _ in 0..3 {
        let start = Instant::now();
        let tr = simulate::<NSEG, { 2 * NSEG }>(
            &water,
            &wlaw,
            TorqueConvention::Joint,
            0.0,
            SVector::repeat(PI),
            SVector::zeros(),
            &t_w,
            Method::Adaptive(settings),
        )
        .expect("W2 integrates");
        best_w = best_w.min(start.elapsed().as_secs_f64());
        stats_w = tr.stats;
    }
    let (full3d_kick_seconds, full3d_kick_steps, full3d_step) = full3d_kick();
    BenchReport {
        parallel_threads: rayon::current_num_threads(),
        full3d_steps_per_second: full3d_kick_steps as f64 / full3d_kick_seconds,
        full3d_kick_seconds,
        full3d_kick_steps,
        full3d_step,
        rk4_water_steps_per_second: rate_w,
        adaptive_w2_seconds: best_w,
        adaptive_w2_steps: stats_w.accepted,
        rk4_steps_per_second: rate,
        rk4_ns_per_step: 1e9 / rate,
        adaptive_b3_seconds: best,
        adaptive_b3_steps: stats.accepted,
        adaptive_b3_evaluations: stats.evaluations,
        solves,
        qp_solvers: Vec::new(),
        replan: Vec::new(),
        fit_b3: crate::app::fit_task::bench_b3(),
    }
}

/// The shipped 30 s flutter kick of the full3d model (embedded at build time).
pub const FULL3D_KICK: &str = include_str!("../../problems/full3d_kick.json");

/// Simulate [`FULL3D_KICK`] three times: the best wall time (s), its steps
/// and the step size (s).
pub fn full3d_kick() -> (f64, u64, f64) {
    let file = Path::new("problems/full3d_kick.json");
    let p = crate::spec::problem::parse(file, FULL3D_KICK).expect("shipped problem parses");
    let crate::spec::problem::ModelSpec::Full3d(spec) = &p.model else {
        return (f64::NAN, 0, f64::NAN);
    };
    let model = crate::spec::full3d::build_model(&p, spec, file).expect("shipped problem builds");
    let (laws, conv, phi0, dphi0) =
        crate::spec::full3d::leg_inputs(&p, &model, file).expect("shipped torques and start");
    let sim = p.simulation(file).expect("shipped simulation");
    let t_out = output_times(0.0, sim.duration, sim.output_interval);
    let mut best = f64::INFINITY;
    let mut steps = 0;
    for _ in 0..3 {
        let x0 = model.planar_state(&phi0, &dphi0);
        let start = Instant::now();
        let tr = crate::full3d::simulate(
            &model,
            |t, tau: &mut [f64]| crate::full3d::hinge_torques(&laws, conv, t, tau),
            x0,
            &t_out,
            sim.step,
        );
        best = best.min(start.elapsed().as_secs_f64());
        steps = black_box(tr).steps;
    }
    (best, steps, sim.step)
}

/// One optimize problem solved `repeats` times in this process
/// (`optimize bench --problem FILE --repeats K`): the protocol of the
/// IPOPT peer, whose B1 and B2 figure is the median of 3 solves in one
/// process (its `ipopt_solve.py`; scripts/bench_vs_ipopt.py runs it, docs/optimiser.md).
#[derive(Debug, Clone, Serialize)]
pub struct RepeatedSolve {
    /// The solve; its `solve_seconds` is the median of the repeats.
    #[serde(flatten)]
    pub row: SolveRow,
    /// Wall time of each solve (s), in order.
    pub solve_seconds_each: Vec<f64>,
    /// Of each solve's time, the QP solves (s): Clarabel's, or the
    /// structured QP's and its fallbacks' ([`Self::qp_solver`]).
    pub qp_seconds_each: Vec<f64>,
    /// Of each solve's time, the working-set KKT solves (s).
    pub working_set_seconds_each: Vec<f64>,
    /// The plain QPs' solver (the problem's `solver.qp_solver` where the
    /// NLP has a stage structure, else Clarabel).
    pub qp_solver: crate::sqp::QpSolver,
}

impl RepeatedSolve {
    /// The median time of the QP solves and of the working-set solves (s).
    pub fn median_phases(&self) -> (f64, f64) {
        (
            median(&self.qp_seconds_each),
            median(&self.working_set_seconds_each),
        )
    }
}

/// Transcribe `problem` once and solve it `repeats` times (at least once).
/// Only a plain optimize problem: a rehab problem's run is several solves.
pub fn repeated_solve(
    problem: &Problem,
    file: &Path,
    repeats: usize,
) -> Result<RepeatedSolve, AppError> {
    if problem.rehab.is_some() {
        return Err(InputError::new(
            file,
            "rehab",
            "makes the run several solves (each leg, verified), while `bench --problem` times one",
            "give a `task: optimize` problem without a `rehab` section",
        )
        .into());
    }
    if problem.task != Task::Optimize {
        return Err(InputError::new(
            file,
            "task",
            "is not `optimize`: `bench --problem` times an optimal-control solve",
            "give a `task: optimize` problem",
        )
        .into());
    }
    problem.check_name(file)?;
    let spec = problem.optimize_spec(file)?;
    let t = transcribe(spec, file, problem.chain(file)?)?;
    let (mut each, mut qp, mut ws) = (Vec::new(), Vec::new(), Vec::new());
    let mut r = solve(&t);
    for k in 0..repeats.max(1) {
        if k > 0 {
            r = solve(&t);
        }
        each.push(r.seconds);
        qp.push(r.phase_seconds.qp);
        ws.push(r.phase_seconds.working_set);
    }
    Ok(RepeatedSolve {
        row: SolveRow {
            solve_seconds: median(&each),
            ..SolveRow::of(&problem.name, spec, &r)
        },
        solve_seconds_each: each,
        qp_seconds_each: qp,
        working_set_seconds_each: ws,
        qp_solver: r.qp.solver,
    })
}

/// The median of `v` (the mean of the middle two for an even count).
fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let m = s.len() / 2;
    if s.len() % 2 == 1 {
        s[m]
    } else {
        0.5 * (s[m - 1] + s[m])
    }
}

/// The shipped benchmark problems, embedded so `bench` runs anywhere.
pub const BENCH_PROBLEMS: [(&str, &str); 2] = [
    ("B1", include_str!("../../problems/bench_b1.json")),
    ("B2", include_str!("../../problems/bench_b2.json")),
];

/// Solve B1 and B2 on the bench meshes with both schemes.
pub fn solves() -> Vec<SolveRow> {
    solves_on(&[25, 50, 100, 200, 400])
}

/// Solve B1 and B2 on the given meshes with both schemes.
pub fn solves_on(meshes: &[usize]) -> Vec<SolveRow> {
    let mut out = Vec::new();
    for (name, text) in BENCH_PROBLEMS {
        let file = Path::new("problems").join(format!("bench_{}.json", name.to_lowercase()));
        let Ok(p) = crate::spec::problem::parse(&file, text) else {
            continue;
        };
        for scheme in [
            crate::ocp::Scheme::Trapezoidal,
            crate::ocp::Scheme::HermiteSimpson,
        ] {
            for &n in meshes {
                let mut spec = p.optimize.clone().expect("bench problems optimise");
                spec.intervals = n;
                spec.transcription = scheme;
                let Ok(chain) = p.chain(&file) else { continue };
                let Ok(t) = transcribe(&spec, &file, chain) else {
                    continue;
                };
                out.push(SolveRow::of(name, &spec, &solve(&t)));
            }
        }
    }
    // in water: the freestyle kick design on its own mesh
    let file = Path::new(KICK_DESIGN_FILE);
    if let Ok(p) = crate::spec::problem::parse(file, KICK_DESIGN) {
        if let (Some(spec), Ok(chain)) = (p.optimize.as_ref(), p.chain(file)) {
            if let Ok(t) = transcribe(spec, file, chain) {
                out.push(SolveRow::of("KICK", spec, &solve(&t)));
            }
        }
    }
    out.extend(kick_grid_rows(meshes));
    out
}

/// The kick design grid ([`super::kick_grid`], 12 designs) per scheme and
/// mesh up to N = 100: one row each (`GRIDok/12`: how many converged), with
/// the iterations and seconds summed over the 12 solves, the mean J, and
/// the first status that is not `converged` (if any).
fn kick_grid_rows(meshes: &[usize]) -> Vec<SolveRow> {
    use crate::sqp::SqpStatus;
    let mut out = Vec::new();
    for scheme in [
        crate::ocp::Scheme::Trapezoidal,
        crate::ocp::Scheme::HermiteSimpson,
    ] {
        for &n in meshes.iter().filter(|&&n| n <= 100) {
            let rows = super::kick_grid::run(n, scheme);
            let k = rows.len();
            let ok = rows
                .iter()
                .filter(|r| r.result.status == SqpStatus::Converged)
                .count();
            let status = rows
                .iter()
                .map(|r| r.result.status)
                .find(|&s| s != SqpStatus::Converged)
                .unwrap_or(SqpStatus::Converged);
            out.push(SolveRow {
                problem: format!("GRID{ok}/{k}"),
                transcription: scheme.name().to_string(),
                intervals: n,
                iterations: rows.iter().map(|r| r.result.iterations).sum(),
                factorizations: rows
                    .iter()
                    .map(|r| crate::sqp::factorizations(&r.result.history))
                    .sum(),
                solve_seconds: rows.iter().map(|r| r.result.seconds).sum(),
                objective: rows.iter().map(|r| r.result.objective).sum::<f64>() / k as f64,
                status,
            });
        }
    }
    out
}

/// The report as a plain-text table.
pub fn table(r: &BenchReport) -> String {
    let mut s = String::new();
    s.push_str("simulation (model P, 4 links)\n");
    s.push_str(&format!(
        "  RK4 dt=1e-3          {:>12.0} steps/s   ({:.0} ns/step)\n",
        r.rk4_steps_per_second, r.rk4_ns_per_step
    ));
    s.push_str(&format!(
        "  DOPRI5 B3 10 s 1e-12 {:>12.4} s         ({} steps, {} evaluations)\n",
        r.adaptive_b3_seconds, r.adaptive_b3_steps, r.adaptive_b3_evaluations
    ));
    s.push_str("simulation (model W in water, W2)\n");
    s.push_str(&format!(
        "  RK4 dt=1e-3          {:>12.0} steps/s\n",
        r.rk4_water_steps_per_second
    ));
    s.push_str(&format!(
        "  DOPRI5 W2 5 s 1e-12  {:>12.4} s         ({} steps)\n",
        r.adaptive_w2_seconds, r.adaptive_w2_steps
    ));
    s.push_str("simulation (full3d: 48 DOF, both adult legs in water, group RK4)\n");
    s.push_str(&format!(
        "  RK4 dt={:<13e} {:>12.0} steps/s   (30 s kick in {:.4} s, {} steps)\n",
        r.full3d_step, r.full3d_steps_per_second, r.full3d_kick_seconds, r.full3d_kick_steps
    ));
    s.push_str(&format!(
        "rehab programme\n  weeks in parallel (rayon) on {} threads; each week's Monte Carlo envelope too\n",
        r.parallel_threads
    ));
    if let Some(f) = &r.fit_b3 {
        s.push_str(&format!(
            "\nparameter fit\n  {} from the given start {:>9.4} s   ({} iterations, {} residual + {} Jacobian simulations, max |error| {:.1e}, {}); scipy+CVODES {:.2} s: {:.1}x faster\n",
            f.problem,
            f.solve_seconds,
            f.iterations,
            f.residual_evaluations,
            f.jacobian_evaluations,
            f.max_parameter_error,
            f.status,
            f.peer_seconds,
            f.speedup
        ));
    }
    if !r.qp_solvers.is_empty() {
        s.push_str(&qp_table(&r.qp_solvers));
    }
    if !r.replan.is_empty() {
        s.push_str(&replan_table(&r.replan));
    }
    if !r.solves.is_empty() {
        s.push_str("\ncollocation solves\n");
        s.push_str("  problem  scheme           N     iter  factor.   solve s    s/iter      J              status\n");
        for row in &r.solves {
            s.push_str(&format!(
                "  {:<8} {:<16} {:>5} {:>6} {:>8} {:>9.4} {:>9.5}   {:<14.8} {}\n",
                row.problem,
                row.transcription,
                row.intervals,
                row.iterations,
                row.factorizations,
                row.solve_seconds,
                row.solve_seconds / row.iterations.max(1) as f64,
                row.objective,
                row.status
            ));
        }
    }
    s
}
