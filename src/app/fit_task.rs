//! `task: fit`: identify the cosine torques (7), the initial state and
//! optional model parameters from a recording, and write `fit.json`,
//! `fit_trajectory.csv`, `fit_overlay.svg`, `fit_residuals.svg`,
//! `cost_history.csv` and `cost_history.svg` (all atomically).

use super::{plot_err, write_err, AppError};
use crate::fit::least_squares::StartStatus;
use crate::fit::{self, FitReport, FitSetup, FitStatus};
use crate::io::results::{write_csv, write_json};
use crate::plot::{self, Panel, Series};
use crate::spec::fit::{theta, ColumnPreset, DataOptions, FitColumns, PresetName, JOINTS};
use crate::spec::problem::{Problem, NSEG};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde::Serialize;
use serde_json::{Map, Value};
use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::Path;
use std::process::ExitCode;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// One start of the multi-start, as reported.
#[derive(Debug, Clone, Serialize)]
pub struct StartRecord {
    /// Start parameters (in the order of `free`).
    pub start: Vec<f64>,
    /// Final parameters.
    pub params: Vec<f64>,
    /// Final cost.
    pub cost: f64,
    /// converged | at_bound | local_minimum | stalled | max_iterations | failed.
    pub status: StartStatus,
    /// Why it stopped.
    pub reason: String,
    /// Iterations.
    pub iterations: u64,
    /// Relative offset of the free directions at its end (the KKT measure).
    pub relative_offset: f64,
    /// Values held at a bound at its end.
    pub at_bounds: Vec<String>,
    /// Whether this is the best start (the one reported).
    pub best: bool,
}

/// fit.json (contracts.md), with extra fields after the contract's.
#[derive(Debug, Clone, Serialize)]
pub struct FitJson {
    /// converged (a KKT point, no bound active) | at_bound | stalled |
    /// max_iterations | failed: that of the best start.
    pub status: FitStatus,
    /// Every parameter of the torque law and the model (fitted or fixed).
    pub parameters: Map<String, Value>,
    /// RMSE of model minus target per joint (degrees; keyed by column when
    /// two columns map the same joint).
    pub rmse_deg: BTreeMap<String, f64>,
    /// Cost `1/2 sum r^2` at the solution (residuals in radians, weighted).
    pub cost: f64,
    /// Model simulations: residual-only plus sensitivity runs.
    pub evaluations: u64,
    /// Wall time of the solve, all starts (s).
    pub solve_seconds: f64,
    /// Standard errors, in the shape of `parameters` (null where fixed).
    pub standard_errors: Map<String, Value>,
    /// Coefficient of determination per joint.
    pub r_squared: BTreeMap<String, f64>,
    /// Names of the free parameters, in order.
    pub free: Vec<String>,
    /// Their values.
    pub values: Vec<f64>,
    /// Their standard errors.
    pub errors: Vec<f64>,
    /// Correlation matrix of the free parameters.
    pub correlation: Vec<Vec<f64>>,
    /// Condition number of the residual Jacobian.
    pub jacobian_condition: f64,
    /// Residual variance `|r|^2 / (m - p)`.
    pub residual_variance: f64,
    /// Bates-Watts relative offset of the replay at the solution (all free
    /// parameters; the status uses that of the free directions).
    pub relative_offset: f64,
    /// Identifiability warnings.
    pub warnings: Vec<String>,
    /// Residual-only simulations.
    pub residual_evaluations: u64,
    /// Sensitivity (Jacobian) simulations.
    pub jacobian_evaluations: u64,
    /// Solver.
    pub method: String,
    /// Why the best start stopped.
    pub message: String,
    /// Every start of the multi-start.
    pub starts: Vec<StartRecord>,
    /// Index of the best start.
    pub best_start: usize,
    /// Periodic fits, from a replay of the fitted law: `max |x(t0 + T) - x(t0)|`
    /// (angles in rad, rates times `T / (2 pi)`).
    pub periodicity_defect: Option<f64>,
    /// Periodic fits: the largest difference of an angle between the
    /// replay's second cycle and its first (deg).
    pub cycle_difference_deg: Option<f64>,
    /// The recording fitted.
    pub data: String,
    /// Samples in the recording.
    pub samples: usize,
    /// Cost after each iteration of the best start.
    pub history: Vec<f64>,
}

