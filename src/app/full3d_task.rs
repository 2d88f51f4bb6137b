//! `task: simulate` with `"model": {"preset": "full3d", ...}`: integrate the
//! 3D model and write `trajectory.csv` (the contract's columns for the first
//! leg, then per segment the off-plane angles and per joint the translations,
//! and in water the total drag force on the legs `force_x, force_y, force_z`,
//! world, N; `force_x` is the thrust),
//! `angles.svg`, `translations.svg`, `off_plane.svg`, `run.json`, `problem.json`.

use super::simulate_task::WaterSummary;
use super::{plot_err, write_err, AppError};
use crate::full3d::joint::off_plane_angles;
use crate::full3d::{hinge_torques, simulate, Model3d, Trajectory3d, SEGMENTS};
use crate::io::results::{write_csv, write_json};
use crate::plot::{self, Panel, Series};
use crate::simulate::output_times;
use crate::spec::full3d::{build_model, check_step, leg_inputs, Full3dSpec};
use crate::spec::problem::Problem;
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// Largest angle between the hinge axes of a joint that a run accepts (rad):
/// beyond it the child's long axis may approach the parent's hinge axis,
/// where the hinge angle is undefined.
pub const MAX_OFF_AXIS_ANGLE: f64 = 1.0;

/// Couplings of one joint as used (for the record in `run.json`).
#[derive(Debug, Clone, Serialize)]
pub struct CouplingRecord {
    /// Translational stiffness (N/m).
    pub translation_stiffness: f64,
    /// Translational damping (N s/m).
    pub translation_damping: f64,
    /// Off-axis stiffness (N m/rad).
    pub off_axis_stiffness: f64,
    /// Off-axis damping (N m s/rad).
    pub off_axis_damping: f64,
}

/// What a full3d run produced.
#[derive(Debug, Clone, Serialize)]
pub struct Full3dSummary {
    /// Samples written.
    pub samples: usize,
    /// Simulated time (s).
    pub duration: f64,
    /// Integrator description.
    pub integrator: String,
    /// Degrees of freedom (6 per segment).
    pub dof: usize,
    /// RK4 steps taken.
    pub steps: u64,
    /// Wall time of the integration (s).
    pub seconds: f64,
    /// Steps per second of wall time.
    pub steps_per_second: f64,
    /// Largest joint translation over the run (m, model units for Model P).
    pub max_translation: f64,
    /// Largest off-plane angle (tilt or roll) of any segment (rad).
    pub max_off_plane_angle: f64,
    /// Largest angle between the two hinge axes of any joint (rad).
    pub max_off_axis_angle: f64,
    /// RK4 stability limit of the couplings (s).
    pub stable_step: f64,
    /// The couplings of the first leg's joints, hip first.
    pub couplings: Vec<CouplingRecord>,
    /// The first leg's propulsion and intensity in water (absent when dry),
    /// as the planar simulate task's: over the last two cycles of a
    /// periodic schedule (else the whole run), integrated with the RK4
    /// steps.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub water: Option<WaterSummary>,
    /// The second leg's, when the model has two legs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub second_leg_water: Option<WaterSummary>,
    /// Both legs' mean thrust (N), when two legs kick in water.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub total_mean_thrust: Option<f64>,
    /// Mean lateral (z) drag per leg over the same window (N).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub mean_force_z: Vec<f64>,
}

/// Per-leg window means of drag and power, as the planar task's
/// [`super::simulate_task::water_summary`]: the last two cycles of a
/// periodic schedule (if the run holds them and they start on a sample),
/// else the whole run.  Returns each leg's summary and mean lateral drag.
fn water_summaries(
    tr: &Trajectory3d,
    period: Option<f64>,
    legs: usize,
) -> Vec<(WaterSummary, f64)> {
    let (Some(&first), Some(&last)) = (tr.t.first(), tr.t.last()) else {
        return vec![];
    };
    let cycle_start = period
        .map(|p| last - 2.0 * p)
        .filter(|&s| s >= first && tr.t.iter().any(|&t| (t - s).abs() <= 1e-9));
    let t0 = cycle_start.unwrap_or(first);
    let Some(m) = tr.window_means(t0, last) else {
        return vec![];
    };
    (0..legs)
        .map(|l| {
            (
                WaterSummary {
                    window: [t0, last],
                    mean_thrust: m.drag[l].x,
                    mean_force_y: m.drag[l].y,
                    mean_active_power: m.active_power[l],
                    work_per_cycle: cycle_start.and(period).map(|p| m.active_power[l] * p),
                },
                m.drag[l].z,
            )
        })
        .collect()
}

