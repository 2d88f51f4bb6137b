//! Amputee rehab problems: the shipped transtibial and transfemoral
//! problems run end to end (20 Monte Carlo samples instead of the shipped
//! 40, the fewest that can earn SAFE), and bad `rehab.amputee` fields are
//! one-line errors naming the field, exit 2.

use std::path::{Path, PathBuf};
use swimleg::app::amputee_task::run;
use swimleg::rehab::verdict::VerdictStatus;
use swimleg::spec::problem::{load, Problem};
use swimleg::spec::rehab::Role;

fn shipped(name: &str) -> (Problem, PathBuf) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("problems")
        .join(format!("{name}.json"));
    (load(&path).unwrap(), path)
}

fn out_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("swimleg_test_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// The test's variant: 20 Monte Carlo samples.
fn variant(name: &str) -> (Problem, PathBuf) {
    let (mut p, path) = shipped(name);
    p.rehab.as_mut().unwrap().uncertainty.samples = 20;
    (p, path)
}

/// Checks common to both problems: the verdict is earned (both legs'
/// prescribed schedules converged, verified, inside every limit nominally
/// and in every sample), each leg gives at least its half of the target on
/// the mesh and within 3% of it when re-simulated (the collocation error),
/// and the shares of thrust and power are the legs' parts of the totals.
fn check_run(name: &str, joints: &[&str]) -> serde_json::Value {
    let (p, path) = variant(name);
    let out = out_dir(name);
    let done = run(&p, &path, &out).unwrap();
    let r = &done.report;
    assert_eq!(
        r.verdict.status,
        VerdictStatus::Safe,
        "{:?}",
        r.verdict.reasons
    );
    let target = p.rehab.as_ref().unwrap().target_thrust;
    assert_eq!(r.legs.len(), 2);
    let op = &r.legs[0];
    assert_eq!(op.role, Role::Operated);
    assert_eq!(op.segments, joints.len());
    assert_eq!(op.prescribed.joint_names, joints);
    assert_eq!(op.prescribed.joints.len(), joints.len());
    assert_eq!(r.legs[1].segments, 4);
    for l in &r.legs {
        let s = &l.prescribed;
        assert!(s.mean_thrust >= target / 2.0 - 1e-6, "{}", s.mean_thrust);
        let replay = s.nominal.mean_thrust_last_cycle;
        assert!(
            (replay - s.mean_thrust).abs() < 0.03 * s.mean_thrust,
            "replay {replay} vs mesh {}",
            s.mean_thrust
        );
        assert_eq!(s.monte_carlo.samples, 20);
        assert_eq!(s.monte_carlo.unsafe_samples, 0);
        for j in &s.joints {
            assert!(!j.crosses(), "{}: {:?}", j.joint, j.nominal_deg);
        }
    }
    let (t, w): (f64, f64) = r
        .legs
        .iter()
        .map(|l| (l.prescribed.mean_thrust, l.prescribed.mean_power))
        .fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
    for (sh, l) in r.shares.iter().zip(&r.legs) {
        assert!((sh.thrust_share - l.prescribed.mean_thrust / t).abs() < 1e-12);
        assert!((sh.power_share - l.prescribed.mean_power / w).abs() < 1e-12);
    }
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("**Verdict: SAFE"), "{md}");
    assert!(md.contains("Thrust and power per leg"));
    assert!(md.contains("## The amputated leg"));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(
        html.contains("class=\"verdict safe\">Verdict: SAFE"),
        "{html}"
    );
    assert!(html.contains("<h2>The amputated leg</h2>"));
    assert!(!html.contains("**"));
    let sol: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("solution.json")).unwrap()).unwrap();
    assert_eq!(
        sol["amputee"]["joints"].as_array().unwrap().len(),
        joints.len()
    );
    assert_eq!(sol["rehab"]["shares"].as_array().unwrap().len(), 2);
    let leg: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("operated/solution.json")).unwrap())
            .unwrap();
    assert_eq!(leg["torque"][0].as_array().unwrap().len(), joints.len());
    assert!(out.join("healthy/solution.json").exists());
    let _ = std::fs::remove_dir_all(&out);
    sol
}

