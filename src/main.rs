//! `optimize`: the command line. Parse, call the library, print, exit.
//! Exit codes: 0 success; 1 the task ran but did not succeed (not
//! converged, unsafe); 2 bad input or a failure to run.

// The argument docs are clap's help text, which prints `<problem name>` as
// written; rustdoc would read it as an HTML tag.
#![allow(rustdoc::invalid_html_tags)]

use clap::builder::PossibleValuesParser;
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use swimleg::app::{self, AppError};
use swimleg::ocp::Scheme;
use swimleg::spec::problem::{self, Task};

#[derive(Parser)]
#[command(
    name = "optimize",
    version,
    about = "Design and check swimming-rehabilitation leg motions"
)]
#[command(args_conflicts_with_subcommands = true)]
struct Cli {
    /// Problem file (JSON).
    #[arg(long)]
    problem: Option<PathBuf>,
    /// Output directory (default results/<problem name>/).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Override the mesh intervals of an optimize problem.
    #[arg(long)]
    intervals: Option<usize>,
    /// Override the transcription of an optimize problem.
    #[arg(long, value_parser = PossibleValuesParser::new(Scheme::NAMES))]
    transcription: Option<String>,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Validate a problem file without running it.
    Check {
        /// Problem file.
        #[arg(long)]
        problem: PathBuf,
    },
    /// Run a fit problem on another recording with the same columns.
    Fit {
        /// Fit problem file.
        #[arg(long)]
        problem: PathBuf,
        /// The recording (CSV or OpenSim .mot/.sto) to fit instead of `fit.data`.
        #[arg(long)]
        data: PathBuf,
        /// The leg of an OpenSim inverse-kinematics file: reads its
        /// hip_flexion, knee_angle and ankle_angle columns of that side.
        #[arg(long, value_enum)]
        side: Option<swimleg::clinic::Side>,
        /// Fit only START:END (s), e.g. one stride between heel strikes; in a
        /// periodic fit its length is the period.
        #[arg(long, value_parser = parse_window)]
        window: Option<Window>,
        /// An event column of the recording: each run of nonzero samples
        /// begins at a heel strike (a run longer than one sample is stance,
        /// ending at toe-off): stance shading, and the strides of
        /// `--strides all`.
        #[arg(long)]
        events: Option<String>,
        /// `all`: fit every stride of the recording, each between two heel
        /// strikes (given, or from `--events`, else from the maxima of hip
        /// flexion), and write a table across strides with mean and SD.
        #[arg(long, value_parser = ["all"], conflicts_with = "window")]
        strides: Option<String>,
        /// Output directory (default results/<problem name>/).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Print solve times and simulation throughput.
    Bench {
        /// Print one JSON object instead of a table.
        #[arg(long)]
        json: bool,
        /// Only the simulation rows (skip the collocation solves).
        #[arg(long)]
        quick: bool,
        /// Only the per-QP rows: the structured QP against Clarabel on the
        /// same QPs of SQP runs on B1, B2 and the kick design.
        #[arg(long, conflicts_with_all = ["quick", "problem"])]
        qp: bool,
        /// Only the re-plan rows: the kick design at N = 25 and 50 re-planned
        /// after a 10 % higher least mean thrust.
        #[arg(long, conflicts_with_all = ["quick", "problem", "qp"])]
        replan: bool,
        /// Time this optimize problem instead: transcribe it once, solve it
        /// `--repeats` times, print its row (median solve time).
        #[arg(long, conflicts_with = "quick")]
        problem: Option<PathBuf>,
        /// Override the problem's mesh intervals.
        #[arg(long, requires = "problem")]
        intervals: Option<usize>,
        /// Override the problem's transcription.
        #[arg(long, requires = "problem", value_parser = PossibleValuesParser::new(Scheme::NAMES))]
        transcription: Option<String>,
        /// Solves of the problem (the IPOPT peer's B1/B2 figure is the
        /// median of 3 in one process).
        #[arg(long, default_value_t = 1, requires = "problem",
              value_parser = clap::value_parser!(u16).range(1..=50))]
        repeats: u16,
    },
    /// Re-plan an optimize problem from its solution.json after a change
    /// (the real-time iteration: a few full SQP steps from the previous
    /// solution and its multipliers; docs/optimiser.md).
    Replan {
        /// The optimize problem file.
        #[arg(long)]
        problem: PathBuf,
        /// The solution.json `optimize --problem` wrote for it.
        #[arg(long)]
        from: PathBuf,
        /// New least mean thrust (N), `optimize.cycle.min_mean_thrust`.
        #[arg(long, allow_negative_numbers = true, conflicts_with_all = ["frequency", "shift"])]
        thrust: Option<f64>,
        /// New cycle frequency (Hz) of a periodic problem: the horizon
        /// becomes one cycle.
        #[arg(long, allow_negative_numbers = true, conflicts_with = "shift")]
        frequency: Option<f64>,
        /// Shift the periodic cycle by this fraction of the period (the plan
        /// from that phase on; the fixed initial and final entries move with
        /// it).
        #[arg(long, allow_negative_numbers = true)]
        shift: Option<f64>,
        /// Most QPs (SQP steps) the re-plan may take.
        #[arg(long, default_value_t = 10,
              value_parser = clap::value_parser!(u16).range(1..=200))]
        max_qps: u16,
        /// Output directory (default results/<problem name>/replan/).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Run a cohort: one rehab run per manifest row (docs/cohorts.md).
    Batch(swimleg::app::cohort_task::BatchArgs),
    /// Gather a batch's runs into cohort.csv and cohort.html.
    Aggregate {
        /// The batch folder `optimize batch` wrote (results/<batch>).
        dir: PathBuf,
    },
}