fn vals(th: &[f64; theta::LEN], base: usize) -> Value {
    Value::from(th[base..base + NSEG].to_vec())
}

/// Parameters (all of `theta`) and their standard errors, shaped like the contract.
fn parameter_maps(
    setup: &FitSetup,
    report: &FitReport,
) -> (Map<String, Value>, Map<String, Value>) {
    let prob = fit::least_squares::FitProblem::new(setup, Default::default());
    let th = prob.theta(&report.best.params);
    let se_of: Vec<f64> = report
        .identifiability
        .as_ref()
        .map(|i| i.standard_errors.clone())
        .unwrap_or_else(|| vec![f64::NAN; setup.free.len()]);
    // standard error of each theta entry (None = fixed)
    let mut se_th: Vec<Option<f64>> = vec![None; theta::LEN];
    for (k, f) in setup.free.iter().enumerate() {
        for &i in &f.indices {
            se_th[i] = Some(se_of[k]);
        }
    }
    let se_vec = |base: usize| -> Value {
        Value::from(
            (base..base + NSEG)
                .map(|i| se_th[i].map_or(Value::Null, json_num))
                .collect::<Vec<_>>(),
        )
    };
    let mut p = Map::new();
    let mut e = Map::new();
    p.insert("amplitude".into(), vals(&th, theta::AMP));
    e.insert("amplitude".into(), se_vec(theta::AMP));
    if setup.shared_omega {
        p.insert("omega".into(), json_num(th[theta::OMEGA]));
        e.insert(
            "omega".into(),
            se_th[theta::OMEGA].map_or(Value::Null, json_num),
        );
    } else {
        p.insert("omega".into(), vals(&th, theta::OMEGA));
        e.insert("omega".into(), se_vec(theta::OMEGA));
    }
    p.insert("delay".into(), vals(&th, theta::DELAY));
    e.insert("delay".into(), se_vec(theta::DELAY));
    p.insert("offset".into(), vals(&th, theta::OFFSET));
    e.insert("offset".into(), se_vec(theta::OFFSET));
    let x0 = fit::least_squares::initial_state(setup, &th);
    p.insert("initial_phi".into(), Value::from(x0[..NSEG].to_vec()));
    p.insert("initial_dphi".into(), Value::from(x0[NSEG..].to_vec()));
    p.insert("initial_q".into(), vals(&th, theta::Q0));
    e.insert("initial_q".into(), se_vec(theta::Q0));
    p.insert("initial_dq".into(), vals(&th, theta::DQ0));
    e.insert("initial_dq".into(), se_vec(theta::DQ0));
    p.insert("harmonics".into(), Value::from(setup.harmonics));
    for k in 2..=setup.harmonics {
        let (ca, sa) = (theta::cosine(k, 0), theta::sine(k, 0));
        for (name, at) in [("cos", ca), ("sin", sa)] {
            p.insert(format!("{name}_{k}"), vals(&th, at));
            e.insert(format!("{name}_{k}"), se_vec(at));
        }
        // the same harmonic as A_k cos(k omega t - tau_k)
        let amp: Vec<f64> = (0..NSEG).map(|j| th[ca + j].hypot(th[sa + j])).collect();
        let tau: Vec<f64> = (0..NSEG).map(|j| th[sa + j].atan2(th[ca + j])).collect();
        p.insert(format!("amplitude_{k}"), Value::from(amp));
        p.insert(format!("phase_{k}"), Value::from(tau));
    }
    for (name, i) in [
        ("mass_scale", theta::MASS),
        ("inertia_scale", theta::INERTIA),
    ] {
        p.insert(name.into(), json_num(th[i]));
        e.insert(name.into(), se_th[i].map_or(Value::Null, json_num));
    }
    p.insert("stiffness".into(), vals(&th, theta::STIFF));
    e.insert("stiffness".into(), se_vec(theta::STIFF));
    p.insert("damping".into(), vals(&th, theta::DAMP));
    e.insert("damping".into(), se_vec(theta::DAMP));
    p.insert(
        "torque_convention".into(),
        Value::from(format!("{:?}", setup.convention).to_lowercase()),
    );
    (p, e)
}

