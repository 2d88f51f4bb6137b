//! Cohort runs (issue 36): `optimize batch` over a manifest, killed and
//! resumed; the emitted GNU parallel command run for real and the Slurm
//! script checked by `bash -n`; `optimize aggregate` against the runs'
//! solution.json; cohort.html in headless Chromium; malformed manifests.
//!
//! The template is problems/rehab_knee.json on a coarse mesh (30 intervals:
//! at 20 and 25 the operated leg, designed within its strength, crosses a
//! limit by 2.6e-3 rad in the re-simulation, NOT SAFE) with the least Monte
//! Carlo a SAFE verdict admits (20 samples): a few seconds a row. A row with
//! 8 samples is NOT SAFE (too few to verify).

mod common;

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

const BIN: &str = env!("CARGO_BIN_EXE_optimize");

/// A fresh folder holding the fast template, `template.json`.
fn folder(name: &str) -> PathBuf {
    let d = common::temp_dir("cohort", name);
    std::fs::create_dir_all(&d).unwrap();
    let text = std::fs::read_to_string(common::manifest("problems/rehab_knee.json")).unwrap();
    let mut v: Value = serde_json::from_str(&text).unwrap();
    v["rehab"]["intervals"] = 30.into();
    v["rehab"]["uncertainty"]["samples"] = 20.into();
    std::fs::write(d.join("template.json"), v.to_string()).unwrap();
    d
}

/// `optimize batch --template DIR/template.json --manifest DIR/M ARGS`.
fn batch(dir: &Path, manifest: &str, args: &[&str]) -> Output {
    Command::new(BIN)
        .arg("batch")
        .arg("--template")
        .arg(dir.join("template.json"))
        .arg("--manifest")
        .arg(dir.join(manifest))
        .args(args)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("JOB_COMPLETION_INDEX")
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The batch.log lines of one event, as ids.
fn logged(out: &Path, event: &str) -> Vec<String> {
    let log = std::fs::read_to_string(out.join("batch.log")).unwrap();
    log.lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| l.split('\t').collect::<Vec<_>>())
        .filter(|f| f[4] == event)
        .map(|f| f[1].to_string())
        .collect()
}

fn json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// Two rows, one SAFE and one NOT SAFE, run once by `batch` for every test
/// that reads a finished batch (the folder and its batch folder `out`).
fn shared() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = folder("shared");
        std::fs::write(
            d.join("two.csv"),
            "id,rehab.operated_side,rehab.uncertainty.samples\nleft20,left,\nright8,right,8\n",
        )
        .unwrap();
        let o = batch(&d, "two.csv", &["--out", d.join("out").to_str().unwrap()]);
        // 1: a row ran but was not safe (final)
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        d
    })
}