/// A time window `START:END` in seconds.
#[derive(Debug, Clone, Copy)]
struct Window([f64; 2]);

fn parse_window(s: &str) -> Result<Window, String> {
    let bad = || format!("`{s}` is not START:END in seconds (e.g. 1.25:2.48)");
    let (a, b) = s.split_once(':').ok_or_else(bad)?;
    let a: f64 = a.trim().parse().map_err(|_| bad())?;
    let b: f64 = b.trim().parse().map_err(|_| bad())?;
    if !(a.is_finite() && b.is_finite() && a < b) {
        return Err(bad());
    }
    Ok(Window([a, b]))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

fn load(path: &Path) -> Result<problem::Problem, AppError> {
    Ok(problem::load(path)?)
}

fn run(cli: Cli) -> Result<ExitCode, AppError> {
    match cli.command {
        Some(Command::Check { problem }) => check(&problem),
        Some(Command::Fit {
            problem,
            data,
            side,
            window,
            events,
            strides,
            out,
        }) => {
            let opts = swimleg::spec::fit::DataOptions {
                data: Some(data),
                side,
                window: window.map(|w| w.0),
                events,
            };
            fit(&problem, &opts, strides.is_some(), out)
        }
        Some(Command::Bench {
            json,
            problem: Some(file),
            intervals,
            transcription,
            repeats,
            ..
        }) => bench_problem(&file, intervals, transcription.as_deref(), repeats, json),
        Some(Command::Bench { json, qp: true, .. }) => bench_qp(json),
        Some(Command::Bench {
            json, replan: true, ..
        }) => bench_replan(json),
        Some(Command::Bench { json, quick, .. }) => bench(json, quick),
        Some(Command::Replan {
            problem,
            from,
            thrust,
            frequency,
            shift,
            max_qps,
            out,
        }) => {
            use app::replan_task::Change;
            let change = match (thrust, frequency, shift) {
                (Some(v), _, _) => Change::Thrust(v),
                (_, Some(v), _) => Change::Frequency(v),
                (_, _, Some(v)) => Change::Shift(v),
                _ => Change::None,
            };
            replan(&problem, &from, change, usize::from(max_qps), out)
        }
        Some(Command::Batch(args)) => app::cohort_task::run_cli(&args),
        Some(Command::Aggregate { dir }) => app::cohort_task::aggregate_cli(&dir),
        None => {
            let Some(file) = cli.problem else {
                return Err(AppError::Failed(
                    "no problem given; run `optimize --problem FILE` (see --help)".into(),
                ));
            };
            run_problem(&file, cli.out, cli.intervals, cli.transcription.as_deref())
        }
    }
}

/// `optimize check`: validate without running.
fn check(problem: &Path) -> Result<ExitCode, AppError> {
    let p = load(problem)?;
    p.validate(problem)?;
    println!(
        "{}: ok ({:?} problem `{}`)",
        problem.display(),
        p.task,
        p.name
    );
    Ok(ExitCode::SUCCESS)
}

/// `optimize replan`: the options checked first, then the re-plan.
fn replan(
    problem: &Path,
    from: &Path,
    change: app::replan_task::Change,
    max_qps: usize,
    out: Option<PathBuf>,
) -> Result<ExitCode, AppError> {
    let change = app::replan_task::check_change(change)?;
    let p = load(problem)?;
    let out = out.unwrap_or_else(|| PathBuf::from("results").join(&p.name).join("replan"));
    app::replan_task::run_cli(&p, problem, from, change, max_qps, &out)
}

/// `optimize fit`: a fit problem on another recording.
fn fit(
    problem: &Path,
    opts: &swimleg::spec::fit::DataOptions,
    all_strides: bool,
    out: Option<PathBuf>,
) -> Result<ExitCode, AppError> {
    let p = load(problem)?;
    if p.task != Task::Fit {
        return Err(AppError::Failed(format!(
            "{}: field `task`: is `{:?}`, `optimize fit` needs a fit problem; use `optimize --problem` for it",
            problem.display(),
            p.task
        )));
    }
    let out = out.unwrap_or_else(|| PathBuf::from("results").join(&p.name));
    if all_strides {
        return app::fit_task::run_strides_cli(&p, problem, opts, &out);
    }
    app::fit_task::run_cli(&p, problem, opts, &out)
}

/// `optimize bench`: the report as a table or one JSON object.
fn bench(json: bool, quick: bool) -> Result<ExitCode, AppError> {
    let solves = if quick { vec![] } else { app::bench::solves() };
    let mut report = app::bench::run(solves);
    if !quick {
        report.qp_solvers = app::bench::qp_rows();
        report.replan = app::bench::replan_rows();
    }
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).unwrap_or_default()
        );
    } else {
        print!("{}", app::bench::table(&report));
    }
    Ok(ExitCode::SUCCESS)
}

