//! Rehabilitation kicks: protocols and their mapping onto the model's
//! angles, tightened and impossible limits, the Monte Carlo's seed, the
//! equation-(7) schedule fit, and bad rehab input.

mod common;

use nalgebra::SVector;
use std::path::Path;
use swimleg::clinic::protocol::{shipped, ClinicalLimits};
use swimleg::clinic::Role;
use swimleg::model::presets;
use swimleg::rehab::cosine::fit_mean_and_first_harmonic;
use swimleg::rehab::robust::monte_carlo;
use swimleg::rehab::run::design_four_segment;
use swimleg::rehab::verdict::{Verdict, VerdictStatus};
use swimleg::spec::problem::{load, Problem};
use swimleg::spec::rehab::UncertaintySpec;
use swimleg::spec::rehab::{setup, RehabSetup};
use swimleg::torque::{CosineTorque, TorqueLaw};

type V4 = SVector<f64, 4>;

/// rehab_knee as the free 4 N kick at 1.6 Hz (`common::free_knee_kick`),
/// named by the shipped file's path.
fn knee_problem() -> (Problem, &'static Path) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/problems/rehab_knee.json");
    common::parse(&common::free_knee_kick().to_string(), path)
}

fn with(p: &Problem, edit: impl FnOnce(&mut swimleg::spec::rehab::RehabSpec)) -> Problem {
    let mut p = p.clone();
    edit(p.rehab.as_mut().unwrap());
    p
}

#[test]
fn protocols_carry_sources_and_map_onto_the_relative_angles() {
    let t = shipped();
    for p in &t.protocols {
        assert!(!p.pool_entry_source.is_empty());
        for s in &p.stages {
            assert!(!s.source.is_empty(), "{} stage without source", p.id);
            assert!(
                !s.quality.to_uppercase().contains("LOW"),
                "{}: a LOW row became a limit",
                p.id
            );
            assert!(s.weeks[0] < s.weeks[1]);
        }
    }
    // TKA, week 1: knee flexion 0-90 deg; with a 2 deg margin, knee
    // flexion = -q_2 in [2, 88] deg, i.e. q_2 in [-88, -2] deg
    let at = t
        .stage(Path::new("x.json"), "rehab.week", "tka", 1.0)
        .unwrap();
    let b = at.stage.limits.to_bounds(2.0).unwrap();
    assert!((b.lower[1] - (-88f64).to_radians()).abs() < 1e-15);
    assert!((b.upper[1] - (-2f64).to_radians()).abs() < 1e-15);
    let h = t.healthy.limits.to_bounds(2.0).unwrap();
    assert!((h.lower[0] - (-18f64).to_radians()).abs() < 1e-15);
    assert!((h.upper[0] - 118f64.to_radians()).abs() < 1e-15);
    // intersecting keeps the tighter side of each joint
    let x = ClinicalLimits {
        hip_flexion: Some([-5.0, 200.0]),
        ..Default::default()
    };
    let i = t.healthy.limits.intersect(&x);
    assert_eq!(i.hip_flexion, Some([-5.0, 120.0]));
    assert_eq!(i.knee_flexion, t.healthy.limits.knee_flexion);
}

#[test]
fn first_harmonic_fit_recovers_an_exact_cosine_schedule() {
    let omega = 2.0 * std::f64::consts::PI * 1.6;
    let truth = CosineTorque {
        amplitude: V4::from([12.0, 5.0, 0.0, 1.5]),
        omega: V4::repeat(omega),
        delay: V4::from([0.01, -0.1, 0.0, 0.2]),
        offset: V4::from([-3.0, 8.0, 0.0, 0.5]),
    };
    // Simpson's rule on one period integrates the products exactly enough
    let n = 200;
    let period = 2.0 * std::f64::consts::PI / omega;
    let t: Vec<f64> = (0..=n).map(|k| period * k as f64 / n as f64).collect();
    let h = period / n as f64;
    let w: Vec<f64> = (0..=n)
        .map(|k| {
            h / 3.0
                * if k == 0 || k == n {
                    1.0
                } else if k % 2 == 1 {
                    4.0
                } else {
                    2.0
                }
        })
        .collect();
    let tau: Vec<V4> = t.iter().map(|&s| truth.at(s)).collect();
    let fit = fit_mean_and_first_harmonic(&t, &w, &tau, omega);
    for s in [0.0, 0.1, 0.33, 0.6] {
        assert!(
            (fit.at(s) - truth.at(s)).amax() < 1e-9,
            "at {s}: {} vs {}",
            fit.at(s),
            truth.at(s)
        );
    }
}