#[test]
fn a_killed_batch_resumes_without_recomputing_finished_rows() {
    let d = folder("resume");
    std::fs::write(
        d.join("m.csv"),
        "# three patients\nid,rehab.week,rehab.operated_side\np1,3,right\np2,4,left\np3,3,left\nbad,three,left\n",
    )
    .unwrap();
    let out = d.join("out");
    let mut child = Command::new(BIN)
        .args(["batch", "--jobs", "1", "--template"])
        .arg(d.join("template.json"))
        .arg("--manifest")
        .arg(d.join("m.csv"))
        .arg("--out")
        .arg(&out)
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    while !out.join("p1/row.json").exists() {
        assert!(start.elapsed().as_secs() < 120, "row p1 never finished");
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!out.join("p3").exists(), "killed before p3 ran");
    let p1 = std::fs::read_to_string(out.join("p1/row.json")).unwrap();
    let before = logged(&out, "started").len();
    let o = batch(&d, "m.csv", &["--out", out.to_str().unwrap()]);
    // the bad row is reported with its line and field; the others still ran
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("m.csv:6:"), "{}", stderr(&o));
    assert!(stderr(&o).contains("field `rehab.week`"), "{}", stderr(&o));
    assert_eq!(logged(&out, "skipped"), ["p1"]);
    let mut rerun = logged(&out, "started")[before..].to_vec();
    rerun.sort();
    assert_eq!(rerun, ["p2", "p3"]);
    assert_eq!(
        std::fs::read_to_string(out.join("p1/row.json")).unwrap(),
        p1
    );
    for id in ["p2", "p3"] {
        assert_eq!(json(&out.join(id).join("row.json"))["status"], "done");
        assert!(out.join(id).join("solution.json").exists());
    }
    assert!(!out.join(".staging").exists(), "nothing left in flight");
    // a lost result is recomputed alone
    std::fs::remove_dir_all(out.join("p2")).unwrap();
    let before = logged(&out, "started").len();
    let o = batch(&d, "m.csv", &["--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(logged(&out, "started")[before..], ["p2"]);
    assert_eq!(logged(&out, "skipped"), ["p1", "p1", "p3"]);
    assert!(logged(&out, "bad_input").iter().all(|id| id == "bad"));
}

#[test]
fn the_emitted_parallel_command_gives_the_batch_results() {
    if Command::new("parallel").arg("--version").output().is_err() {
        if std::env::var("SWIMLEG_SKIP_PARALLEL").as_deref() == Ok("1") {
            eprintln!("skipped: no GNU parallel and SWIMLEG_SKIP_PARALLEL=1");
            return;
        }
        panic!(
            "GNU parallel is needed: apt-get install -y parallel (or set SWIMLEG_SKIP_PARALLEL=1)"
        );
    }
    let d = shared();
    let par = d.join("par");
    let o = batch(
        d,
        "two.csv",
        &[
            "--out",
            par.to_str().unwrap(),
            "--emit",
            "parallel",
            "--max-running",
            "2",
        ],
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let cmd = String::from_utf8(o.stdout).unwrap();
    assert!(
        cmd.contains("--joblog") && cmd.contains("--resume") && cmd.contains("--row {}"),
        "{cmd}"
    );
    let r = Command::new("sh").args(["-c", &cmd]).output().unwrap();
    // parallel's exit code is the number of failed jobs: the NOT SAFE row
    assert_eq!(r.status.code(), Some(1), "{}", stderr(&r));
    let joblog = std::fs::read_to_string(par.join("parallel.joblog")).unwrap();
    assert_eq!(joblog.lines().count(), 3, "{joblog}");
    for id in ["left20", "right8"] {
        let (a, b) = (d.join("out").join(id), par.join(id));
        let (ra, rb) = (json(&a.join("row.json")), json(&b.join("row.json")));
        assert_eq!(ra["hash"], rb["hash"]);
        assert_eq!(ra["status"], rb["status"]);
        let (sa, sb) = (
            json(&a.join("solution.json")),
            json(&b.join("solution.json")),
        );
        assert_eq!(sa["rehab"]["verdict"], sb["rehab"]["verdict"]);
        assert_eq!(sa["prescription"]["legs"], sb["prescription"]["legs"]);
        assert_eq!(sa["objective"], sb["objective"]);
    }
    // run again: parallel's --resume runs nothing
    let r = Command::new("sh").args(["-c", &cmd]).output().unwrap();
    assert!(r.status.success(), "{}", stderr(&r));
    assert_eq!(
        std::fs::read_to_string(par.join("parallel.joblog")).unwrap(),
        joblog
    );
}

#[test]
fn the_emitted_slurm_script_passes_bash_n_and_asks_the_measured_cost() {
    let d = shared();
    let out = d.join("out");
    let o = batch(
        d,
        "two.csv",
        &[
            "--out",
            out.to_str().unwrap(),
            "--emit",
            "slurm",
            "--max-running",
            "7",
        ],
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let script = String::from_utf8(o.stdout).unwrap();
    let path = d.join("job.sbatch");
    std::fs::write(&path, &script).unwrap();
    let r = Command::new("bash").arg("-n").arg(&path).output().unwrap();
    assert!(r.status.success(), "{}\n{script}", stderr(&r));
    for want in [
        "#SBATCH --array=0-1%7",
        "#SBATCH --time=00:05:00",
        "#SBATCH --mem=512M",
        "--row \"$ROW\"",
        "SLURM_ARRAY_TASK_ID",
    ] {
        assert!(script.contains(want), "no {want:?} in\n{script}");
    }
    // the measured rows ran already: the script's emission ran nothing
    assert_eq!(logged(&out, "started").len(), 2);
}

/// cohort.csv split into header and rows (no quoted cells in these runs).
fn read_cohort(p: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(p).unwrap();
    assert!(!text.contains('"'));
    let mut lines = text
        .lines()
        .map(|l| l.split(',').map(String::from).collect::<Vec<_>>());
    let header = lines.next().unwrap();
    (header, lines.collect())
}

/// `optimize aggregate` on the shared batch, once.
fn aggregated() -> &'static PathBuf {
    static OUT: OnceLock<PathBuf> = OnceLock::new();
    OUT.get_or_init(|| {
        let out = shared().join("out");
        let o = Command::new(BIN)
            .arg("aggregate")
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        out
    })
}

#[test]
fn cohort_csv_agrees_with_every_runs_solution_json() {
    let out = aggregated();
    let (h, rows) = read_cohort(&out.join("cohort.csv"));
    assert_eq!(rows.len(), 2);
    let col = |name: &str| {
        h.iter()
            .position(|c| c == name)
            .unwrap_or_else(|| panic!("no column {name}"))
    };
    let num = |r: &Vec<String>, name: &str| -> f64 { r[col(name)].parse().unwrap() };
    for r in &rows {
        let sol = json(&out.join(&r[col("id")]).join("solution.json"));
        let f = |ptr: &str| sol.pointer(ptr).and_then(Value::as_f64).unwrap();
        assert_eq!(
            r[col("verdict")],
            sol["rehab"]["verdict"]["status"].as_str().unwrap()
        );
        assert_eq!(r[col("safe")], sol["rehab"]["safe"].to_string());
        assert_eq!(num(r, "solve_seconds"), f("/solve_seconds"));
        assert_eq!(num(r, "week"), f("/rehab/week"));
        assert_eq!(num(r, "total_thrust_n"), f("/rehab/total_mean_thrust"));
        let pct = "/prescription/operated_vs_healthy";
        assert_eq!(
            num(r, "demand_knee_peak_torque_pct"),
            f(&format!("{pct}/peak_torque_pct/1"))
        );
        assert_eq!(
            num(r, "demand_mean_power_pct"),
            f(&format!("{pct}/mean_power_pct"))
        );
        for (i, role) in ["operated", "healthy"].iter().enumerate() {
            let leg = &sol["prescription"]["legs"][i];
            assert_eq!(leg["role"], *role);
            let g = |k: &str| leg.pointer(k).and_then(Value::as_f64).unwrap();
            assert_eq!(
                num(r, &format!("{role}_knee_flexion_min_deg")),
                g("/knee_flexion_deg/0")
            );
            assert_eq!(
                num(r, &format!("{role}_knee_flexion_max_deg")),
                g("/knee_flexion_deg/1")
            );
            assert_eq!(
                num(r, &format!("{role}_hip_flexion_max_deg")),
                g("/hip_flexion_deg/1")
            );
            assert_eq!(num(r, &format!("{role}_thrust_n")), g("/thrust_n"));
            assert_eq!(num(r, &format!("{role}_mean_power_w")), g("/mean_power_w"));
        }
    }
    let by_id = |id: &str| rows.iter().find(|r| r[col("id")] == id).unwrap().clone();
    assert_eq!(by_id("left20")[col("status")], "done");
    assert_eq!(by_id("left20")[col("rehab.operated_side")], "left");
    assert_eq!(by_id("right8")[col("status")], "not_safe");
    assert_eq!(by_id("right8")[col("rehab.uncertainty.samples")], "8");
}

#[test]
fn cohort_html_renders_in_headless_chromium() {
    use common::browser::{chromium, headless, png_size};
    let Some(browser) = chromium() else {
        if std::env::var("SWIMLEG_SKIP_BROWSER").as_deref() == Ok("1") {
            eprintln!("skipped: no chromium and SWIMLEG_SKIP_BROWSER=1");
            return;
        }
        panic!("headless Chromium is needed: apt-get install -y chromium (or set SWIMLEG_SKIP_BROWSER=1)");
    };
    let out = aggregated();
    let page = out.join("cohort.html");
    let profile = shared().join("chromium-profile");
    let shot = shared().join("cohort.png");
    let r = headless(
        &browser,
        &page,
        &profile,
        &[
            "--window-size=900,1200",
            &format!("--screenshot={}", shot.display()),
        ],
    );
    assert!(r.status.success(), "{}", stderr(&r));
    assert_eq!(png_size(&std::fs::read(&shot).unwrap()), (900, 1200));
    let r = headless(&browser, &page, &profile, &["--dump-dom"]);
    assert!(r.status.success());
    let dom = String::from_utf8_lossy(&r.stdout);
    assert!(
        dom.contains("2 runs: 1 safe, 1 not safe, 0 failed"),
        "{dom}"
    );
    let not_safe = &dom[dom.find("id=\"not-safe\"").expect("a not-safe section")..];
    let row = &not_safe[not_safe
        .find("id=\"run-right8\"")
        .expect("the NOT SAFE run listed")..];
    assert!(
        row.contains("8 Monte Carlo samples, at least 20 needed"),
        "{row}"
    );
    assert!(!not_safe[..not_safe.find("</section>").unwrap()].contains("left20"));
    for fig in [
        "fig-operated_knee_flexion_max_deg",
        "fig-operated_mean_power_w",
        "fig-run_seconds",
    ] {
        let f = &dom[dom
            .find(&format!("id=\"{fig}\""))
            .unwrap_or_else(|| panic!("no {fig}"))..];
        let f = &f[..f.find("</figure>").unwrap()];
        assert!(
            f.contains("<svg") && f.matches("<rect").count() >= 3,
            "{fig} lacks its SVG bars"
        );
    }
}

/// A manifest that must be refused before any run: exit 2, one line on
/// stderr naming the manifest, the line and the field.
fn refused(name: &str, text: &str, args: &[&str], line: usize, field: &str) {
    let d = folder(name);
    std::fs::write(d.join(name), text).unwrap();
    let out = d.join("out");
    let mut a = vec!["--out", out.to_str().unwrap()];
    a.extend_from_slice(args);
    let o = batch(&d, name, &a);
    assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
    let err = stderr(&o);
    assert_eq!(err.lines().count(), 1, "{name}: {err}");
    assert!(err.contains(&format!("{name}:{line}:")), "{name}: {err}");
    assert!(err.contains(&format!("field `{field}`")), "{name}: {err}");
    assert!(!out.join("batch.log").exists() || logged(&out, "started").is_empty());
}

#[test]
fn malformed_manifests_exit_2_with_one_line_naming_line_and_field() {
    refused(
        "unknown.csv",
        "id,rehab.weeek\na,3\n",
        &[],
        1,
        "rehab.weeek",
    );
    refused(
        "ignored.csv",
        "id,rehab.support.kind,rehab.support.speed\na,wall,0.5\n",
        &[],
        2,
        "rehab.support.speed",
    );
    refused(
        "type.csv",
        "id,rehab.week\n# comment\na,three\n",
        &[],
        3,
        "rehab.week",
    );
    refused(
        "type.jsonl",
        "{\"id\": \"a\", \"rehab.operated_side\": 1}\n",
        &[],
        1,
        "rehab.operated_side",
    );
    refused("range.csv", "id,rehab.week\na,300\n", &[], 2, "rehab.week");
    refused("empty.csv", "", &[], 1, "id");
    refused("comments.csv", "# nothing but a comment\n", &[], 1, "id");
    refused("noid.csv", "name,rehab.week\na,3\n", &[], 1, "id");
    // the first `a` is valid and would run: --check validates only
    refused(
        "duplicate.csv",
        "id,rehab.week\na,3\na,4\n",
        &["--check"],
        3,
        "id",
    );
    // SLURM_ARRAY_TASK_ID picks the row: row 1 (line 3) is the bad one
    let d = folder("env_row");
    std::fs::write(d.join("m.csv"), "id,rehab.week\nok,3\nbad,-1\n").unwrap();
    let o = Command::new(BIN)
        .args(["batch", "--template"])
        .arg(d.join("template.json"))
        .arg("--manifest")
        .arg(d.join("m.csv"))
        .arg("--out")
        .arg(d.join("out"))
        .env("SLURM_ARRAY_TASK_ID", "1")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("m.csv:3:"), "{}", stderr(&o));
    assert!(!d.join("out/ok").exists());
}

#[test]
fn manifest_cells_reach_the_template_by_path() {
    let d = folder("paths");
    std::fs::write(
        d.join("m.csv"),
        "id, rehab.intensity.peak_torque, rehab.kick.frequency, rehab.intensity.peak_torque.1\n\
         a, \"[50, 30, 0, 0]\", 1.4,\n\
         b, , , 35\n",
    )
    .unwrap();
    let plan = swimleg::cohort::plan(&d.join("template.json"), &d.join("m.csv"), None).unwrap();
    assert!(plan.bad.is_empty(), "{:?}", plan.bad);
    let peak = |i: usize| {
        plan.rows[i]
            .problem
            .rehab
            .as_ref()
            .unwrap()
            .intensity
            .peak_torque
            .clone()
    };
    let freq = |i: usize| plan.rows[i].problem.rehab.as_ref().unwrap().kick.frequency;
    assert_eq!(peak(0), [50.0, 30.0, 0.0, 0.0]);
    assert_eq!(freq(0), 1.4);
    assert_eq!(peak(1), [60.0, 35.0, 0.0, 0.0]);
    // an empty cell keeps the template's frequency
    let template: Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("template.json")).unwrap()).unwrap();
    assert_eq!(
        freq(1),
        template["rehab"]["kick"]["frequency"].as_f64().unwrap()
    );
    assert_ne!(freq(1), 1.4);
    assert_eq!(plan.rows[1].problem.name, "b");
    assert_ne!(plan.rows[0].hash, plan.rows[1].hash);
    // the same row again hashes the same
    let again = swimleg::cohort::plan(&d.join("template.json"), &d.join("m.csv"), Some(1)).unwrap();
    assert_eq!(again.rows[0].hash, plan.rows[1].hash);
}