/// `optimize bench --qp`: the per-QP rows alone, as a table or JSON.
fn bench_qp(json: bool) -> Result<ExitCode, AppError> {
    let rows = app::bench::qp_rows();
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&rows).unwrap_or_default()
        );
    } else {
        print!("{}", app::bench::qp_table(&rows));
    }
    Ok(ExitCode::SUCCESS)
}

/// `optimize bench --replan`: the re-plan rows alone, as a table or JSON.
fn bench_replan(json: bool) -> Result<ExitCode, AppError> {
    let rows = app::bench::replan_rows();
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&rows).unwrap_or_default()
        );
    } else {
        print!("{}", app::bench::replan_table(&rows));
    }
    Ok(ExitCode::SUCCESS)
}

/// The scheme `--transcription` names (clap admits only [`Scheme::NAMES`]).
fn scheme_named(transcription: Option<&str>) -> Option<Scheme> {
    transcription.map(|t| Scheme::from_name(t).unwrap_or_default())
}

/// `--intervals` and `--transcription` over an optimize section's mesh.
fn override_mesh(
    opt: &mut swimleg::spec::ocp::OcpSpec,
    intervals: Option<usize>,
    scheme: Option<Scheme>,
) {
    if let Some(n) = intervals {
        opt.intervals = n;
    }
    if let Some(t) = scheme {
        opt.transcription = t;
    }
}