/// The bare transtibial leg (hip and residual knee) beside the intact leg.
#[test]
fn transtibial_freestyle_is_designed_and_verified() {
    let sol = check_run("rehab_transtibial", &["hip", "knee"]);
    // the residual knee is limited by the guidance's 0 deg floor (with the margin)
    let knee = &sol["rehab"]["legs"][0]["prescribed"]["joints"][1];
    assert_eq!(knee["allowed_deg"][0].as_f64(), Some(0.0));
}

/// The transfemoral leg with a swim prosthesis: socket and foot locked, so
/// two segments (hip, prosthetic knee); the prosthetic knee is passive.
#[test]
fn transfemoral_backstroke_with_prosthesis_is_designed_and_verified() {
    let sol = check_run("rehab_transfemoral", &["hip", "prosthetic knee"]);
    let op = &sol["rehab"]["legs"][0]["prescribed"];
    // passive: its torque is bounded to 0 (the QP's round-off only)
    assert!(op["peak_torque"][1].as_f64().unwrap() < 1e-9);
    assert!(op["joints"][1]["allowed_deg"].is_null());
    assert_eq!(op["joints"][1]["joint"], "prosthetic knee (passive)");
}

/// One-line errors before anything is solved, naming the field.
#[test]
fn bad_amputee_fields_name_the_field() {
    let (p, path) = shipped("rehab_transfemoral");
    let check = |edit: &dyn Fn(&mut Problem), field: &str| {
        let mut q = p.clone();
        edit(&mut q);
        let e = match swimleg::spec::amputee::setup(&q, &path) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("{field}: accepted"),
        };
        assert!(e.contains(field), "{field}: {e}");
        assert_eq!(e.lines().count(), 1, "{e}");
    };
    check(
        &|q| {
            q.rehab
                .as_mut()
                .unwrap()
                .amputee
                .as_mut()
                .unwrap()
                .wound_healed = false
        },
        "rehab.amputee.wound_healed",
    );
    check(
        &|q| q.rehab.as_mut().unwrap().protocol = "transtibial_amputation".into(),
        "rehab.protocol",
    );
    check(
        &|q| {
            q.rehab
                .as_mut()
                .unwrap()
                .amputee
                .as_mut()
                .unwrap()
                .residual_fraction = 1.3;
        },
        "rehab.amputee.residual_fraction",
    );
    check(
        &|q| {
            q.rehab
                .as_mut()
                .unwrap()
                .amputee
                .as_mut()
                .unwrap()
                .prosthesis[1]
                .mass = -1.0;
        },
        "rehab.amputee.prosthesis[1]",
    );
    check(
        &|q| q.model = swimleg::spec::problem::ModelSpec::ModelW,
        "model.preset",
    );
    // an amputation protocol without the leg
    let mut q = p.clone();
    q.rehab.as_mut().unwrap().amputee = None;
    let e = swimleg::app::rehab_task::setup(&q, &path)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("rehab.amputee"), "{e}");
}

/// The command line: a bad field exits 2 with one line on stderr.
#[test]
fn cli_exits_2_on_a_bad_amputee_field() {
    let (p, _) = shipped("rehab_transtibial");
    let dir = out_dir("cli_amputee");
    std::fs::create_dir_all(&dir).unwrap();
    let mut v = serde_json::to_value(&p).unwrap();
    v["rehab"]["amputee"]["wound_healed"] = false.into();
    let f = dir.join("bad.json");
    std::fs::write(&f, serde_json::to_string(&v).unwrap()).unwrap();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_optimize"))
        .args(["--problem", f.to_str().unwrap(), "--out"])
        .arg(dir.join("out"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.contains("rehab.amputee.wound_healed"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
