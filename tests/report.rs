//! The clinician's outputs of `optimize --problem problems/rehab_knee.json`:
//! the prescription's numbers against the prescribed schedule re-simulated
//! here (fixed-step RK4, angles and the toe tip computed from the README's
//! conventions, not by the report's code), and the figures' text (degrees,
//! clinical names, the pool).

use nalgebra::SVector;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use swimleg::model::TorqueConvention;
use swimleg::simulate::{output_times, simulate, Method};
use swimleg::spec::problem::load;
use swimleg::spec::water::Posture;
use swimleg::torque::{CosineTorque, TorqueLaw};

type V4 = SVector<f64, 4>;

/// Run the shipped knee problem into a fresh folder.
fn run_knee() -> PathBuf {
    let out = std::env::temp_dir().join(format!("swimleg_report_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let problem = concat!(env!("CARGO_MANIFEST_DIR"), "/problems/rehab_knee.json");
    let st = Command::new(env!("CARGO_BIN_EXE_optimize"))
        .args(["--problem", problem, "--out"])
        .arg(&out)
        .output()
        .unwrap();
    // 0 SAFE, 1 not safe: the report is written either way
    assert!(
        matches!(st.status.code(), Some(0 | 1)),
        "rehab_knee: {}",
        String::from_utf8_lossy(&st.stderr)
    );
    out
}

fn arr(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn v4(v: &Value) -> V4 {
    V4::from_column_slice(&arr(v))
}

/// Smallest and largest.
fn span(v: &[f64]) -> [f64; 2] {
    [
        v.iter().copied().fold(f64::INFINITY, f64::min),
        v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    ]
}

/// Check one leg's prescription against its schedule re-simulated here.
fn check_leg(sol: &Value, dir: &Path, leg: usize, cycles: usize) {
    // the leg as the run wrote it back: posture, water, springs at their rest
    let path = dir.join("problem.json");
    let problem = load(&path).unwrap();
    assert_eq!(problem.posture, Some(Posture::Prone));
    let chain = problem.chain(&path).unwrap();
    let text = std::fs::read_to_string(dir.join("solution.json")).unwrap();
    let leg_sol: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(leg_sol["time"][0].as_f64(), Some(0.0));
    let c = &sol["rehab"]["legs"][leg]["prescribed"]["cosine"];
    let p = &sol["prescription"]["legs"][leg];
    let omega = c["omega"].as_f64().unwrap();
    let law = CosineTorque {
        amplitude: v4(&c["amplitude"]),
        omega: V4::repeat(omega),
        delay: v4(&c["delay"]),
        offset: v4(&c["offset"]),
    };
    let period = 2.0 * std::f64::consts::PI / omega;
    let t = output_times(0.0, cycles as f64 * period, period / 2000.0);
    let tr = simulate::<4, 8>(
        &chain,
        &TorqueLaw::Cosine(law.clone()),
        TorqueConvention::Joint,
        0.0,
        // the schedule's own start: the leg's solution at t = 0
        v4(&leg_sol["phi"][0]),
        v4(&leg_sol["dphi"][0]),
        &t,
        Method::Rk4 {
            step: period / 4000.0,
        },
    )
    .unwrap();
    // README, Conventions: prone pelvis at pi; hip flexion = q1, knee
    // flexion = -q2, ankle dorsiflexion = q3 - 90 deg, toe extension = q4
    let (mut hip, mut knee, mut ankle_df, mut toe, mut tip_y) =
        (vec![], vec![], vec![], vec![], vec![]);
    for phi in &tr.phi {
        let d = |x: f64| x.to_degrees();
        hip.push(d(phi[0] - std::f64::consts::PI));
        knee.push(-d(phi[1] - phi[0]));
        ankle_df.push(d(phi[2] - phi[1]) - 90.0);
        toe.push(d(phi[3] - phi[2]));
        tip_y.push(
            (0..4)
                .map(|i| chain.segments[i].length * phi[i].sin())
                .sum::<f64>(),
        );
    }
    for (name, mine) in [
        ("hip_flexion_deg", &hip),
        ("knee_flexion_deg", &knee),
        ("ankle_dorsiflexion_deg", &ankle_df),
        ("toe_extension_deg", &toe),
    ] {
        let got = arr(&p[name]);
        let want = span(mine);
        for k in 0..2 {
            assert!(
                (got[k] - want[k]).abs() < 0.5,
                "leg {leg} {name}: prescription {got:?}, re-simulated {want:?}"
            );
        }
    }
    let [lo, hi] = span(&tip_y);
    let cm = 100.0 * (hi - lo);
    let got = p["toe_excursion_cm"].as_f64().unwrap();
    assert!((got - cm).abs() < 0.5, "toe excursion {got} cm vs {cm} cm");
    // peak torque of b + A cos: |b| + A, against the law sampled densely
    let peak = arr(&p["peak_torque_nm"]);
    for (j, &pj) in peak.iter().enumerate().take(4) {
        let sampled = t.iter().map(|&s| law.at(s)[j].abs()).fold(0.0, f64::max);
        assert!((pj - sampled).abs() < 1e-3 * (1.0 + sampled));
    }
}

/// Each leg's technique checks agree with its prescribed arcs and the
/// thresholds of data/kick_aims.csv; TKA week 3 asks for the operated
/// knee's extension, so that aim applies to the operated leg alone.
fn check_technique(pr: &Value) {
    let aims = swimleg::clinic::technique::aims();
    let value = |key: &str| {
        aims.iter()
            .find(|a| a.key == key)
            .and_then(|a| a.value_deg)
            .unwrap()
    };
    let legs = pr["technique"].as_array().unwrap();
    assert_eq!(legs.len(), 2);
    for (i, leg) in legs.iter().enumerate() {
        let p = &pr["legs"][i];
        let ([h0, h1], [k0, k1]) = (
            <[f64; 2]>::try_from(arr(&p["hip_flexion_deg"])).unwrap(),
            <[f64; 2]>::try_from(arr(&p["knee_flexion_deg"])).unwrap(),
        );
        let want = [
            ("hip_driven", Some(h1 - h0 >= k1 - k0)),
            ("knee_peak_flexion", Some(k1 <= value("knee_peak_flexion"))),
            ("hip_near_neutral", {
                let v = value("hip_near_neutral");
                Some(h0 <= v && h1 >= -v)
            }),
            (
                "knee_extension",
                (i == 0).then(|| k0 <= value("knee_extension")),
            ),
        ];
        let checks = leg["checks"].as_array().unwrap();
        for (key, met) in want {
            let got = checks.iter().find(|c| c["key"] == key);
            assert_eq!(
                got.map(|c| c["met"].as_bool().unwrap()),
                met,
                "leg {i} aim {key}"
            );
        }
    }
}

#[test]
fn the_knee_run_writes_a_prescription_that_matches_its_schedule_and_clinical_figures() {
    let out = run_knee();
    let sol: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("solution.json")).unwrap()).unwrap();
    let pr = &sol["prescription"];
    // the problem's kick rate, per second and per minute
    let problem: Value = serde_json::from_str(include_str!("../problems/rehab_knee.json")).unwrap();
    let asked = problem["rehab"]["kick"]["frequency"].as_f64().unwrap();
    let hz = pr["kick_hz"].as_f64().unwrap();
    assert!((hz - asked).abs() < 1e-12, "{hz} Hz, asked {asked}");
    assert!((pr["kicks_per_minute"].as_f64().unwrap() - 60.0 * asked).abs() < 1e-9);
    let cycles = pr["cycles"].as_u64().unwrap() as usize;
    assert!(cycles >= 3);
    for (leg, dir) in ["operated", "healthy"].iter().enumerate() {
        check_leg(&sol, &out.join(dir), leg, cycles);
    }
    // the passive ankle and toes inside their anatomical limits (AAOS,
    // data/anatomical_rom.csv), nominally and in every Monte Carlo sample
    let anatomical = swimleg::clinic::anatomy::limits();
    for leg in sol["rehab"]["legs"].as_array().unwrap() {
        let p = &leg["prescribed"];
        for i in [2, 3] {
            let [lo, hi] = anatomical.get(i).unwrap();
            for which in ["nominal", "monte_carlo"] {
                let r = arr(&p[which]["joints_deg"][i]);
                assert!(
                    lo <= r[0] && r[1] <= hi,
                    "{} joint {i} {which}: {r:?} outside [{lo}, {hi}]",
                    leg["role"]
                );
            }
        }
    }
    assert!(!pr["cues"].as_array().unwrap().is_empty());
    let notes = pr["intensity"].as_array().unwrap();
    assert!(notes
        .iter()
        .all(|n| !n["basis"].as_str().unwrap().is_empty()));

    check_technique(pr);

    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("## Prescription") && md.contains("kicks/min"));
    assert!(md.contains("## Technique and therapeutic aims"));
    assert!(md.contains("operated as % of healthy"));

    // the figures speak degrees, clinical names and the pool
    let angles = std::fs::read_to_string(out.join("joint_angles.svg")).unwrap();
    for word in [
        "Hip flexion",
        "Knee flexion",
        "Ankle dorsiflexion",
        "Toe extension",
        "angle (deg)",
        "varied legs, min-max",
        "allowed less",
    ] {
        assert!(angles.contains(word), "joint_angles.svg lacks {word:?}");
    }
    for word in ["(rad)", "q2", "phi"] {
        assert!(!angles.contains(word), "joint_angles.svg has {word:?}");
    }
    let torques = std::fs::read_to_string(out.join("torques.svg")).unwrap();
    assert!(torques.contains("torque (N m)") && torques.contains("Knee: extension torque"));
    assert!(!torques.contains("model units"));
    let kick = std::fs::read_to_string(out.join("kick.svg")).unwrap();
    for word in ["water surface", "pool floor", "swimming direction"] {
        assert!(kick.contains(word), "kick.svg lacks {word:?}");
    }
    assert!(!kick.contains("frames shifted"));
    // each leg's own optimize output speaks degrees too; solver diagnostics apart
    for dir in ["operated", "healthy"] {
        let leg = out.join(dir);
        let angles = std::fs::read_to_string(leg.join("joint_angles.svg")).unwrap();
        assert!(angles.contains("Knee flexion") && angles.contains("angle (deg)"));
        assert!(!angles.contains("(rad)"));
        let stick = std::fs::read_to_string(leg.join("stick.svg")).unwrap();
        assert!(stick.contains("pool floor") && !stick.contains("frames shifted"));
        assert!(leg.join("diagnostics").join("convergence.svg").exists());
        assert!(!leg.join("convergence.svg").exists());
    }
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    // self-contained: nothing loaded from elsewhere
    for tag in ["<link", "<script", "<img", "src=", "@import"] {
        assert!(!html.contains(tag), "report.html has {tag:?}");
    }
    assert!(html.contains("@page") && html.contains("A4"));
    assert!(html.contains("id=\"technique\"") && html.contains("Technique and therapeutic aims"));
    let _ = std::fs::remove_dir_all(&out);
}