#[test]
fn monte_carlo_is_reproducible_with_its_seed() {
    let chain = presets::model_w();
    let w = 2.0 * std::f64::consts::PI * 1.6;
    let law = TorqueLaw::Cosine(CosineTorque {
        amplitude: V4::from([30.0, 10.0, 0.0, 0.0]),
        omega: V4::repeat(w),
        delay: V4::from([0.0, 1.0 / w, 0.0, 0.0]),
        offset: V4::zeros(),
    });
    let b = shipped().healthy.limits.to_bounds(0.0).unwrap();
    let x0 = (V4::repeat(std::f64::consts::PI), V4::zeros());
    let spec = |seed| UncertaintySpec {
        relative: 0.1,
        samples: 6,
        seed,
        cycles: 2,
    };
    let a = monte_carlo(&chain, &law, x0, 1.0 / 1.6, &spec(3), &b);
    let a2 = monte_carlo(&chain, &law, x0, 1.0 / 1.6, &spec(3), &b);
    let c = monte_carlo(&chain, &law, x0, 1.0 / 1.6, &spec(4), &b);
    let js = |m| serde_json::to_string(m).unwrap();
    assert_eq!(js(&a), js(&a2), "same seed, different result");
    assert_ne!(js(&a), js(&c), "different seeds, same result");
    assert!(a.thrust_range[0] < a.thrust_range[1]);
}

fn operated(p: &Problem, file: &Path) -> swimleg::rehab::verdict::LegReport {
    let s: RehabSetup = setup(p, file).unwrap();
    design_four_segment(&s, Role::Operated, &|_| {})
        .unwrap()
        .report
}

/// Tightening the operated knee to 30 deg of flexion changes the prescribed
/// schedule (the default kick flexes the knee beyond 45 deg), and the
/// re-simulated kick then stays inside 30 deg less the margin (and any
/// back-off) nominally; the verdict agrees with the Monte Carlo's ranges.
#[test]
fn a_tightened_limit_changes_the_schedule_and_is_respected() {
    let (p, file) = knee_problem();
    let fast = |r: &mut swimleg::spec::rehab::RehabSpec| {
        r.uncertainty.samples = 20;
        r.robust = false;
    };
    let base = operated(&with(&p, fast), file).prescribed;
    assert!(
        base.nominal.joints_deg[1][1] > 45.0,
        "{:?}",
        base.nominal.joints_deg
    );
    let tight = with(&p, |r| {
        fast(r);
        r.extra_limits = Some(ClinicalLimits {
            knee_flexion: Some([0.0, 30.0]),
            ..Default::default()
        })
    });
    let t = operated(&tight, file).prescribed;
    if t.status != swimleg::sqp::SqpStatus::Converged {
        // then never safe, and said so
        assert!(
            !t.safe
                && (t.reasons[0].starts_with("no feasible kick found")
                    || t.reasons[0].contains("did not converge")),
            "{:?}",
            t.reasons
        );
        return;
    }
    let ceiling = 30.0 - t.margin_deg - t.backoff_deg[1][1];
    assert!(
        t.nominal.joints_deg[1][1] <= ceiling + 0.06,
        "{:?} vs {ceiling}",
        t.nominal.joints_deg
    );
    let knee = &t.joints[1];
    let mc_max = t.monte_carlo.joints_deg[1][1];
    let crosses = t
        .reasons
        .iter()
        .any(|r| r.starts_with("knee flexion crosses"));
    assert_eq!(
        crosses,
        mc_max > 30.0 || knee.worst_excursion_deg > 0.0,
        "{:?}",
        t.reasons
    );
    assert!(
        (t.mean_thrust - 2.0).abs() < 1e-6,
        "each leg still gives half of 4 N"
    );
}

