//! The operated leg designed to its own strength, and a programme's load.
//! A rehab run designs the healthy leg first, then the operated leg with
//! each joint's peak torque in each direction within its sourced fraction
//! (data/strength_fractions.csv) of the healthy side's strength for the
//! patient's body (data/strength_capacity.csv): read back from
//! solution.json. A programme's load (the thrust target)
//! rises at each stage change of the protocol and never falls
//! (data/load_progression.csv), and programme.html shows it in a table
//! and a figure.

mod common;

use serde_json::Value;
use std::path::Path;
use std::process::Command;

/// Run `optimize --problem FILE --out DIR` with `--intervals`.
fn run(problem: &Path, out: &Path, intervals: &str) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_optimize"))
        .arg("--problem")
        .arg(problem)
        .arg("--out")
        .arg(out)
        .args(["--intervals", intervals])
        .output()
        .unwrap()
}

/// Per joint, the prescribed law's peak torque `[positive, negative]` of a
/// leg of solution.json's prescription (`b + A`, `A - b`, at least 0).
fn direction_peaks(leg: &Value) -> Vec<[f64; 2]> {
    let v = |k: &str| -> Vec<f64> {
        leg[k]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let (b, a) = (v("torque_offset_nm"), v("torque_amplitude_nm"));
    b.iter()
        .zip(&a)
        .map(|(b, a)| [(b + a).max(0.0), (a - b).max(0.0)])
        .collect()
}

/// The healthy side's knee strength (N m per kg) of `muscles` for a man, read
/// from data/strength_capacity.csv by this test.
fn male_knee_strength(muscles: &str) -> f64 {
    let text = std::fs::read_to_string(common::manifest("data/strength_capacity.csv")).unwrap();
    let prefix = format!("knee,{muscles},male,");
    let line = text.lines().find(|l| l.starts_with(&prefix)).unwrap();
    line[prefix.len()..]
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap()
}

/// Run `problem` (a rehab_knee: TKA week 3, a 75 kg man, caps 60 / 40 N m)
/// and check every strength bound of its solution.json against this test's
/// own figure: the knee extensors and flexors (Vuorenmaa et al. 2008; Silva
/// et al. 2003) at their fraction of a healthy man's knee strength for 75 kg
/// (Sarabon et al. 2021), within the 40 N m cap, and the operated leg's
/// prescribed peak torque in each direction within it. Returns solution.json.
fn run_and_check_strength(problem: &Path, out: &Path) -> Value {
    let st = run(problem, out, "30");
    assert!(
        st.status.code() == Some(0) || st.status.code() == Some(1),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let sol: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("solution.json")).unwrap()).unwrap();
    let legs = sol["prescription"]["legs"].as_array().unwrap();
    assert_eq!(legs[0]["role"], "operated");
    let (op, healthy) = (direction_peaks(&legs[0]), direction_peaks(&legs[1]));
    let bounds = sol["rehab"]["strength"]["bounds"].as_array().unwrap();
    assert_eq!(bounds.len(), 2, "{bounds:?}");
    for b in bounds {
        let j = b["joint"].as_u64().unwrap() as usize;
        let k = usize::from(b["direction"] == "negative");
        let f = b["fraction"].as_f64().unwrap();
        let h = b["healthy_peak_nm"].as_f64().unwrap();
        assert!(
            (h - healthy[j][k]).abs() < 1e-9,
            "{b}: healthy peak {}",
            healthy[j][k]
        );
        let (muscles, fraction) = if k == 0 {
            ("extensors", 0.58)
        } else {
            ("flexors", 0.68)
        };
        assert_eq!((j, f), (1, fraction), "{b}");
        assert_eq!(b["basis"], "healthy_strength", "{b}");
        let own = (f * male_knee_strength(muscles) * 75.0).min(40.0);
        let bound = b["bound_nm"].as_f64().unwrap();
        assert!(
            (bound - own).abs() < 1e-9,
            "{b}: bound {bound}, expected {own}"
        );
        assert!(
            op[j][k] <= own,
            "{}: operated {:.3} N m > {own:.3} N m",
            b["muscles"],
            op[j][k]
        );
    }
    if sol["rehab"]["safe"] == true {
        for n in sol["prescription"]["intensity"].as_array().unwrap() {
            let text = n["text"].as_str().unwrap();
            assert!(!text.starts_with("High for the stage"), "{text}");
        }
    }
    sol
}