/// `optimize check` on a copy of the shipped programme with `edit` applied.
fn check_programme(edit: impl FnOnce(&mut Value)) -> std::process::Output {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/problems/rehab_knee_programme.json"
    );
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    edit(&mut v);
    let file = std::env::temp_dir().join(format!(
        "swimleg_programme_{}_{}.json",
        std::process::id(),
        rand_suffix()
    ));
    std::fs::write(&file, serde_json::to_string(&v).unwrap()).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_optimize"))
        .args(["check", "--problem"])
        .arg(&file)
        .output()
        .unwrap();
    let _ = std::fs::remove_file(&file);
    out
}

/// A distinct suffix per call within one test process.
fn rand_suffix() -> usize {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static N: AtomicUsize = AtomicUsize::new(0);
    N.fetch_add(1, Ordering::Relaxed)
}

#[test]
fn the_shipped_programme_checks_and_bad_weeks_are_refused_in_one_line() {
    let ok = check_programme(|_| {});
    assert_eq!(
        ok.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    type Edit = Box<dyn FnOnce(&mut Value)>;
    let bad: [(&str, Edit); 5] = [
        (
            "reversed",
            Box::new(|v: &mut Value| v["rehab"]["weeks"] = serde_json::json!([12, 1])),
        ),
        (
            "too many",
            Box::new(|v: &mut Value| v["rehab"]["weeks"] = serde_json::json!([0, 100])),
        ),
        (
            "empty list",
            Box::new(|v: &mut Value| v["rehab"]["weeks"] = serde_json::json!({"list": []})),
        ),
        (
            "week too",
            Box::new(|v: &mut Value| v["rehab"]["week"] = serde_json::json!(3)),
        ),
        (
            "before pool entry",
            Box::new(|v: &mut Value| v["rehab"]["weeks"] = serde_json::json!({"list": [0.2, 3]})),
        ),
    ];
    for (what, edit) in bad {
        let out = check_programme(edit);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{what}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{what}: {err}");
        assert!(err.contains("rehab.week"), "{what}: {err}");
    }
}

#[test]
fn a_leg_whose_design_did_not_finish_is_said_in_clinical_words() {
    use swimleg::report::plain_reason;
    let solver =
        "operated leg: the solver did not converge (max_iterations: iteration limit 800 reached)";
    let plain = plain_reason(solver);
    assert!(
        plain.starts_with("operated leg: no kick was found"),
        "{plain}"
    );
    for word in ["solver", "converge", "max_iterations", "iteration"] {
        assert!(!plain.contains(word), "{word} in {plain}");
    }
    let crossing = "healthy leg: knee flexion crosses its limit of 0.0 deg (anatomical) by 0.0 deg in the Monte Carlo (1 of 40 perturbed legs)";
    let plain = plain_reason(crossing);
    assert!(
        plain.starts_with("healthy leg: knee flexion crosses"),
        "{plain}"
    );
    assert!(
        plain.contains("by less than 0.1 deg") && plain.contains("varied legs"),
        "{plain}"
    );
}

#[test]
fn a_leg_without_a_feasible_kick_is_said_without_the_solvers_account() {
    use swimleg::report::plain_reason;
    let r = "healthy leg: no feasible kick found at 2.00 N thrust for this leg (from the guess and from the free optimum): the closest the solver got gives -3.88 N with the hip flexion floor reached (stationary point of the constraint violation (max violation 5.876e0): locally infeasible, the constraints may still be feasible from another start); hip flexion crosses its limit of -20.0 deg (healthy ranges) by 3.7 deg on varied legs (15 of 40 varied legs cross a limit)";
    let plain = plain_reason(r);
    assert!(
        plain.starts_with("healthy leg: no kick was found that gives 2.00 N of thrust for this leg within its limits: the nearest kick found gives -3.88 N with the hip flexion floor reached"),
        "{plain}"
    );
    assert!(
        plain.contains("; hip flexion crosses its limit of -20.0 deg"),
        "{plain}"
    );
    for word in ["solver", "violation", "infeasible", "max violation", "e0"] {
        assert!(!plain.contains(word), "{word} in {plain}");
    }
    let weak = "operated leg: no feasible kick found at 1.16 N thrust for this leg within its strength (from the guess and from the free optimum): the closest the solver got gives -1.22 N with no joint reached (20 elastic steps no longer reduce the constraint violation (max violation 2.382e0): locally infeasible, the constraints may still be feasible from another start)";
    let plain = plain_reason(weak);
    assert!(
        plain.starts_with("operated leg: no kick was found that gives 1.16 N of thrust for this leg within its strength and limits: the nearest kick found gives -1.22 N, a pull backwards"),
        "{plain}"
    );
}
