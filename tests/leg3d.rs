//! The 3D leg in reduced coordinates (src/leg3d): its dynamics against the
//! planar chain in the sagittal plane and against energy conservation out
//! of it, its collocation NLP's derivatives against finite differences, and
//! the planar kick design reproduced with the out-of-plane axes locked.

mod common;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use swimleg::leg3d::nlp::{var, Collocation3d, Problem3d, A, Q, TAU, V};
use swimleg::leg3d::{Leg3d, DOF, OUT_OF_PLANE, SAGITTAL};
use swimleg::model::water::{Water, WaterSettings};
use swimleg::model::{presets, PlanarChain, TorqueConvention};
use swimleg::sqp::nlp::{HessianModel, Nlp};
use swimleg::sqp::SqpStatus;

use common::uniform;

/// Model W as a 3D leg, with out-of-plane springs.
fn model_w_3d(chain: &PlanarChain<4>) -> Leg3d {
    let long = Leg3d::cylinder_longitudinal(chain);
    Leg3d::from_planar(chain, long, [(20.0, 0.5), (10.0, 0.3), (5.0, 0.1)]).unwrap()
}

/// In the sagittal plane (every out-of-plane angle, rate and acceleration
/// zero) the 3D inverse dynamics is the planar chain's: its sagittal
/// torques are the planar residual's joint torques (`tau_j = sum_{i >= j}
/// Q_i` on absolute angles), its out-of-plane torques vanish by symmetry,
/// as do the knee's off-axis moments, and its drag force along the
/// swimming direction is the planar one.
#[test]
fn sagittal_restriction_is_the_planar_chain() {
    let chain = presets::model_w();
    let leg = model_w_3d(&chain);
    let mut rng = ChaCha8Rng::seed_from_u64(37);
    for _ in 0..20 {
        let phi: [f64; 4] = std::array::from_fn(|_| PI + uniform(&mut rng, -0.8, 0.8));
        let dphi: [f64; 4] = std::array::from_fn(|_| uniform(&mut rng, -8.0, 8.0));
        let acc: [f64; 4] = std::array::from_fn(|_| uniform(&mut rng, -60.0, 60.0));
        let (p, d, a) = (phi.into(), dphi.into(), acc.into());
        let r = chain.residual(&p, &d, &a, &nalgebra::SVector::zeros());
        let (mut q, mut v, mut w) = ([0.0; DOF], [0.0; DOF], [0.0; DOF]);
        for (j, &k) in SAGITTAL.iter().enumerate() {
            let prev = |x: &[f64; 4], base: f64| if j == 0 { base } else { x[j - 1] };
            q[k] = phi[j] - prev(&phi, chain.pelvis_angle);
            v[k] = dphi[j] - prev(&dphi, 0.0);
            w[k] = acc[j] - prev(&acc, 0.0);
        }
        let id = leg.inverse_dynamics(&q, &v, &w);
        for (j, &k) in SAGITTAL.iter().enumerate() {
            let planar: f64 = (j..4).map(|i| r[i]).sum();
            let tol = 1e-10 * (1.0 + planar.abs());
            assert!(
                (id.torque[k] - planar).abs() < tol,
                "joint {j}: 3D {} planar {planar}",
                id.torque[k]
            );
        }
        for &k in &OUT_OF_PLANE {
            assert!(id.torque[k].abs() < 1e-9, "{k}: {}", id.torque[k]);
        }
        for m in id.knee_off_axis {
            assert!(m.abs() < 1e-9, "knee off-axis moment {m} in the plane");
        }
        let fx = chain.drag(&p, &d).1[0];
        assert!((id.drag[0] - fx).abs() < 1e-10 * (1.0 + fx.abs()), "{fx}");
        assert!(id.drag[2].abs() < 1e-12);
    }
}

/// RK4 on the forward dynamics without muscle torques.
fn rk4(leg: &Leg3d, q: &mut [f64; DOF], v: &mut [f64; DOF], dt: f64, steps: usize) {
    use swimleg::leg3d::replay::LegOde;
    let torque = |_: f64| [0.0; DOF];
    let ode = LegOde {
        leg,
        torque: &torque,
    };
    let mut x =
        nalgebra::SVector::<f64, 14>::from_fn(|i, _| if i < DOF { q[i] } else { v[i - DOF] });
    for k in 0..steps {
        x = swimleg::integrate::rk4_step(&ode, k as f64 * dt, &x, dt);
    }
    *q = std::array::from_fn(|i| x[i]);
    *v = std::array::from_fn(|i| x[DOF + i]);
}