fn json_num(v: f64) -> Value {
    serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number)
}

/// Keys for per-column figures: the joint name, or the column name when two
/// columns map the same joint.
fn column_keys(setup: &FitSetup) -> Vec<String> {
    setup
        .columns
        .iter()
        .map(|c| {
            let dup = setup.columns.iter().filter(|d| d.joint == c.joint).count() > 1;
            if dup {
                c.name.clone()
            } else {
                JOINTS[c.joint].to_string()
            }
        })
        .collect()
}

/// Build fit.json.
pub fn fit_json(setup: &FitSetup, report: &FitReport) -> FitJson {
    let (parameters, standard_errors) = parameter_maps(setup, report);
    let keys = column_keys(setup);
    let id = report.identifiability.as_ref();
    let best_start = report.best_index;
    FitJson {
        status: report.status,
        parameters,
        rmse_deg: keys.iter().cloned().zip(report.rmse_deg.clone()).collect(),
        cost: report.cost,
        evaluations: report.residual_evaluations + report.jacobian_evaluations,
        solve_seconds: report.solve_seconds,
        standard_errors,
        r_squared: keys.iter().cloned().zip(report.r_squared.clone()).collect(),
        free: report.names.clone(),
        values: report.best.params.clone(),
        errors: id.map(|i| i.standard_errors.clone()).unwrap_or_default(),
        correlation: id.map(|i| i.correlation.clone()).unwrap_or_default(),
        jacobian_condition: id.map_or(f64::NAN, |i| i.jacobian_condition),
        residual_variance: id.map_or(f64::NAN, |i| i.residual_variance),
        relative_offset: id.map_or(f64::NAN, |i| i.relative_offset),
        warnings: report.warnings.clone(),
        residual_evaluations: report.residual_evaluations,
        jacobian_evaluations: report.jacobian_evaluations,
        method: match setup.solver.method {
            crate::spec::fit::FitMethod::GaussNewton => {
                "gauss-newton (Levenberg-Marquardt with bounds)".into()
            }
            crate::spec::fit::FitMethod::NelderMead => "nelder-mead".into(),
        },
        message: report.best.reason.clone(),
        starts: report
            .starts
            .iter()
            .enumerate()
            .map(|(i, s)| StartRecord {
                start: s.start.clone(),
                params: s.params.clone(),
                cost: s.cost,
                status: s.status,
                reason: s.reason.clone(),
                iterations: s.iterations,
                relative_offset: s.relative_offset,
                at_bounds: s.at_bounds.clone(),
                best: i == report.best_index,
            })
            .collect(),
        best_start,
        periodicity_defect: report.replay.periodicity_defect,
        cycle_difference_deg: report.replay.cycle_difference_deg,
        data: setup.data_file.display().to_string(),
        samples: setup.times.len(),
        history: report.best.history.clone(),
    }
}