/// The shipped rehab_knee (a taught kick sized by a 15 deg hip arc, no thrust
/// asked) and the free 4 N kick it was before: both within the operated
/// knee's strength per direction; the free kick's thrust split per leg (the
/// healthy leg its half, the operated leg the smallest fraction of its half);
/// the taught kick's operated hip through at least that fraction of the
/// healthy leg's 15 deg arc, no thrust asked of either leg.
#[test]
fn the_operated_knee_is_designed_within_its_strength_per_direction() {
    let out = common::temp_dir("strength", "knee");
    let sol = run_and_check_strength(&common::manifest("problems/rehab_knee.json"), &out);
    let split = &sol["rehab"]["strength"];
    let f = split["split_fraction"].as_f64().unwrap();
    assert_eq!(f, 0.58);
    let t = split["thrust_target_n"].as_array().unwrap();
    assert_eq!((t[0].as_f64(), t[1].as_f64()), (Some(0.0), Some(0.0)));
    let legs = sol["prescription"]["legs"].as_array().unwrap();
    let hip_arc = |l: &Value| {
        let r = l["hip_flexion_deg"].as_array().unwrap();
        r[1].as_f64().unwrap() - r[0].as_f64().unwrap()
    };
    assert!(hip_arc(&legs[1]) >= 15.0, "{}", legs[1]["hip_flexion_deg"]);
    assert!(
        hip_arc(&legs[0]) >= f * 15.0,
        "{}",
        legs[0]["hip_flexion_deg"]
    );

    std::fs::create_dir_all(&out).unwrap();
    let free = out.join("free.json.in");
    std::fs::write(&free, common::free_knee_kick().to_string()).unwrap();
    let sol = run_and_check_strength(&free, &out.join("free"));
    let split = &sol["rehab"]["strength"];
    let f = split["split_fraction"].as_f64().unwrap();
    let t = split["thrust_target_n"].as_array().unwrap();
    let (to, th) = (t[0].as_f64().unwrap(), t[1].as_f64().unwrap());
    assert!((th - 2.0).abs() < 1e-9 && (to / th - f).abs() < 1e-9);
}

/// Run the programme `p` at weeks 1, 2, 5, 6, 8 (each stage and both sides
/// of each change; 20 samples) into `out`: the per-week rows of
/// programme.json and programme.html.
fn run_programme(mut p: Value, out: &Path) -> (Vec<Value>, String) {
    p["rehab"]["weeks"] = serde_json::json!({"list": [1, 2, 5, 6, 8]});
    p["rehab"]["uncertainty"]["samples"] = 20.into();
    std::fs::create_dir_all(out).unwrap();
    let file = out.join("programme.json.in");
    std::fs::write(&file, p.to_string()).unwrap();
    let st = run(&file, &out.join("run"), "30");
    assert!(
        st.status.code() == Some(0) || st.status.code() == Some(1),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let rows: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("run/programme.json")).unwrap())
            .unwrap();
    assert!(out.join("run/programme_load.svg").exists());
    let html = std::fs::read_to_string(out.join("run/programme.html")).unwrap();
    assert!(html.contains("<svg"));
    (rows.as_array().unwrap().clone(), html)
}

/// A load per week that rises at the TKA protocol's stage changes (weeks 2
/// and 6) and never falls, the same within a stage.
fn rises_at_each_stage_change(load: &[(f64, f64)]) {
    assert_eq!(load.len(), 5);
    assert!(load.windows(2).all(|w| w[1].1 >= w[0].1), "{load:?}");
    let at = |w: f64| load.iter().find(|l| l.0 == w).unwrap().1;
    assert!(at(2.0) > at(1.0) && at(6.0) > at(5.0), "{load:?}");
    assert_eq!((at(2.0), at(8.0)), (at(5.0), at(6.0)));
}

/// The shipped programme (a taught kick sized by its hip arc) and the free
/// 4 N programme: the hip arc asked, or the thrust target, rises at each
/// stage change and never falls, to the programme's own figure from week
/// 6; programme.html shows it in a table and a figure.
#[test]
fn the_programme_load_rises_at_each_stage_change_and_never_falls() {
    let out = common::temp_dir("strength", "programme");
    let path = common::manifest("problems/rehab_knee_programme.json");
    let p: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let arc = p["rehab"]["kick"]["hip_arc"].as_f64().unwrap();
    let (rows, html) = run_programme(p, &out.join("taught"));
    let num = |r: &Value, k: &str| r[k].as_f64().unwrap();
    let load: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| (num(r, "week"), num(r, "hip_arc_deg")))
        .collect();
    rises_at_each_stage_change(&load);
    assert_eq!(load[4].1, arc, "{load:?}");
    assert!(rows.iter().all(|r| num(r, "target_thrust_n") == 0.0));
    assert!(html.contains("load: hip arc asked, healthy leg (deg)"));

    let mut free = common::free_knee_kick();
    free["name"] = "rehab_knee_programme".into();
    let r = free["rehab"].as_object_mut().unwrap();
    r.remove("week");
    let (rows, html) = run_programme(free, &out.join("free"));
    let load: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| (num(r, "week"), num(r, "target_thrust_n")))
        .collect();
    rises_at_each_stage_change(&load);
    assert_eq!(load[4].1, 4.0, "{load:?}");
    assert!(rows.iter().all(|r| r.get("hip_arc_deg").is_none()));
    assert!(html.contains("load: thrust target, both legs (N)"));
}