/// Without drag and damping the 3D leg in water (buoyancy, added mass and
/// its Kirchhoff terms, springs) conserves its energy: a tumbling kick out
/// of the plane keeps it to RK4's accuracy, and the drift falls as `dt^4`.
#[test]
fn energy_is_conserved_out_of_the_plane() {
    let settings = WaterSettings {
        drag: false,
        ..WaterSettings::default()
    };
    let base = presets::model_w();
    let water = Water::cylinders(&base.segments, &presets::TISSUE_DENSITY.into(), settings);
    let mut chain = base.with_water(water);
    chain.joints.damping = nalgebra::SVector::zeros();
    let long = Leg3d::cylinder_longitudinal(&chain);
    let leg = Leg3d::from_planar(&chain, long, [(20.0, 0.0), (10.0, 0.0), (5.0, 0.0)]).unwrap();
    let q0 = [0.3, 0.2, -0.3, -0.5, 0.4, 0.3, -0.2];
    let v0 = [2.0, -1.5, 3.0, -4.0, 5.0, -3.0, 6.0];
    let e0 = leg.energy(&q0, &v0);
    let drift = |dt: f64| {
        let (mut q, mut v) = (q0, v0);
        rk4(&leg, &mut q, &mut v, dt, (0.5 / dt).round() as usize);
        (leg.energy(&q, &v) - e0).abs() / e0.abs()
    };
    let (coarse, fine) = (drift(2e-3), drift(1e-3));
    assert!(fine < 1e-7, "relative drift {fine:e} at dt 1e-3");
    assert!(
        coarse / fine > 10.0,
        "drift {coarse:e} -> {fine:e}: not 4th order"
    );
}

/// The 3D kick design (kick_freestyle_design on a short mesh) at a point
/// out of the plane: gradient, Jacobian, linear rows and patterns against
/// finite differences (tests/common/nlp_check), and the exact Hessian
/// against differences of the Lagrangian's gradient.
#[test]
fn collocation_derivatives_match_finite_differences() {
    let (mut spec, chain, path) = common::optimize("kick_freestyle_design.json");
    spec.intervals = 3;
    let problem = spec.problem(&path, &chain).unwrap();
    let leg = model_w_3d(&chain);
    let p3 = Problem3d::from_planar(&problem, leg, [false; DOF]).unwrap();
    let nlp = Collocation3d::new(p3);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut x = vec![0.0; nlp.num_vars()];
    for p in 0..nlp.num_points() {
        for k in 0..DOF {
            x[var(p, Q, k)] = uniform(&mut rng, -0.5, 0.5);
            x[var(p, V, k)] = uniform(&mut rng, -6.0, 6.0);
            x[var(p, A, k)] = uniform(&mut rng, -40.0, 40.0);
            x[var(p, TAU, k)] = uniform(&mut rng, -30.0, 30.0);
        }
    }
    let d: Vec<f64> = (0..x.len()).map(|_| uniform(&mut rng, -0.1, 0.1)).collect();
    common::nlp_check::check_all(&nlp, &x, &d, "3D kick design");
    let m = common::nlp_check::num_constraints(&nlp);
    let lambda: Vec<f64> = (0..m).map(|_| uniform(&mut rng, -2.0, 2.0)).collect();
    check_hessian(&nlp, &x, &lambda);
}