/// A progress display: hidden unless stderr is a terminal and the fit has
/// run for more than a second.
fn progress(starts: usize) -> (ProgressBar, fit::RunProgress) {
    let bar = ProgressBar::hidden();
    bar.set_style(
        ProgressStyle::with_template("{spinner} fit {elapsed}: {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_spinner()),
    );
    let clock = Instant::now();
    let shown = Arc::new(Mutex::new(false));
    let tty = std::io::stderr().is_terminal();
    let b = bar.clone();
    let cb = move |start: usize, it: u64, cost: f64| {
        if !tty || clock.elapsed() < Duration::from_secs(1) {
            return;
        }
        if let Ok(mut s) = shown.lock() {
            if !*s {
                b.set_draw_target(ProgressDrawTarget::stderr());
                b.enable_steady_tick(Duration::from_millis(200));
                *s = true;
            }
        }
        b.set_message(format!(
            "start {}/{starts}, iteration {it}, cost {cost:.6e}",
            start + 1
        ));
    };
    (bar, Arc::new(cb))
}

/// Run a fit problem (optionally on another recording) and write its
/// results under `out`.
pub fn run(
    problem: &Problem,
    file: &Path,
    opts: &DataOptions,
    out: &Path,
) -> Result<(FitSetup, FitReport), AppError> {
    problem.check_name(file)?;
    let setup = crate::spec::fit::setup_with(problem, file, opts)?;
    let (bar, cb) = progress(setup.solver.multistart.starts);
    let report = fit::run(&setup, Some(cb));
    bar.finish_and_clear();
    // the problem written back names the recording actually fitted
    let mut ran = problem.clone();
    if let Some(f) = ran.fit.as_mut() {
        if let Some(d) = &opts.data {
            f.data = std::path::absolute(d).unwrap_or_else(|_| d.clone());
            (f.time_column, f.time_unit) = setup.time_column.clone();
        }
        if let Some(side) = opts.side {
            let preset = match &f.columns {
                FitColumns::Preset(p) => p.preset,
                FitColumns::List(_) => PresetName::OpensimGait,
            };
            f.columns = FitColumns::Preset(ColumnPreset { preset, side });
        }
        if opts.window.is_some() {
            f.window = opts.window;
        }
    }
    write_outputs(&ran, &setup, &report, out)?;
    Ok((setup, report))
}

/// Write fit.json, the fitted trajectory, the overlays and the cost history.
pub fn write_outputs(
    problem: &Problem,
    setup: &FitSetup,
    report: &FitReport,
    out: &Path,
) -> Result<(), AppError> {
    let p = out.join("fit.json");
    write_json(&p, &fit_json(setup, report)).map_err(write_err(&p))?;
    let p = out.join("problem.json");
    write_json(&p, problem).map_err(write_err(&p))?;
    if !report.states.is_empty() {
        write_fitted_trajectory(setup, report, out)?;
        write_overlays(problem, setup, report, out)?;
    }
    write_cost_history(problem, report, out)
}

/// fit_trajectory.csv: target and fitted angles per column (deg) and the
/// fitted states.
fn write_fitted_trajectory(
    setup: &FitSetup,
    report: &FitReport,
    out: &Path,
) -> Result<(), AppError> {
    let deg = 180.0 / std::f64::consts::PI;
    let mut header: Vec<String> = vec!["t".into()];
    for c in &setup.columns {
        header.push(format!("{}_target_deg", c.name));
        header.push(format!("{}_fit_deg", c.name));
    }
    for n in [
        "phi1", "phi2", "phi3", "phi4", "dphi1", "dphi2", "dphi3", "dphi4",
    ] {
        header.push(n.into());
    }
    let href: Vec<&str> = header.iter().map(String::as_str).collect();
    let rows = (0..setup.times.len()).map(|n| {
        let mut r = vec![setup.times[n]];
        for (c, f) in setup.columns.iter().zip(&report.fitted) {
            r.push(c.target[n] * deg);
            r.push(f[n] * deg);
        }
        r.extend_from_slice(&report.states[n]);
        r
    });
    let p = out.join("fit_trajectory.csv");
    write_csv(&p, &href, rows).map_err(write_err(&p))?;
    Ok(())
}

/// fit_overlay.svg and fit_residuals.svg: one panel per column.
fn write_overlays(
    problem: &Problem,
    setup: &FitSetup,
    report: &FitReport,
    out: &Path,
) -> Result<(), AppError> {
    let keys = column_keys(setup);
    let deg = 180.0 / std::f64::consts::PI;
    let tgt: Vec<Vec<f64>> = setup
        .columns
        .iter()
        .map(|c| c.target.iter().map(|v| v * deg).collect())
        .collect();
    let fitd: Vec<Vec<f64>> = report
        .fitted
        .iter()
        .map(|f| f.iter().map(|v| v * deg).collect())
        .collect();
    let res: Vec<Vec<f64>> = tgt
        .iter()
        .zip(&fitd)
        .map(|(t, f)| f.iter().zip(t).map(|(a, b)| a - b).collect())
        .collect();
    let titles: Vec<String> = setup
        .columns
        .iter()
        .zip(&keys)
        .zip(&report.rmse_deg)
        .map(|((c, k), r)| format!("{k}: column {} (RMSE {r:.3} deg)", c.name))
        .collect();
    let ylabel = "angle (deg, the column's convention)";
    let panels: Vec<Panel> = (0..setup.columns.len())
        .map(|i| Panel {
            title: &titles[i],
            y_label: ylabel,
            series: vec![
                Series {
                    name: "target (data)",
                    x: &setup.times,
                    y: &tgt[i],
                },
                Series {
                    name: "fit (model)",
                    x: &setup.times,
                    y: &fitd[i],
                },
            ],
            bands: vec![],
        })
        .collect();
    let p = out.join("fit_overlay.svg");
    plot::panel_plot(
        &p,
        &format!("{}: target and fitted joint angles", problem.name),
        "time t (s)",
        &panels,
    )
    .map_err(plot_err(&p))?;
    let panels: Vec<Panel> = (0..setup.columns.len())
        .map(|i| Panel {
            title: &titles[i],
            y_label: "fit - target (deg)",
            series: vec![Series {
                name: "residual",
                x: &setup.times,
                y: &res[i],
            }],
            bands: vec![],
        })
        .collect();
    let p = out.join("fit_residuals.svg");
    plot::panel_plot(
        &p,
        &format!("{}: residuals of the fit", problem.name),
        "time t (s)",
        &panels,
    )
    .map_err(plot_err(&p))?;
    Ok(())
}

/// cost_history.csv and cost_history.svg: the cost of every start per
/// iteration.
fn write_cost_history(problem: &Problem, report: &FitReport, out: &Path) -> Result<(), AppError> {
    let p = out.join("cost_history.csv");
    let rows = report.starts.iter().enumerate().flat_map(|(s, st)| {
        st.history
            .iter()
            .enumerate()
            .map(move |(k, c)| vec![s as f64, (k + 1) as f64, *c])
    });
    write_csv(&p, &["start", "iteration", "cost"], rows).map_err(write_err(&p))?;
    let names: Vec<String> = (0..report.starts.len())
        .map(|i| format!("start {}", i + 1))
        .collect();
    let xs: Vec<Vec<f64>> = report
        .starts
        .iter()
        .map(|s| (1..=s.history.len()).map(|k| k as f64).collect())
        .collect();
    let series: Vec<Series> = report
        .starts
        .iter()
        .enumerate()
        .map(|(i, s)| Series {
            name: &names[i],
            x: &xs[i],
            y: &s.history,
        })
        .collect();
    let p = out.join("cost_history.svg");
    plot::log_history_plot(
        &p,
        &format!("{}: cost 1/2 |r|^2 per iteration", problem.name),
        "iteration",
        &series,
    )
    .map_err(plot_err(&p))?;
    Ok(())
}

/// The command line's fit: run, print a summary, map the status to an exit
/// code (0 converged, 1 otherwise).
pub fn run_cli(
    problem: &Problem,
    file: &Path,
    opts: &DataOptions,
    out: &Path,
) -> Result<ExitCode, AppError> {
    let (setup, report) = run(problem, file, opts, out)?;
    let keys = column_keys(&setup);
    println!(
        "fit {}: {} after {} starts in {:.3} s ({} residual + {} Jacobian simulations), cost {:.6e} -> {}",
        problem.name,
        report.status.as_str(),
        report.starts.len(),
        report.solve_seconds,
        report.residual_evaluations,
        report.jacobian_evaluations,
        report.cost,
        out.display()
    );
    let se = report
        .identifiability
        .as_ref()
        .map(|i| i.standard_errors.clone())
        .unwrap_or_default();
    for (k, (n, v)) in report.names.iter().zip(&report.best.params).enumerate() {
        match se.get(k) {
            Some(e) => println!("  {n:<24} {v:>16.9} +/- {e:.3e}"),
            None => println!("  {n:<24} {v:>16.9}"),
        }
    }
    for (k, r) in keys.iter().zip(&report.rmse_deg) {
        println!("  RMSE {k:<10} {r:.4} deg");
    }
    for w in &report.warnings {
        eprintln!("warning: {w}");
    }
    if report.status == FitStatus::Converged {
        Ok(ExitCode::SUCCESS)
    } else {
        eprintln!(
            "fit {}: {} ({}); results written to {}",
            problem.name,
            report.status.as_str(),
            report.best.reason,
            out.display()
        );
        Ok(ExitCode::from(1))
    }
}

/// `optimize bench`'s fit row: B3 from the benchmark's start.
#[derive(Debug, Clone, Serialize)]
pub struct FitBenchRow {
    /// Benchmark name.
    pub problem: String,
    /// Wall time of the fit, best of three (s).
    pub solve_seconds: f64,
    /// Gauss-Newton iterations.
    pub iterations: u64,
    /// Residual-only simulations.
    pub residual_evaluations: u64,
    /// Sensitivity (Jacobian) simulations.
    pub jacobian_evaluations: u64,
    /// Largest error of A, omega, d against the truth.
    pub max_parameter_error: f64,
    /// Final cost.
    pub cost: f64,
    /// Fit status.
    pub status: FitStatus,
    /// The peer's time on this machine: scipy least_squares with exact
    /// CVODES sensitivities (10 residual and 10 Jacobian evaluations).
    pub peer_seconds: f64,
    /// `peer_seconds / solve_seconds`.
    pub speedup: f64,
}

/// Fit B3 (problems/bench_b3.json with its single given start) to the truth
/// trajectory simulated at rtol = atol = 1e-12, best of three runs.
pub fn bench_b3() -> Option<FitBenchRow> {
    use crate::integrate::Dopri5Settings;
    use crate::simulate::{output_times, simulate, Method};
    use nalgebra::SVector;
    let file = Path::new("problems/bench_b3.json");
    let mut p =
        crate::spec::problem::parse(file, include_str!("../../problems/bench_b3.json")).ok()?;
    p.fit.as_mut()?.solver.multistart.starts = 1;
    let t = output_times(0.0, 10.0, 0.01);
    let settings = Dopri5Settings {
        rtol: 1e-12,
        atol: 1e-12,
        ..Default::default()
    };
    let tr = simulate::<NSEG, { 2 * NSEG }>(
        &crate::model::presets::paper(),
        &crate::torque::b3_truth_law(),
        crate::model::TorqueConvention::Absolute,
        0.0,
        SVector::repeat(-std::f64::consts::FRAC_PI_2),
        SVector::zeros(),
        &t,
        Method::Adaptive(settings),
    )
    .ok()?;
    let rec = crate::fit::data::Recording {
        time: t,
        columns: (0..NSEG)
            .map(|j| tr.phi.iter().map(|x| x[j]).collect())
            .collect(),
    };
    let setup = crate::spec::fit::setup_with_recording(&p, file, rec).ok()?;
    let mut best: Option<FitReport> = None;
    for _ in 0..3 {
        let r = fit::run(&setup, None);
        if best
            .as_ref()
            .is_none_or(|b| r.solve_seconds < b.solve_seconds)
        {
            best = Some(r);
        }
    }
    let r = best?;
    let truth = [
        0.30,
        0.20,
        0.15,
        0.10,
        std::f64::consts::PI,
        0.0,
        0.1,
        0.2,
        0.3,
    ];
    let err = r
        .best
        .params
        .iter()
        .zip(truth)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let peer = 0.83;
    Some(FitBenchRow {
        problem: "B3".into(),
        solve_seconds: r.solve_seconds,
        iterations: r.best.iterations,
        residual_evaluations: r.residual_evaluations,
        jacobian_evaluations: r.jacobian_evaluations,
        max_parameter_error: err,
        cost: r.cost,
        status: r.status,
        peer_seconds: peer,
        speedup: peer / r.solve_seconds,
    })
}