/// rehab_knee without robust back-off: the prescribed schedule's Monte Carlo
/// pushes the knee past full extension (0 deg, the protocol's floor). The
/// leg is not SAFE, and the reason names the joint, the limit and by how
/// much, the amount being what the Monte Carlo's own range gives. The
/// passive ankle and toes stay inside their anatomical limits, nominally and
/// in every sample.
#[test]
fn a_monte_carlo_crossing_of_the_prescribed_schedule_is_not_safe() {
    let (p, file) = knee_problem();
    let l = operated(
        &with(&p, |r| {
            r.uncertainty.samples = 20;
            r.robust = false;
        }),
        file,
    );
    let s = &l.prescribed;
    assert_eq!(s.label, "prescribed (equation 7)");
    assert_eq!(s.monte_carlo.samples, 20);
    let knee_min = s.monte_carlo.joints_deg[1][0].min(s.nominal.joints_deg[1][0]);
    assert!(knee_min < 0.0, "no hyperextension in this case: {knee_min}");
    assert!(!l.safe && !s.safe);
    let expected = format!(
        "knee flexion crosses its limit of 0.0 deg (protocol) by {:.1} deg",
        -knee_min
    );
    assert!(
        l.reason.contains(&expected),
        "{expected:?} not in {:?}",
        l.reason
    );
    let v = Verdict::of(std::slice::from_ref(&l), 20);
    assert_eq!(v.status, VerdictStatus::NotSafe);
    assert!(v.headline().starts_with("NOT SAFE"));
    let anatomical = swimleg::clinic::anatomy::limits();
    for i in [2, 3] {
        let [lo, hi] = anatomical.get(i).unwrap();
        for r in [s.nominal.joints_deg[i], s.monte_carlo.joints_deg[i]] {
            assert!(
                lo <= r[0] && r[1] <= hi,
                "joint {i}: {r:?} outside [{lo}, {hi}]"
            );
        }
        assert!(!s.joints[i].crosses(), "{:?}", s.joints[i]);
    }
}

/// rehab_hip (backstroke after anterior THA): the passive ankle and toes of
/// the prescribed schedule stay inside their anatomical limits, nominally
/// and in every Monte Carlo sample.
#[test]
fn the_ankle_and_toes_stay_anatomical_in_rehab_hip() {
    let path = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/rehab_hip.json"
    ));
    let p = with(&load(path).unwrap(), |r| {
        r.uncertainty.samples = 20;
        r.robust = false;
    });
    let s = operated(&p, path).prescribed;
    assert_eq!(s.monte_carlo.samples, 20);
    let anatomical = swimleg::clinic::anatomy::limits();
    for i in [2, 3] {
        let [lo, hi] = anatomical.get(i).unwrap();
        for r in [s.nominal.joints_deg[i], s.monte_carlo.joints_deg[i]] {
            assert!(
                lo <= r[0] && r[1] <= hi,
                "joint {i}: {r:?} outside [{lo}, {hi}]"
            );
        }
    }
}

/// Without Monte Carlo samples nothing is verified under uncertainty: never SAFE.
#[test]
fn zero_samples_is_not_safe() {
    let (p, file) = knee_problem();
    let l = operated(&with(&p, |r| r.uncertainty.samples = 0), file);
    assert!(!l.safe);
    assert!(
        l.reason
            .contains("not verified under uncertainty: 0 Monte Carlo samples, at least 20 needed"),
        "{}",
        l.reason
    );
    let v = Verdict::of(std::slice::from_ref(&l), 0);
    assert!(!v.safe);
    assert!(v.headline().starts_with("NOT SAFE"), "{}", v.headline());
    if v.status == VerdictStatus::NotVerifiedUnderUncertainty {
        assert!(v.headline().contains("not verified under uncertainty"));
    }
}