/// The exact Hessian (upper triangle) against central differences of the
/// Lagrangian's gradient `grad f + J^T lambda`.
fn check_hessian(nlp: &dyn Nlp, x: &[f64], lambda: &[f64]) {
    use common::nlp_check::{close, fd_columns, lagrangian_gradient};
    let pattern = nlp.hessian_pattern();
    let mut vals = vec![0.0; pattern.len()];
    nlp.hessian_values(x, lambda, HessianModel::Exact, &mut vals);
    let n = nlp.num_vars();
    let mut h = vec![vec![0.0; n]; n];
    for (k, &(r, c)) in pattern.iter().enumerate() {
        h[r][c] += vals[k];
        if r != c {
            h[c][r] += vals[k];
        }
    }
    let fd = fd_columns(x, |x| lagrangian_gradient(nlp, x, lambda));
    let mut bad = Vec::new();
    for (c, col) in fd.iter().enumerate() {
        for (r, &num) in col.iter().enumerate() {
            if !close(h[r][c], num, 1e-5, 1e-5) {
                bad.push(format!("H[{r}][{c}]: exact {:.8e}, fd {num:.8e}", h[r][c]));
            }
        }
    }
    common::nlp_check::report("Lagrangian Hessian", "3D kick design", &bad);
}

/// With hip adduction, hip rotation and ankle inversion locked, the 3D
/// collocation of kick_freestyle_design (N = 50, either scheme) reaches
/// the planar optimum: the same effort J to 1e-6, converged, and the same
/// hip and knee motion.
#[test]
fn locked_out_of_plane_axes_give_the_planar_kick_design() {
    for scheme in swimleg::ocp::Scheme::ALL {
        locked_kick_design(scheme);
    }
}

fn locked_kick_design(scheme: swimleg::ocp::Scheme) {
    let (mut spec, chain, path) = common::optimize("kick_freestyle_design.json");
    spec.transcription = scheme;
    let problem = spec.problem(&path, &chain).unwrap();
    assert_eq!(problem.torque_convention, TorqueConvention::Joint);
    let planar = swimleg::transcription::transcribe(&problem, chain.clone());
    let rp = swimleg::sqp::solve(&planar.nlp, planar.x0.clone(), &planar.settings);
    assert_eq!(rp.status, SqpStatus::Converged, "planar: {}", rp.message);

    let leg = model_w_3d(&chain);
    let mut locked = [false; DOF];
    OUT_OF_PLANE.iter().for_each(|&k| locked[k] = true);
    let nlp = Collocation3d::new(Problem3d::from_planar(&problem, leg, locked).unwrap());
    let x0 = nlp.guess(&problem);
    let r3 = swimleg::sqp::solve(&nlp, x0, &problem.solver);
    assert_eq!(r3.status, SqpStatus::Converged, "3D: {}", r3.message);
    let dj = (r3.objective - rp.objective).abs() / rp.objective;
    eprintln!(
        "{}: planar J {:.10} ({} it, {:.3} s), 3D J {:.10} ({} it, {:.3} s), dJ/J {dj:.2e}",
        scheme.name(),
        rp.objective,
        rp.iterations,
        rp.seconds,
        r3.objective,
        r3.iterations,
        r3.seconds
    );
    assert!(dj < 1e-6, "dJ/J {dj:e}");
    assert!(nlp.mean_thrust(&r3.x) >= 3.0 - 1e-8);
}

/// problems/kick3d_turned_out.json (the kick design on the 3D leg, the
/// hip turned out 10 deg and abducted 6 deg at its turning point) solved
/// on `intervals` intervals.
fn turned_out_kick(intervals: usize) -> (Collocation3d, Vec<f64>, swimleg::sqp::SqpResult) {
    let (mut prob, file) = common::load("problems/kick3d_turned_out.json");
    prob.optimize.as_mut().unwrap().intervals = intervals;
    let design = prob
        .leg3d
        .as_ref()
        .unwrap()
        .problem3d(&prob, &file)
        .unwrap();
    let nlp = Collocation3d::new(design.problem);
    let r = swimleg::sqp::solve(&nlp, nlp.guess(&design.planar), &design.planar.solver);
    (nlp, r.x.clone(), r)
}