/// Absolute sagittal angles `phi = pelvis + cumulative hinge angles` and
/// their rates for every leg and sample, unwrapped in time.
pub fn sagittal_angles(model: &Model3d, tr: &Trajectory3d) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let nj = model.joints.len();
    let mut phi: Vec<Vec<f64>> = Vec::with_capacity(tr.t.len());
    let mut dphi = Vec::with_capacity(tr.t.len());
    for (s, &t) in tr.states.iter().zip(&tr.t) {
        let jc = model.joint_coordinates(t, s);
        let mut p = vec![0.0; nj];
        let mut d = vec![0.0; nj];
        for j in 0..nj {
            let (base, dbase) = if j % SEGMENTS == 0 {
                (model.pelvis_angle, 0.0)
            } else {
                (p[j - 1], d[j - 1])
            };
            p[j] = base + jc[j].0;
            d[j] = dbase + jc[j].1;
        }
        if let Some(prev) = phi.last() {
            for j in 0..nj {
                let turns = ((prev[j] - p[j]) / std::f64::consts::TAU).round();
                p[j] += turns * std::f64::consts::TAU;
            }
        }
        phi.push(p);
        dphi.push(d);
    }
    (phi, dphi)
}

/// Run a full3d simulate problem and write its results under `out`.
pub fn run(
    problem: &Problem,
    spec: &Full3dSpec,
    file: &Path,
    out: &Path,
) -> Result<(Full3dSummary, Trajectory3d), AppError> {
    problem.check_name(file)?;
    let model = build_model(problem, spec, file)?;
    let (laws, conv, phi0, dphi0) = leg_inputs(problem, &model, file)?;
    let step = check_step(problem, &model, file)?;
    let sim = problem.simulation(file)?;
    let t_out = output_times(0.0, sim.duration, sim.output_interval);
    let legs = model.legs();
    let x0 = model.planar_state(&phi0, &dphi0);
    let start = Instant::now();
    let tr = simulate(
        &model,
        |t, tau: &mut [f64]| hinge_torques(&laws, conv, t, tau),
        x0,
        &t_out,
        step,
    );
    let seconds = start.elapsed().as_secs_f64();
    let max_axis = check_hinges(&model, &tr, &t_out, sim.duration, file)?;
    let table = trajectory_table(&model, &tr, &laws[0]);
    let csv = out.join("trajectory.csv");
    let hdr: Vec<&str> = table.header.iter().map(String::as_str).collect();
    write_csv(&csv, &hdr, table.rows.iter().cloned()).map_err(write_err(&csv))?;
    write_plots(&problem.name, &table.header, &table.rows, legs, out)?;
    write_json(&out.join("problem.json"), problem).map_err(write_err(&out.join("problem.json")))?;
    let wsum = if table.water {
        water_summaries(&tr, laws[0].period(), legs)
    } else {
        vec![]
    };
    let summary = Full3dSummary {
        water: wsum.first().map(|w| w.0.clone()),
        second_leg_water: wsum.get(1).map(|w| w.0.clone()),
        total_mean_thrust: (wsum.len() > 1).then(|| wsum.iter().map(|w| w.0.mean_thrust).sum()),
        mean_force_z: wsum.iter().map(|w| w.1).collect(),
        samples: tr.t.len(),
        duration: sim.duration,
        integrator: format!("rk4 on SE(3), quaternions renormalised (dt <= {step:e} s)"),
        dof: model.dof(),
        steps: tr.steps,
        seconds,
        steps_per_second: tr.steps as f64 / seconds.max(1e-12),
        max_translation: table.max_translation,
        max_off_plane_angle: table.max_off_plane_angle,
        max_off_axis_angle: max_axis,
        stable_step: crate::full3d::stable_step(&model),
        couplings: model.joints[..SEGMENTS]
            .iter()
            .map(|j| CouplingRecord {
                translation_stiffness: j.coupling.translation_stiffness,
                translation_damping: j.coupling.translation_damping,
                off_axis_stiffness: j.coupling.off_axis_stiffness,
                off_axis_damping: j.coupling.off_axis_damping,
            })
            .collect(),
    };
    write_json(&out.join("run.json"), &summary).map_err(write_err(&out.join("run.json")))?;
    Ok((summary, tr))
}