/// `optimize bench --problem FILE`: one problem's solve row, as a line or
/// one JSON object.
fn bench_problem(
    file: &Path,
    intervals: Option<usize>,
    transcription: Option<&str>,
    repeats: u16,
    json: bool,
) -> Result<ExitCode, AppError> {
    let mut p = load(file)?;
    if let Some(opt) = p.optimize.as_mut() {
        override_mesh(opt, intervals, scheme_named(transcription));
    }
    let r = app::bench::repeated_solve(&p, file, usize::from(repeats))?;
    if json {
        println!("{}", serde_json::to_string_pretty(&r).unwrap_or_default());
    } else {
        let each: Vec<String> = r
            .solve_seconds_each
            .iter()
            .map(|t| format!("{t:.3}"))
            .collect();
        let (qp, ws) = r.median_phases();
        println!(
            "{} {} N={}: {} ({} iterations, {} factorisations, J {:.10}), solve {:.3} s (median of {}: {} s; medians of the parts: Clarabel QPs {qp:.3} s, working-set solves {ws:.3} s)",
            r.row.problem,
            r.row.transcription,
            r.row.intervals,
            r.row.status,
            r.row.iterations,
            r.row.factorizations,
            r.row.objective,
            r.row.solve_seconds,
            each.len(),
            each.join(", ")
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// `optimize --problem FILE`: the mesh and scheme overrides, then the task.
fn run_problem(
    file: &Path,
    out: Option<PathBuf>,
    intervals: Option<usize>,
    transcription: Option<&str>,
) -> Result<ExitCode, AppError> {
    let mut p = load(file)?;
    let scheme = scheme_named(transcription);
    if app::rehab_task::apply_overrides(&mut p, intervals, scheme) {
        // the rehab section checks them with its own fields
    } else if let Some(opt) = p.optimize.as_mut() {
        override_mesh(opt, intervals, scheme);
    } else if intervals.is_some() || transcription.is_some() {
        return Err(AppError::Failed(format!(
            "{}: --intervals/--transcription apply to optimize problems (an `optimize` or `rehab` section) only; this one is a `{}` problem",
            file.display(),
            format!("{:?}", p.task).to_lowercase()
        )));
    }
    let out = out.unwrap_or_else(|| PathBuf::from("results").join(&p.name));
    match p.task {
        Task::Simulate => simulate(&p, file, &out),
        Task::Optimize if p.leg3d.is_some() => app::leg3d_task::run_cli(&p, file, &out),
        Task::Optimize if p.rehab.as_ref().is_some_and(|r| r.weeks.is_some()) => {
            app::programme_task::run_cli(&p, file, &out)
        }
        Task::Optimize if p.rehab.as_ref().is_some_and(|r| r.amputee.is_some()) => {
            app::amputee_task::run_cli(&p, file, &out)
        }
        Task::Optimize if p.rehab.is_some() => app::rehab_task::run_cli(&p, file, &out),
        Task::Optimize => app::optimize_task::run_cli(&p, file, &out),
        Task::Fit => app::fit_task::run_cli(&p, file, &Default::default(), &out),
    }
}

/// A simulate problem, planar or full3d: run it and print one summary line.
fn simulate(p: &problem::Problem, file: &Path, out: &Path) -> Result<ExitCode, AppError> {
    if let problem::ModelSpec::Full3d(spec) = &p.model {
        let (s, _) = app::full3d_task::run(p, spec, file, out)?;
        println!(
            "simulated {} s of the {}-DOF model with {} in {:.3} s ({} steps, {:.0} steps/s): {} samples -> {}",
            s.duration,
            s.dof,
            s.integrator,
            s.seconds,
            s.steps,
            s.steps_per_second,
            s.samples,
            out.display()
        );
        return Ok(ExitCode::SUCCESS);
    }
    let (s, _) = app::simulate_task::run(p, file, out)?;
    println!(
        "simulated {} s with {} in {:.3} s: {} samples -> {}",
        s.duration,
        s.integrator,
        s.seconds,
        s.samples,
        out.display()
    );
    if let Some(a) = s.amplitudes {
        println!("amplitudes: {a:?}");
    }
    Ok(ExitCode::SUCCESS)
}