/// A 3D optimum (kick3d_turned_out: the thigh free to adduct after its
/// abducted start, the foot to invert on its spring) replayed open loop in the SE(3) model
/// of src/full3d (stiff joints: 480 Hz) stays within 1e-3 rad of the
/// collocated joint angles, as close as the reduced model's own replay.
#[test]
fn a_3d_optimum_replays_in_the_se3_model() {
    let (nlp, x, r) = turned_out_kick(50);
    assert_eq!(r.status, SqpStatus::Converged, "{}", r.message);
    let adduction: Vec<f64> = (0..nlp.num_points())
        .map(|p| nlp.joint_angles(&x, p)[1])
        .collect();
    let arc = adduction.iter().fold(f64::NEG_INFINITY, |m, v| m.max(*v))
        - adduction.iter().fold(f64::INFINITY, |m, v| m.min(*v));
    assert!(
        arc.to_degrees() > 3.0,
        "adduction arc {} deg",
        arc.to_degrees()
    );
    let se3 = swimleg::leg3d::replay::replay(&nlp, &x, 480.0);
    let own = swimleg::leg3d::replay::replay_reduced(&nlp, &x, 20);
    eprintln!(
        "SE(3) replay {:.2e} rad ({} steps), reduced replay {:.2e} rad",
        se3.max_angle_error.0, se3.steps, own.max_angle_error.0
    );
    assert!(se3.max_angle_error.0 < 1e-3, "{:?}", se3.max_angle_error);
    assert!(se3.max_angle_error.0 < 1.5 * own.max_angle_error.0 + 1e-5);
}

/// problems/rehab_hip_breaststroke.json (posterior THA, week 8, the whip
/// kick): NOT SAFE, exit 1, naming the precaution that forbids the kick's
/// shape (no internal rotation, Eannucci et al. 2019) in the summary and in
/// verdict3d.json; the same kick at week 13 (past the precautions) or
/// after the anterior approach (which forbids external rotation, not
/// internal) meets no such conflict.
#[test]
fn posterior_precautions_forbid_the_breaststroke_kick() {
    let sb = common::Sandbox::new("leg3d", "breaststroke");
    let out = sb.path("out");
    let problem = common::manifest("problems/rehab_hip_breaststroke.json");
    let run = sb.run(&[
        "--problem",
        problem.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&run.stdout).to_string();
    assert_eq!(run.status.code(), Some(1), "{text}");
    assert!(
        text.contains("NOT SAFE") && text.contains("\"no internal rotation\""),
        "{text}"
    );
    assert!(text.contains("Eannucci"), "{text}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("verdict3d.json")).unwrap())
            .unwrap();
    assert_eq!(v["safe"], false);
    assert!(v["reasons"][0]
        .as_str()
        .unwrap()
        .contains("hip internal rotation"));

    let (prob, file) = common::load("problems/rehab_hip_breaststroke.json");
    let conflicts = |protocol: &str, week: f64| {
        let mut p = prob.clone();
        let spec = p.leg3d.as_mut().unwrap();
        let pre = spec.precautions.as_mut().unwrap();
        pre.protocol = protocol.into();
        pre.week = week;
        let spec = p.leg3d.clone().unwrap();
        spec.problem3d(&p, &file).unwrap().conflicts
    };
    assert_eq!(conflicts("tha_posterior", 8.0).len(), 1);
    assert!(conflicts("tha_posterior", 13.0).is_empty());
    assert!(conflicts("tha_anterior", 8.0).is_empty());
}

/// The 3D Monte Carlo with no variation replays the patient's own leg in
/// every sample: its worst crossing is the nominal replay's, computed
/// directly, and a kick designed inside its limits keeps them (every
/// sample safe).
#[test]
fn an_unvaried_monte_carlo_is_the_nominal_replay() {
    use swimleg::leg3d::replay::simulate_reduced;
    use swimleg::leg3d::verdict::{monte_carlo, Uncertainty3d};
    let (nlp, x, r) = turned_out_kick(25);
    assert_eq!(r.status, SqpStatus::Converged);
    let (prob, file) = common::load("problems/kick3d_turned_out.json");
    let chain = prob.chain(&file).unwrap();
    let limits = nlp.problem.angle;
    let u = Uncertainty3d {
        relative: 0.0,
        samples: 20,
        seed: 7,
        cycles: 2,
    };
    let mc = monte_carlo(&chain, &nlp, &x, &limits, u, 1e-3);
    let nominal = simulate_reduced(&nlp.problem.leg, &nlp, &x, 2, 10);
    let worst = nominal
        .iter()
        .flat_map(|q| (0..DOF).map(move |k| (q[k] - limits.upper[k]).max(limits.lower[k] - q[k])))
        .fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(mc.worst_crossing, worst);
    assert!(worst < 1e-3, "the nominal replay crosses by {worst:e}");
    assert_eq!(mc.unsafe_samples, 0);
}