/// The hinge angle is defined while the joints stay close to hinges: fail
/// when a joint turns more than [`MAX_OFF_AXIS_ANGLE`] off its axis, or when
/// the state stopped being finite before the last output time; otherwise
/// the largest off-axis angle (rad).
fn check_hinges(
    model: &Model3d,
    tr: &Trajectory3d,
    t_out: &[f64],
    duration: f64,
    file: &Path,
) -> Result<f64, AppError> {
    let mut max_axis: f64 = 0.0;
    let mut worst_joint = 0;
    for (s, &t) in tr.states.iter().zip(&tr.t) {
        let (a, j) = model.max_off_axis_angle(t, s);
        if a > max_axis {
            (max_axis, worst_joint) = (a, j);
        }
        if a > MAX_OFF_AXIS_ANGLE {
            return Err(AppError::Failed(format!(
                "{}: simulation failed: joint {} of leg {} turned {a:.2} rad off its hinge axis at t = {t} s, where the hinge angle is ill-defined; stiffen the off-axis couplings (model.couplings.frequency or off_axis_stiffness)",
                file.display(),
                j % SEGMENTS + 1,
                j / SEGMENTS + 1
            )));
        }
    }
    if tr.t.len() < t_out.len() {
        let t = t_out.get(tr.t.len()).copied().unwrap_or(duration);
        let hint = if max_axis > 0.3 {
            format!(
                "joint {} of leg {} had turned {max_axis:.2} rad off its hinge axis: stiffen the off-axis couplings (model.couplings.frequency or off_axis_stiffness)",
                worst_joint % SEGMENTS + 1,
                worst_joint / SEGMENTS + 1
            )
        } else {
            "lower simulation.step or the coupling stiffness".to_string()
        };
        return Err(AppError::Failed(format!(
            "{}: simulation failed: state not finite before t = {t} s; {hint}",
            file.display()
        )));
    }
    Ok(max_axis)
}

/// The columns of trajectory.csv and the extremes read off them.
struct TrajectoryTable {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
    /// Whether any leg is in water (the drag force columns are there).
    water: bool,
    /// Largest joint translation (m).
    max_translation: f64,
    /// Largest off-plane tilt or roll of a segment (rad).
    max_off_plane_angle: f64,
}