/// Limits that no kick can meet at the asked thrust: reported infeasible,
/// with the thrust reached and the limits that bind, never safe.
#[test]
fn an_impossible_protocol_is_reported_infeasible() {
    let (p, file) = knee_problem();
    let bad = with(&p, |r| {
        r.target_thrust = 40.0;
        r.extra_limits = Some(ClinicalLimits {
            hip_flexion: Some([-5.0, 5.0]),
            knee_flexion: Some([0.0, 20.0]),
            ..Default::default()
        });
        r.uncertainty.samples = 4;
    });
    let l = operated(&bad, file);
    assert_eq!(
        l.prescribed.status,
        swimleg::sqp::SqpStatus::Infeasible,
        "{}",
        l.reason
    );
    assert!(!l.safe);
    assert!(
        l.reason.starts_with("no feasible kick found"),
        "{}",
        l.reason
    );
    assert!(l.reason.contains("hip flexion"), "{}", l.reason);
}

fn cli(problem: &serde_json::Value, tag: &str) -> (i32, String) {
    let dir = std::env::temp_dir().join(format!("swimleg_rehab_{tag}_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("p.json");
    std::fs::write(&file, serde_json::to_string_pretty(problem).unwrap()).unwrap();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_optimize"))
        .args(["check", "--problem"])
        .arg(&file)
        .output()
        .unwrap();
    std::fs::remove_dir_all(&dir).ok();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

#[test]
fn bad_rehab_input_names_the_field() {
    let base: serde_json::Value =
        serde_json::from_str(include_str!("../problems/rehab_hip.json")).unwrap();
    let mut v = base.clone();
    v["rehab"]["protocol"] = "tha_anterior".into();
    v["rehab"]["kick"]["style"] = "freestyle".into();
    let (code, err) = cli(&v, "prone");
    assert_eq!(code, 2);
    assert!(
        err.contains("rehab.kick.style") && err.contains("prone"),
        "{err}"
    );
    let mut v = base.clone();
    v["rehab"]["week"] = 0.5.into();
    let (code, err) = cli(&v, "week");
    assert_eq!(code, 2);
    assert!(
        err.contains("rehab.week") && err.contains("pool entry"),
        "{err}"
    );
    let mut v = base.clone();
    v["rehab"]["protocol"] = "tkaa".into();
    let (code, err) = cli(&v, "unknown");
    assert_eq!(code, 2);
    assert!(
        err.contains("rehab.protocol") && err.contains("tka"),
        "{err}"
    );
    let mut v = base.clone();
    v["rehab"]["extra_limits"] = serde_json::json!({"knee_flexion": [0, 3]});
    let (code, err) = cli(&v, "margin");
    assert_eq!(code, 2);
    assert!(
        err.contains("rehab.margin_deg") && err.contains("knee flexion"),
        "{err}"
    );
    let (code, err) = cli(&base, "good");
    assert_eq!(code, 0, "{err}");
}

/// `optimize.harmonic_torques`: the recurrence rows confine every active
/// torque to `b + A cos(omega t - tau)`; the solved schedule is such a
/// cosine to round-off (the fit reproduces it), the passive joints stay at 0.
#[test]
fn harmonic_torque_rows_give_an_exact_equation_7_schedule() {
    use swimleg::sqp::{self, SqpStatus};
    use swimleg::transcription::transcribe;
    let (p, file) = knee_problem();
    let s = setup(&p, file).unwrap();
    let mut spec =
        swimleg::rehab::problem::four_segment_ocp(&s.spec, &s.plan, Role::Operated, &[[0.0; 2]; 4]);
    let omega = 2.0 * std::f64::consts::PI * 1.6;
    spec.harmonic_torques = Some(omega);
    // the rows alone, without the passive ankle's and toes' anatomical
    // limits (with them this solve stalls: see the report of issue 13)
    for i in [2, 3] {
        spec.limits.relative.lower[i] = f64::NEG_INFINITY;
        spec.limits.relative.upper[i] = f64::INFINITY;
    }
    let t = transcribe(&spec, s.chain.clone());
    // the recurrence rows hold to the primal tolerance: ask for round-off
    let mut settings = t.settings;
    settings.tol_primal = 1e-10;
    let r = sqp::solve(&t.nlp, t.x0.clone(), &settings);
    assert_eq!(r.status, SqpStatus::Converged, "{}", r.message);
    let table = swimleg::safety::schedule(&t.nlp, t.scheme.as_ref(), &r.x);
    let law = fit_mean_and_first_harmonic(&t.nlp.times, &t.nlp.weights, &table.values, omega);
    let scale = table.values.iter().map(|v| v.amax()).fold(0.0, f64::max);
    assert!(scale > 1.0, "a kick needs torque");
    for (time, v) in t.nlp.times.iter().zip(&table.values) {
        assert!(
            (law.at(*time) - v).amax() < 1e-7 * scale,
            "at {time}: {} vs {v}",
            law.at(*time)
        );
    }
    assert!(
        (t.nlp.mean_thrust(&r.x) - 2.0).abs() < 1e-7,
        "half of rehab_knee's 4 N"
    );
}

/// On the command line an impossible protocol exits 1, and solution.json's
/// contract verdict (`verification.safe`) is false with the reason.
#[test]
fn an_impossible_protocol_exits_1_and_is_never_safe_in_solution_json() {
    let mut v = common::free_knee_kick();
    v["rehab"]["target_thrust"] = 40.0.into();
    v["rehab"]["extra_limits"] =
        serde_json::json!({"hip_flexion": [-5, 5], "knee_flexion": [0, 20]});
    v["rehab"]["uncertainty"]["samples"] = 2.into();
    let dir = std::env::temp_dir().join(format!("swimleg_rehab_cli_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("p.json");
    std::fs::write(&file, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    let out = dir.join("out");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_optimize"))
        .arg("--problem")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let sol: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("solution.json")).unwrap()).unwrap();
    assert_eq!(sol["status"], "infeasible");
    assert_eq!(sol["verification"]["safe"], false);
    assert!(sol["verification"]["reason"]
        .as_str()
        .unwrap()
        .contains("infeasible"));
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("NOT SAFE"));
    // 2 samples: below the minimum, said so
    assert!(md.contains("not verified under uncertainty"), "{md}");
    // what was designed is shown, but not as something to do
    if md.contains("## Prescription") {
        assert!(
            md.contains("Not a prescription: the verdict is NOT SAFE"),
            "{md}"
        );
        let html = std::fs::read_to_string(out.join("report.html")).unwrap();
        assert!(html.contains("id=\"not-a-prescription\"") && !html.contains("What to do"));
    }
    assert_eq!(sol["rehab"]["verdict"]["status"], "not_safe");
    assert_eq!(sol["rehab"]["inputs"]["target_thrust"], 40.0);
    // the rehab problem written back at the top with its defaults, the
    // legs' problems under their own names (their own results folders)
    let top: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("problem.json")).unwrap()).unwrap();
    assert_eq!(top["rehab"]["margin_deg"], 2.0);
    assert_eq!(top["rehab"]["intervals"], 50);
    for (leg, name) in [
        ("operated", "rehab_knee_operated"),
        ("healthy/reference", "rehab_knee_healthy_reference"),
    ] {
        let lp: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join(leg).join("problem.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(lp["name"], name);
        assert!(lp.get("rehab").is_none());
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// The multi-scenario NLP (robust design): its Jacobian matches central
/// differences of its constraints, its objective is the parts' sum, and the
/// linking rows vanish exactly when the scenarios share their torques.
#[test]
fn scenario_nlp_derivatives_and_linking_rows() {
    use rand::SeedableRng;
    use swimleg::rehab::robust::perturbed;
    use swimleg::rehab::scenarios::MultiScenarioNlp;
    use swimleg::sqp::nlp::Nlp;
    use swimleg::transcription::transcribe;
    let (p, file) = knee_problem();
    let s = setup(&p, file).unwrap();
    let mut spec =
        swimleg::rehab::problem::four_segment_ocp(&s.spec, &s.plan, Role::Operated, &[[0.0; 2]; 4]);
    spec.intervals = 3;
    let t0 = transcribe(&spec, s.chain.clone());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let t1 = transcribe(&spec, perturbed(&s.chain, 0.1, &mut rng));
    let (f0, x0) = (t0.nlp.objective(&t0.x0), t0.x0.clone());
    let multi = MultiScenarioNlp::new(vec![t0.nlp, t1.nlp]);
    let x = multi.stacked(&x0);
    assert!((multi.objective(&x) - 2.0 * f0).abs() < 1e-12 * f0.abs().max(1.0));
    let m = multi.constraint_bounds().0.len();
    let mut c = vec![0.0; m];
    multi.constraints(&x, &mut c);
    let n_link = 4 * multi.parts[0].num_points();
    assert!(
        c[m - n_link..].iter().all(|&v| v == 0.0),
        "shared torques: links vanish"
    );
    // perturb and compare the Jacobian with central differences
    let mut xr = x.clone();
    for (k, v) in xr.iter_mut().enumerate() {
        *v += 1e-3 * ((k * 7919 % 13) as f64 - 6.0);
    }
    let pat = multi.jacobian_pattern().to_vec();
    let mut vals = vec![0.0; pat.len()];
    multi.jacobian_values(&xr, &mut vals);
    let mut dense = std::collections::HashMap::new();
    for (&(r, col), &v) in pat.iter().zip(&vals) {
        *dense.entry((r, col)).or_insert(0.0) += v;
    }
    let h = 1e-6;
    for col in (0..xr.len()).step_by(7) {
        let (mut xp, mut xm) = (xr.clone(), xr.clone());
        xp[col] += h;
        xm[col] -= h;
        let (mut cp, mut cm) = (vec![0.0; m], vec![0.0; m]);
        multi.constraints(&xp, &mut cp);
        multi.constraints(&xm, &mut cm);
        for r in 0..m {
            let fd = (cp[r] - cm[r]) / (2.0 * h);
            let an = dense.get(&(r, col)).copied().unwrap_or(0.0);
            assert!(
                (fd - an).abs() <= 1e-5 * (1.0 + fd.abs()),
                "d c{r}/d x{col}: {an} vs {fd}"
            );
        }
    }
}

/// The multi-scenario NLP runs the finite-difference harness every NLP runs
/// (tests/common/nlp_check.rs): gradient, Jacobian and its pattern, linear
/// rows, Hessian pattern, at a point off the shared-torque manifold.
#[test]
fn multi_scenario_nlp_passes_the_nlp_harness() {
    use rand::SeedableRng;
    use swimleg::rehab::robust::perturbed;
    use swimleg::rehab::scenarios::MultiScenarioNlp;
    use swimleg::transcription::transcribe;
    let (p, file) = knee_problem();
    let s = setup(&p, file).unwrap();
    let mut spec =
        swimleg::rehab::problem::four_segment_ocp(&s.spec, &s.plan, Role::Operated, &[[0.0; 2]; 4]);
    spec.intervals = 3;
    let t0 = transcribe(&spec, s.chain.clone());
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let t1 = transcribe(&spec, perturbed(&s.chain, 0.1, &mut rng));
    let x0 = t0.x0.clone();
    let multi = MultiScenarioNlp::new(vec![t0.nlp, t1.nlp]);
    let x = multi.stacked(&x0);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(10);
    let xr: Vec<f64> = x
        .iter()
        .map(|v| v + common::uniform(&mut rng, -0.05, 0.05))
        .collect();
    let d: Vec<f64> = x
        .iter()
        .map(|_| common::uniform(&mut rng, -1.0, 1.0))
        .collect();
    common::nlp_check::check_all(&multi, &xr, &d, "multi-scenario");
}

/// Days since surgery are said as days, whole weeks as weeks (item 6 of
/// the verdict issue: "TKA day 6" was printed as "week 0.857").
#[test]
fn time_since_surgery_is_said_in_the_unit_given() {
    use swimleg::clinic::protocol::since_surgery;
    assert_eq!(since_surgery(3.0), "week 3");
    assert_eq!(since_surgery(6.0 / 7.0), "day 6");
    assert_eq!(since_surgery(2.5), "week 2.5");
}