/// trajectory.csv's header for `legs` legs, with the drag force when `water`.
fn trajectory_header(legs: usize, water: bool) -> Vec<String> {
    let mut header: Vec<String> = [
        "t", "phi1", "phi2", "phi3", "phi4", "dphi1", "dphi2", "dphi3", "dphi4", "tau1", "tau2",
        "tau3", "tau4",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for leg in 1..legs {
        for i in 1..=SEGMENTS {
            header.push(format!("leg{}_phi{i}", leg + 1));
        }
    }
    for leg in 0..legs {
        for i in 1..=SEGMENTS {
            header.push(format!("leg{}_tilt{i}", leg + 1));
            header.push(format!("leg{}_roll{i}", leg + 1));
        }
        for j in 1..=SEGMENTS {
            for c in ["x", "y", "z"] {
                header.push(format!("leg{}_d{j}_{c}", leg + 1));
            }
        }
    }
    if water {
        header.extend(["force_x", "force_y", "force_z"].map(String::from));
    }
    header
}

/// One row per sample: the first leg's sagittal angles, rates and torques
/// (`law`), the other legs' angles, every segment's off-plane angles and
/// joint translations, and the drag force in water.
fn trajectory_table(
    model: &Model3d,
    tr: &Trajectory3d,
    law: &crate::torque::TorqueLaw<SEGMENTS>,
) -> TrajectoryTable {
    let legs = model.legs();
    let (phi, dphi) = sagittal_angles(model, tr);
    let mut max_d: f64 = 0.0;
    let mut max_off: f64 = 0.0;
    let water = model.water.iter().any(Option::is_some);
    let header = trajectory_header(legs, water);
    let mut rows: Vec<Vec<f64>> = Vec::with_capacity(tr.t.len());
    for (k, s) in tr.states.iter().enumerate() {
        let t = tr.t[k];
        let mut r = vec![t];
        r.extend_from_slice(&phi[k][..SEGMENTS]);
        r.extend_from_slice(&dphi[k][..SEGMENTS]);
        r.extend(law.at(t).iter());
        for leg in 1..legs {
            r.extend_from_slice(&phi[k][SEGMENTS * leg..SEGMENTS * (leg + 1)]);
        }
        let jc = model.joint_coordinates(t, s);
        for leg in 0..legs {
            for i in 0..SEGMENTS {
                let (tilt, roll) = off_plane_angles(&s[SEGMENTS * leg + i].rotation());
                max_off = max_off.max(tilt.abs()).max(roll.abs());
                r.push(tilt);
                r.push(roll);
            }
            for j in 0..SEGMENTS {
                let d = jc[SEGMENTS * leg + j].2;
                max_d = max_d.max(d.norm());
                r.extend(d.iter());
            }
        }
        if water {
            r.extend(model.drag_force(s).iter());
        }
        rows.push(r);
    }
    TrajectoryTable {
        header,
        rows,
        water,
        max_translation: max_d,
        max_off_plane_angle: max_off,
    }
}

fn column(rows: &[Vec<f64>], c: usize) -> Vec<f64> {
    rows.iter().map(|r| r[c]).collect()
}

fn write_plots(
    title: &str,
    header: &[String],
    rows: &[Vec<f64>],
    legs: usize,
    out: &Path,
) -> Result<(), AppError> {
    let idx = |name: &str| header.iter().position(|h| h == name).unwrap_or(0);
    let t = column(rows, 0);
    let seg = ["thigh", "shank", "foot", "toes"];
    // hinge angles, one panel per segment
    let mut data: Vec<Vec<(String, Vec<f64>)>> = Vec::new();
    for i in 1..=SEGMENTS {
        let mut v = Vec::new();
        for leg in 0..legs {
            let name = if leg == 0 {
                format!("phi{i}")
            } else {
                format!("leg{}_phi{i}", leg + 1)
            };
            v.push((format!("leg {} phi{i}", leg + 1), column(rows, idx(&name))));
        }
        data.push(v);
    }
    let titles: Vec<String> = seg
        .iter()
        .map(|n| format!("{n}: absolute sagittal angle (pelvis angle + hinge angles)"))
        .collect();
    time_panels(
        &out.join("angles.svg"),
        &format!("{title}: hinge angles"),
        "angle phi from horizontal (rad)",
        &t,
        &titles,
        &data,
    )?;
    // translations, one panel per joint
    let joints = ["hip", "knee", "ankle", "toes"];
    let mut data: Vec<Vec<(String, Vec<f64>)>> = Vec::new();
    for j in 1..=SEGMENTS {
        let mut v = Vec::new();
        for leg in 0..legs {
            for c in ["x", "y", "z"] {
                v.push((
                    format!("leg {} d_{c}", leg + 1),
                    column(rows, idx(&format!("leg{}_d{j}_{c}", leg + 1))),
                ));
            }
        }
        data.push(v);
    }
    let titles: Vec<String> = joints
        .iter()
        .map(|n| {
            format!("{n}: joint translation in the parent's axes (x along the parent segment)")
        })
        .collect();
    time_panels(
        &out.join("translations.svg"),
        &format!("{title}: microscopic joint translations"),
        "translation (m; model units for Model P)",
        &t,
        &titles,
        &data,
    )?;
    // off-plane angles, one panel per segment
    let mut data: Vec<Vec<(String, Vec<f64>)>> = Vec::new();
    for i in 1..=SEGMENTS {
        let mut v = Vec::new();
        for leg in 0..legs {
            for a in ["tilt", "roll"] {
                v.push((
                    format!("leg {} {a}", leg + 1),
                    column(rows, idx(&format!("leg{}_{a}{i}", leg + 1))),
                ));
            }
        }
        data.push(v);
    }
    let titles: Vec<String> = seg
        .iter()
        .map(|n| format!("{n}: long-axis tilt out of the sagittal plane and roll"))
        .collect();
    time_panels(
        &out.join("off_plane.svg"),
        &format!("{title}: off-plane segment angles"),
        "angle (rad)",
        &t,
        &titles,
        &data,
    )?;
    Ok(())
}

/// One panel per title, each with its named series against time `t`.
fn time_panels(
    path: &Path,
    title: &str,
    y_label: &str,
    t: &[f64],
    titles: &[String],
    data: &[Vec<(String, Vec<f64>)>],
) -> Result<(), AppError> {
    let panels: Vec<Panel> = data
        .iter()
        .zip(titles)
        .map(|(v, ti)| Panel {
            title: ti,
            y_label,
            series: v.iter().map(|(n, y)| Series { name: n, x: t, y }).collect(),
            bands: vec![],
        })
        .collect();
    plot::panel_plot(path, title, "time t (s)", &panels).map_err(plot_err(path))
}
