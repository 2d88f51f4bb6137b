//! The `optimize` binary on bad input: every bad problem or data file is
//! rejected with exit code 2 and exactly one line on stderr that names the
//! file and the offending field (or line:column for JSON syntax errors),
//! never a panic, and never writes or damages results.
//!
//! Each test works in its own fresh directory under the system temp dir and
//! writes its (bad) files there, derived from the shipped `problems/*.json`.

use serde_json::{json, Value};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_optimize");

/// A fresh, empty directory unique to one test, removed when dropped.
struct Sandbox {
    dir: PathBuf,
}

impl Sandbox {
    fn new(test: &str) -> Self {
        let dir =
            std::env::temp_dir().join(format!("swimleg-cli-errors-{}-{test}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).expect("create sandbox");
        Self { dir }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// Write `text` to `name` in the sandbox and return its path.
    fn write(&self, name: &str, text: &str) -> PathBuf {
        let p = self.path(name);
        fs::write(&p, text).expect("write fixture");
        p
    }

    /// Write a JSON value (pretty, so errors have real line numbers).
    fn write_json(&self, name: &str, v: &Value) -> PathBuf {
        self.write(name, &serde_json::to_string_pretty(v).unwrap())
    }

    /// Run the binary in the sandbox with `args`.
    fn run(&self, args: &[&str]) -> Output {
        Command::new(BIN)
            .args(args)
            .current_dir(&self.dir)
            .env("RUST_BACKTRACE", "0")
            .output()
            .expect("run optimize")
    }

    /// `optimize --problem FILE --out OUT`.
    fn run_problem(&self, problem: &Path, out: &Path) -> Output {
        self.run(&[
            "--problem",
            problem.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
    }

    /// `optimize check --problem FILE`.
    fn check(&self, problem: &Path) -> Output {
        self.run(&["check", "--problem", problem.to_str().unwrap()])
    }
}

impl Drop for Sandbox {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.dir);
    }
}

/// A shipped problem file, parsed.
fn shipped(name: &str) -> Value {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("problems")
        .join(name);
    serde_json::from_str(&fs::read_to_string(&p).expect("shipped problem")).expect("valid JSON")
}

/// b3_truth.json shortened to 1 s: a fast, good simulate problem.
fn good_simulate() -> Value {
    let mut v = shipped("b3_truth.json");
    v["simulation"]["duration"] = json!(1.0);
    v
}

/// bench_b1.json: a good optimize problem.
fn good_optimize() -> Value {
    shipped("bench_b1.json")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Line and column right after `path` in the message (`PATH:L:C: ...`).
fn position_after(msg: &str, path: &str) -> Option<(usize, usize)> {
    let rest = &msg[msg.find(path)? + path.len()..];
    let mut it = rest.strip_prefix(':')?.splitn(3, ':');
    let line = it.next()?.parse().ok()?;
    let col = it.next()?.parse().ok()?;
    Some((line, col))
}

/// The contract for bad input: exit 2, nothing on stdout, exactly one line
/// on stderr (one trailing newline) starting `error: `, naming `file` and
/// containing every needle, no panic. Returns the line.
#[track_caller]
fn assert_bad(out: &Output, file: &Path, needles: &[&str]) -> String {
    let err = stderr(out);
    assert_eq!(
        out.status.code(),
        Some(2),
        "exit code {:?}, stderr: {err:?}",
        out.status.code()
    );
    assert!(!err.contains("panicked"), "panic: {err:?}");
    assert!(
        err.ends_with('\n') && err.matches('\n').count() == 1,
        "stderr is not exactly one line: {err:?}"
    );
    assert!(err.starts_with("error: "), "no `error: ` prefix: {err:?}");
    let f = file.display().to_string();
    assert!(err.contains(&f), "{f:?} not named in {err:?}");
    for n in needles {
        assert!(err.contains(n), "{n:?} missing from {err:?}");
    }
    assert!(
        out.stdout.is_empty(),
        "stdout not empty: {:?}",
        String::from_utf8_lossy(&out.stdout)
    );
    err
}

/// Run a bad problem both ways (`--problem --out` and `check --problem`):
/// both must fail with the same one line, and the run must write nothing.
#[track_caller]
fn assert_rejected(sb: &Sandbox, problem: &Path, named: &Path, needles: &[&str]) -> String {
    let out_dir = sb.path("out");
    let run = sb.run_problem(problem, &out_dir);
    let line = assert_bad(&run, named, needles);
    assert!(!out_dir.exists(), "results written for a bad problem");
    assert!(!sb.path("results").exists(), "results/ created");
    let chk = sb.check(problem);
    let line2 = assert_bad(&chk, named, needles);
    assert_eq!(line, line2, "check and run disagree");
    line
}

/// A problem that differs from `base` by `edit`, written to `name`.
fn variant(sb: &Sandbox, name: &str, base: Value, edit: impl FnOnce(&mut Value)) -> PathBuf {
    let mut v = base;
    edit(&mut v);
    sb.write_json(name, &v)
}

fn segment(length: f64, mass: f64) -> Value {
    json!({"length": length, "mass": mass, "com": 0.2, "inertia": 0.05})
}

fn custom_model(segments: Vec<Value>) -> Value {
    json!({"preset": "custom", "segments": segments, "gravity": 9.81})
}

// ---------------------------------------------------------------- syntax

#[test]
fn truncated_json_gives_line_and_column() {
    let sb = Sandbox::new("truncated");
    let text = serde_json::to_string_pretty(&good_simulate()).unwrap();
    let p = sb.write("problem.json", &text[..text.len() / 2]);
    let line = assert_rejected(&sb, &p, &p, &["EOF", "fix the JSON syntax"]);
    let (l, c) = position_after(&line, &p.display().to_string())
        .unwrap_or_else(|| panic!("no line:column after the path in {line:?}"));
    assert!(l > 1 && c > 0, "implausible position {l}:{c}");
}

#[test]
fn truncated_anywhere_is_one_line_exit_2() {
    // prefixes of every shipped problem, a sample of cut points
    let sb = Sandbox::new("truncated-any");
    for name in [
        "b3_truth.json",
        "bench_b1.json",
        "bench_b2.json",
        "fig1.json",
    ] {
        let text = serde_json::to_string_pretty(&shipped(name)).unwrap();
        for n in (0..text.len() - 1).step_by(37) {
            let p = sb.write("cut.json", &text[..n]);
            let out = sb.check(&p);
            let line = assert_bad(&out, &p, &[]);
            assert!(
                position_after(&line, &p.display().to_string()).is_some(),
                "{name} cut at {n}: no line:column in {line:?}"
            );
        }
    }
}

#[test]
fn empty_problem_file() {
    let sb = Sandbox::new("empty");
    let p = sb.write("problem.json", "");
    assert_rejected(&sb, &p, &p, &["EOF"]);
}

#[test]
fn unknown_top_level_field() {
    let sb = Sandbox::new("unknown-top");
    let p = variant(&sb, "problem.json", good_simulate(), |v| {
        v["colour"] = json!("blue")
    });
    let line = assert_rejected(
        &sb,
        &p,
        &p,
        &["field `colour`", "unknown field", "spelling"],
    );
    assert!(position_after(&line, &p.display().to_string()).is_some());
}

#[test]
fn unknown_nested_field() {
    let sb = Sandbox::new("unknown-nested");
    let p = variant(&sb, "problem.json", good_simulate(), |v| {
        v["simulation"]["stepp"] = json!(0.001)
    });
    assert_rejected(
        &sb,
        &p,
        &p,
        &["field `simulation.stepp`", "unknown field `stepp`"],
    );
}

#[test]
fn unknown_field_deeper_in_optimize() {
    let sb = Sandbox::new("unknown-deep");
    let p = variant(&sb, "problem.json", good_optimize(), |v| {
        v["optimize"]["limits"]["relative"]["uper"] = json!([1, 1, 1, 1])
    });
    assert_rejected(
        &sb,
        &p,
        &p,
        &["field `optimize.limits.relative.uper`", "unknown field"],
    );
}

#[test]
fn wrong_type() {
    let sb = Sandbox::new("wrong-type");
    let p = variant(&sb, "problem.json", good_simulate(), |v| {
        v["simulation"]["duration"] = json!("ten")
    });
    let line = assert_rejected(
        &sb,
        &p,
        &p,
        &["field `simulation.duration`", "invalid type", "\"ten\""],
    );
    assert!(position_after(&line, &p.display().to_string()).is_some());
}

#[test]
fn missing_required_field() {
    let sb = Sandbox::new("missing-field");
    let p = variant(&sb, "problem.json", good_simulate(), |v| {
        v["simulation"].as_object_mut().unwrap().remove("duration");
    });
    assert_rejected(
        &sb,
        &p,
        &p,
        &["field `simulation`", "missing field `duration`"],
    );
}

#[test]
fn nan_and_infinity_in_json_are_not_json() {
    let sb = Sandbox::new("nan-json");
    let text = serde_json::to_string_pretty(&good_simulate()).unwrap();
    assert!(text.contains("\"duration\": 1.0"));
    for bad in ["NaN", "Infinity"] {
        let p = sb.write(
            &format!("{bad}.json"),
            &text.replace("\"duration\": 1.0", &format!("\"duration\": {bad}")),
        );
        let line = assert_rejected(
            &sb,
            &p,
            &p,
            &[
                "field `simulation.duration`",
                "NaN and Infinity are not JSON numbers",
            ],
        );
        assert!(position_after(&line, &p.display().to_string()).is_some());
    }
}

#[test]
fn negative_infinity_in_json_is_not_json() {
    let sb = Sandbox::new("neg-inf-json");
    let text = serde_json::to_string_pretty(&good_simulate()).unwrap();
    let p = sb.write(
        "problem.json",
        &text.replace("\"duration\": 1.0", "\"duration\": -Infinity"),
    );
    assert_rejected(
        &sb,
        &p,
        &p,
        &[
            "field `simulation.duration`",
            "NaN and Infinity are not JSON numbers",
        ],
    );
}

// ------------------------------------------------------------ data files

#[test]
fn missing_torque_table() {
    let sb = Sandbox::new("missing-table");
    let p = variant(&sb, "problem.json", good_simulate(), |v| {
        v["torque"]["law"] = json!({"type": "table", "file": "missing.csv"})
    });
    let data = sb.path("missing.csv").display().to_string();
    assert_rejected(
        &sb,
        &p,
        &p,
        &["field `torque.law.file`", "cannot read data file", &data],
    );
}

#[test]
fn missing_adult_table() {
    let sb = Sandbox::new("missing-adult");
    let p = variant(
        &sb,
        "problem.json",
        good_simulate(),
        |v| {
            v["model"] =
                json!({"preset": "adult", "body_mass": 70.0, "height": 1.75, "table": "nope.csv"})
        },
    );
    let data = sb.path("nope.csv").display().to_string();
    assert_rejected(
        &sb,
        &p,
        &p,
        &["field `model.table`", "cannot read data file", &data],
    );
}

#[test]
fn nan_in_torque_table() {
    let sb = Sandbox::new("nan-table");
    let csv = sb.write(
        "torque.csv",
        "# a torque table\ntime,T1,T2,T3,T4\n0,0,0,0,0\n0.5,0,NaN,0,0\n1,0,0,0,0\n",
    );
    let p = variant(&sb, "problem.json", good_simulate(), |v| {
        v["torque"]["law"] = json!({"type": "table", "file": "torque.csv"})
    });
    // the data file is named, with the column and its line
    assert_rejected(&sb, &p, &csv, &["field `T2 (line 4)`", "NaN"]);
}

#[test]
fn bad_cell_and_short_row_in_torque_table() {
    let sb = Sandbox::new("bad-table");
    let p = variant(&sb, "problem.json", good_simulate(), |v| {
        v["torque"]["law"] = json!({"type": "table", "file": "torque.csv"})
    });
    let csv = sb.write("torque.csv", "time,T1,T2,T3,T4\n0,0,0,0,0\n1,0,x,0,0\n");
    assert_rejected(
        &sb,
        &p,
        &csv,
        &["field `T2 (line 3)`", "`x` is not a number"],
    );
    let csv = sb.write("torque.csv", "time,T1,T2,T3,T4\n0,0,0,0,0\n1,0,0,0\n");
    assert_rejected(&sb, &p, &csv, &["field `line 3`", "has 4 cells"]);
    let csv = sb.write(
        "torque.csv",
        "time,T1,T2,T3,T4\n0,0,0,0,0\n1,0,0,0,0\n0.5,0,0,0,0\n",
    );
    assert_rejected(
        &sb,
        &p,
        &csv,
        &["field `time (row 3)`", "does not increase"],
    );
}

// -------------------------------------------------------- model & values

#[test]
fn negative_segment_length() {
    let sb = Sandbox::new("neg-length");
    let p = variant(&sb, "problem.json", good_simulate(), |v| {
        v["model"] = custom_model(vec![
            segment(0.45, 7.0),
            segment(-0.4, 3.0),
            segment(0.2, 1.0),
            segment(0.05, 0.1),
        ])
    });
    assert_rejected(
        &sb,
        &p,
        &p,
        &["field `model.segments[1].length`", "must be > 0", "-0.4"],
    );
}

#[test]
fn negative_segment_mass() {
    let sb = Sandbox::new("neg-mass");
    let p = variant(&sb, "problem.json", good_simulate(), |v| {
        v["model"] = custom_model(vec![
            segment(0.45, 7.0),
            segment(0.4, 3.0),
            segment(0.2, -1.0),
            segment(0.05, 0.1),
        ])
    });
    assert_rejected(
        &sb,
        &p,
        &p,
        &["field `model.segments[2].mass`", "must be > 0"],
    );
}

#[test]
fn wrong_number_of_segments() {
    let sb = Sandbox::new("three-segments");
    let p = variant(&sb, "problem.json", good_simulate(), |v| {
        v["model"] = custom_model(vec![segment(0.45, 7.0); 3])
    });
    assert_rejected(&sb, &p, &p, &["field `model.segments`", "has 3 segments"]);
}

#[test]
fn zero_and_negative_duration() {
    let sb = Sandbox::new("duration");
    for d in [0.0, -1.0] {
        let p = variant(&sb, "problem.json", good_simulate(), |v| {
            v["simulation"]["duration"] = json!(d)
        });
        assert_rejected(&sb, &p, &p, &["field `simulation.duration`", "must be > 0"]);
    }
}

#[test]
fn zero_and_negative_step() {
    let sb = Sandbox::new("step");
    for s in [0.0, -0.001] {
        let p = variant(&sb, "problem.json", shipped("fig1.json"), |v| {
            v["simulation"]["duration"] = json!(1.0);
            v["simulation"]["step"] = json!(s);
        });
        assert_rejected(&sb, &p, &p, &["field `simulation.step`", "must be > 0"]);
    }
}

#[test]
fn missing_problem_file() {
    let sb = Sandbox::new("no-problem");
    let p = sb.path("does-not-exist.json");
    assert_rejected(&sb, &p, &p, &["cannot read the problem file"]);
}

#[test]
fn no_problem_given() {
    let sb = Sandbox::new("no-args");
    let out = sb.run(&[]);
    assert_eq!(out.status.code(), Some(2));
    let err = stderr(&out);
    assert_eq!(err.matches('\n').count(), 1, "{err:?}");
    assert!(
        err.contains("--problem") && !err.contains("panicked"),
        "{err:?}"
    );
}

// ------------------------------------------------------------------ check

#[test]
fn check_good_files_exit_0() {
    let sb = Sandbox::new("check-good");
    for (name, v) in [
        ("sim.json", good_simulate()),
        ("opt.json", good_optimize()),
        ("b2.json", shipped("bench_b2.json")),
    ] {
        let p = sb.write_json(name, &v);
        let out = sb.check(&p);
        assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
        assert!(out.stderr.is_empty(), "{}", stderr(&out));
        let so = String::from_utf8_lossy(&out.stdout);
        assert!(
            so.contains(&p.display().to_string()) && so.contains("ok"),
            "{so:?}"
        );
    }
    // check writes nothing
    assert!(!sb.path("results").exists());
}

#[test]
fn check_bad_file_same_line_as_run() {
    let sb = Sandbox::new("check-bad");
    let p = variant(&sb, "problem.json", good_simulate(), |v| {
        v["simulation"]["stepp"] = json!(0.01)
    });
    // assert_rejected compares the two lines
    assert_rejected(&sb, &p, &p, &["field `simulation.stepp`"]);
}

#[test]
fn check_reads_optimize_data_files() {
    let sb = Sandbox::new("check-opt-data");
    let p = variant(&sb, "ref.json", shipped("bench_b2.json"), |v| {
        v["optimize"]["objective"]["tracking"]["reference"] = json!({"table": "ref_missing.csv"});
        v["optimize"]["initial_guess"] = json!("linear");
    });
    assert_rejected(
        &sb,
        &p,
        &p,
        &["field `optimize.objective.tracking.reference.table`"],
    );
    let p = variant(&sb, "guess.json", good_optimize(), |v| {
        v["optimize"]["initial_guess"] = json!({"solution": "sol_missing.json"})
    });
    assert_rejected(&sb, &p, &p, &["field `optimize.initial_guess.solution`"]);
}

// --------------------------------------------------------------- optimize

#[test]
fn optimize_lower_bound_above_upper() {
    let sb = Sandbox::new("opt-bounds");
    let p = variant(&sb, "problem.json", good_optimize(), |v| {
        v["optimize"]["limits"]["relative"]["lower"][1] = json!(0.9)
    });
    assert_rejected(
        &sb,
        &p,
        &p,
        &[
            "field `optimize.limits.relative.lower[1]`",
            "above the upper bound",
        ],
    );
    let p = variant(&sb, "problem.json", good_optimize(), |v| {
        v["optimize"]["limits"]["torque"]["lower"][3] = json!(60)
    });
    assert_rejected(&sb, &p, &p, &["field `optimize.limits.torque.lower[3]`"]);
}

#[test]
fn optimize_boundary_state_outside_joint_limits() {
    let sb = Sandbox::new("opt-boundary");
    // knee of the final state bent to q2 = 1.07 rad, limit 0.8
    let p = variant(&sb, "problem.json", good_optimize(), |v| {
        v["optimize"]["final_state"]["phi"][1] = json!(0.0)
    });
    assert_rejected(
        &sb,
        &p,
        &p,
        &[
            "field `optimize.final_state.phi[1]`",
            "outside the joint limits",
        ],
    );
    // hip of the initial state outside absolute limits
    let p = variant(&sb, "problem.json", good_optimize(), |v| {
        v["optimize"]["limits"]["absolute"] =
            json!({"lower": [-1.0, null, null, null], "upper": [0.0, null, null, null]})
    });
    assert_rejected(
        &sb,
        &p,
        &p,
        &[
            "field `optimize.initial_state.phi[0]`",
            "absolute-angle limits",
        ],
    );
}

#[test]
fn optimize_zero_intervals() {
    let sb = Sandbox::new("opt-intervals");
    let p = variant(&sb, "problem.json", good_optimize(), |v| {
        v["optimize"]["intervals"] = json!(0)
    });
    assert_rejected(
        &sb,
        &p,
        &p,
        &["field `optimize.intervals`", "too few mesh intervals"],
    );
    // the same through the command-line override of a good file
    let good = sb.write_json("good.json", &good_optimize());
    let out_dir = sb.path("out");
    let out = sb.run(&[
        "--problem",
        good.to_str().unwrap(),
        "--intervals",
        "0",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert_bad(&out, &good, &["field `optimize.intervals`"]);
    assert!(!out_dir.exists());
}

// ---------------------------------------------------- outputs, atomicity

const OUTPUTS: [&str; 4] = ["trajectory.csv", "angles.svg", "torques.svg", "stick.svg"];

#[test]
fn good_simulate_writes_results() {
    let sb = Sandbox::new("good-run");
    let p = sb.write_json("problem.json", &good_simulate());
    let out_dir = sb.path("out");
    let out = sb.run_problem(&p, &out_dir);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert!(out.stderr.is_empty(), "{}", stderr(&out));
    let csv = fs::read_to_string(out_dir.join("trajectory.csv")).expect("trajectory.csv");
    let mut lines = csv.lines();
    let header = lines.next().expect("header");
    assert!(
        header.starts_with("t,phi1,phi2,phi3,phi4,dphi1,dphi2,dphi3,dphi4"),
        "{header:?}"
    );
    let ncol = header.split(',').count();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|c| c.parse().expect("number")).collect())
        .collect();
    assert_eq!(rows.len(), 101, "1 s every 0.01 s");
    assert!(rows.iter().all(|r| r.len() == ncol));
    assert_eq!(rows[0][0], 0.0);
    assert!((rows[100][0] - 1.0).abs() < 1e-12);
    for f in &OUTPUTS[1..] {
        let svg = fs::read_to_string(out_dir.join(f)).unwrap_or_else(|_| panic!("{f} missing"));
        assert!(svg.contains("<svg"), "{f} is not an SVG");
    }
    // no stray temporaries from the atomic writes
    for e in fs::read_dir(&out_dir).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.contains(".tmp"), "left over {name}");
    }
}

#[test]
fn failed_run_keeps_earlier_results() {
    let sb = Sandbox::new("atomic");
    let good = sb.write_json("good.json", &good_simulate());
    let out_dir = sb.path("out");
    let out = sb.run_problem(&good, &out_dir);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let before: Vec<Vec<u8>> = OUTPUTS
        .iter()
        .map(|f| fs::read(out_dir.join(f)).expect("result file"))
        .collect();

    let text = serde_json::to_string_pretty(&good_simulate()).unwrap();
    sb.write("nan.csv", "time,a,b,c,d\n0,0,0,0,0\n1,nan,0,0,0\n");
    let bads = [
        variant(&sb, "table.json", good_simulate(), |v| {
            v["torque"]["law"] = json!({"type": "table", "file": "missing.csv"})
        }),
        variant(&sb, "nan_table.json", good_simulate(), |v| {
            v["torque"]["law"] = json!({"type": "table", "file": "nan.csv"})
        }),
        variant(&sb, "unknown.json", good_simulate(), |v| {
            v["simulation"]["stepp"] = json!(0.1)
        }),
        sb.write("truncated.json", &text[..text.len() / 3]),
    ];
    for bad in &bads {
        let out = sb.run_problem(bad, &out_dir);
        assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
        assert!(!stderr(&out).contains("panicked"));
        for (f, b) in OUTPUTS.iter().zip(&before) {
            let now = fs::read(out_dir.join(f)).unwrap_or_else(|_| panic!("{f} destroyed"));
            assert!(now == *b, "{f} changed by the failed run {}", bad.display());
        }
    }
}

// ------------------------------------------------- bugs found (ignored)

#[test]
fn tiny_output_interval_is_rejected_not_panic() {
    let sb = Sandbox::new("tiny-output");
    let p = variant(&sb, "problem.json", good_simulate(), |v| {
        v["simulation"]["output_interval"] = json!(1e-300)
    });
    assert_rejected(&sb, &p, &p, &["field `simulation.output_interval`"]);
}

#[test]
fn samples_do_not_pass_the_duration() {
    let sb = Sandbox::new("output-past-end");
    let p = variant(&sb, "problem.json", good_simulate(), |v| {
        v["simulation"]["output_interval"] = json!(0.4)
    });
    let out_dir = sb.path("out");
    let out = sb.run_problem(&p, &out_dir);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let csv = fs::read_to_string(out_dir.join("trajectory.csv")).unwrap();
    let last: f64 = csv
        .lines()
        .last()
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(last <= 1.0 + 1e-12, "last sample at t = {last}");
}

#[test]
fn dot_dot_name_is_rejected() {
    let sb = Sandbox::new("dotdot-name");
    let p = variant(&sb, "problem.json", good_simulate(), |v| {
        v["name"] = json!("..")
    });
    let out = sb.check(&p);
    assert_bad(&out, &p, &["field `name`"]);
}

// ---------------------------------------------------------------- water

#[test]
fn water_section_errors_name_the_field() {
    let sb = Sandbox::new("water");
    let p = variant(&sb, "typo.json", shipped("bench_w2.json"), |v| {
        v["water"] = json!({"drag_coeficient": 1.0})
    });
    assert_rejected(
        &sb,
        &p,
        &p,
        &["field `water.drag_coeficient`", "unknown field"],
    );
    let p = variant(&sb, "negative.json", shipped("bench_w2.json"), |v| {
        v["water"] = json!({"density": -1000.0})
    });
    assert_rejected(&sb, &p, &p, &["field `water.density`"]);
    let p = variant(&sb, "tissue.json", shipped("bench_w2.json"), |v| {
        v["water"] = json!({"tissue_density": [1050, 0, 1100, 1100]})
    });
    assert_rejected(&sb, &p, &p, &["field `water.tissue_density[1]`"]);
    let p = variant(&sb, "posture.json", shipped("bench_w2.json"), |v| {
        v["posture"] = json!("sideways")
    });
    assert_rejected(&sb, &p, &p, &["field `posture`"]);
}

#[test]
fn thrust_on_a_dry_leg_and_a_second_leg_without_a_period_are_rejected() {
    let sb = Sandbox::new("thrust-dry");
    let p = variant(&sb, "dry.json", shipped("bench_b1.json"), |v| {
        v["optimize"]["cycle"] = json!({"min_mean_thrust": 1.0})
    });
    assert_rejected(
        &sb,
        &p,
        &p,
        &["field `optimize.cycle.min_mean_thrust`", "water"],
    );
    let p = variant(&sb, "legs.json", shipped("bench_w1.json"), |v| {
        v["second_leg"] = json!({"phase_lag": 0.5})
    });
    assert_rejected(&sb, &p, &p, &["field `second_leg`", "cosine"]);
}

// ------------------------------------------- issue 13: bounded rehab input

/// A sentinel "earlier result" in `out/`, that a rejected run must leave alone.
fn earlier_result(sb: &Sandbox) -> (PathBuf, Vec<u8>) {
    let out = sb.path("out");
    fs::create_dir_all(&out).unwrap();
    let text = b"{\"earlier\": true}".to_vec();
    fs::write(out.join("solution.json"), &text).unwrap();
    (out, text)
}

/// Rejected at load by the run and by `check` with exit 2 and one line
/// naming the field; the earlier result in `out/` untouched.
#[track_caller]
fn assert_refused(sb: &Sandbox, p: &Path, needles: &[&str]) -> String {
    let (out, before) = earlier_result(sb);
    let run = sb.run_problem(p, &out);
    let line = assert_bad(&run, p, needles);
    assert_eq!(
        fs::read(out.join("solution.json")).unwrap(),
        before,
        "earlier result changed"
    );
    assert_eq!(fs::read_dir(&out).unwrap().count(), 1, "files written");
    let chk = sb.check(p);
    assert_eq!(assert_bad(&chk, p, needles), line, "check and run disagree");
    line
}

/// A named edit of a problem and what its rejection must say.
type Case<N> = (&'static str, Box<dyn Fn(&mut Value)>, N);

fn rehab_knee() -> Value {
    shipped("rehab_knee.json")
}

#[test]
fn oversized_rehab_counts_are_refused_at_load() {
    let sb = Sandbox::new("rehab-counts");
    let cases: Vec<Case<&str>> = vec![
        (
            "samples",
            Box::new(|v| v["rehab"]["uncertainty"]["samples"] = json!(1_000_000_000u64)),
            "rehab.uncertainty.samples",
        ),
        (
            "cycles",
            Box::new(|v| v["rehab"]["uncertainty"]["cycles"] = json!(100_000_000u64)),
            "rehab.uncertainty.cycles",
        ),
        (
            "cycles0",
            Box::new(|v| v["rehab"]["uncertainty"]["cycles"] = json!(0)),
            "rehab.uncertainty.cycles",
        ),
        (
            "scenarios",
            Box::new(|v| v["rehab"]["scenarios"] = json!(100_000)),
            "rehab.scenarios",
        ),
        (
            "intervals",
            Box::new(|v| v["rehab"]["intervals"] = json!(1_000_000)),
            "rehab.intervals",
        ),
        (
            "iterations",
            Box::new(|v| v["rehab"]["max_iterations"] = json!(0)),
            "rehab.max_iterations",
        ),
        (
            "iterations_big",
            Box::new(|v| v["rehab"]["max_iterations"] = json!(10_000_000)),
            "rehab.max_iterations",
        ),
    ];
    for (tag, edit, field) in cases {
        let p = variant(&sb, &format!("{tag}.json"), rehab_knee(), |v| edit(v));
        let line = assert_refused(&sb, &p, &[&format!("field `{field}`"), "allowed range"]);
        assert!(!line.contains("optimize."), "{line}");
    }
}

#[test]
fn implausible_rehab_magnitudes_are_refused_at_load() {
    let sb = Sandbox::new("rehab-magnitudes");
    let cases: Vec<Case<&[&str]>> = vec![
        (
            "torque",
            Box::new(|v| v["rehab"]["intensity"]["peak_torque"] = json!([1e308, 40, 0, 0])),
            &["rehab.intensity.peak_torque[0]", "allowed range 0-300 N m"],
        ),
        (
            "zero",
            Box::new(|v| v["rehab"]["intensity"]["peak_torque"] = json!([0, 0, 0, 0])),
            &["rehab.intensity.peak_torque", "no joint can drive"],
        ),
        (
            "thrust",
            Box::new(|v| v["rehab"]["target_thrust"] = json!(1e6)),
            &["rehab.target_thrust", "allowed range 0-100 N"],
        ),
        (
            "power",
            Box::new(|v| v["rehab"]["intensity"]["max_mean_power"] = json!(1e9)),
            &["rehab.intensity.max_mean_power", "500 W"],
        ),
        (
            "margin",
            Box::new(|v| v["rehab"]["margin_deg"] = json!(90)),
            &["rehab.margin_deg", "allowed range 0-20 deg"],
        ),
        (
            "limits",
            Box::new(|v| v["rehab"]["extra_limits"] = json!({"hip_flexion": [-500, 1000]})),
            &[
                "rehab.extra_limits.hip_flexion",
                "anatomical range -30 to 120 deg",
            ],
        ),
        (
            "ankle",
            Box::new(|v| v["rehab"]["extra_limits"] = json!({"ankle_dorsiflexion": [-80, 10]})),
            &[
                "rehab.extra_limits.ankle_dorsiflexion",
                "anatomical range -50 to 20 deg",
            ],
        ),
        (
            "week",
            Box::new(|v| v["rehab"]["week"] = json!(1e300)),
            &["rehab.week", "1.000e300", "allowed range 0-104"],
        ),
        (
            "day5",
            Box::new(|v| {
                v["rehab"].as_object_mut().unwrap().remove("week");
                v["rehab"]["day"] = json!(5)
            }),
            &["rehab.day", "pool entry (day 6)", "day 6"],
        ),
        (
            "weekday",
            Box::new(|v| v["rehab"]["day"] = json!(10)),
            &["rehab.day", "together with rehab.week"],
        ),
    ];
    for (tag, edit, needles) in cases {
        let p = variant(&sb, &format!("{tag}.json"), rehab_knee(), |v| edit(v));
        let line = assert_refused(&sb, &p, needles);
        assert!(line.len() < 400, "long line: {line}");
    }
}

/// A rehab problem designs one patient's kick: Model W (a reference leg)
/// or an adult leg without the patient's sex is refused at load, naming
/// the field.
#[test]
fn a_rehab_problem_without_the_patients_body_is_refused() {
    let sb = Sandbox::new("patient-body");
    let p = variant(&sb, "model_w.json", rehab_knee(), |v| {
        v["model"] = json!({"preset": "model_w"});
    });
    assert_refused(
        &sb,
        &p,
        &["field `model.preset`", "one patient's body", "\"sex\""],
    );
    let p = variant(&sb, "no_sex.json", rehab_knee(), |v| {
        v["model"] = json!({"preset": "adult", "body_mass": 75, "height": 1.75});
    });
    assert_refused(&sb, &p, &["field `model.sex`", "is missing", "female"]);
}

#[test]
fn a_free_foot_in_water_is_refused() {
    let sb = Sandbox::new("free-foot");
    let p = variant(&sb, "adult.json", rehab_knee(), |v| {
        v["model"] = json!({"preset": "adult", "body_mass": 75, "height": 1.78, "sex": "male"});
        v["water"] = json!({});
        v.as_object_mut().unwrap().remove("joints");
    });
    assert_refused(
        &sb,
        &p,
        &[
            "field `joints.stiffness`",
            "ankle is passive",
            "flap freely",
        ],
    );
}

#[test]
fn fit_starts_and_file_shapes_are_refused() {
    let sb = Sandbox::new("fit-starts-shapes");
    let p = variant(&sb, "starts.json", shipped("fit_gait.json"), |v| {
        v["fit"]["solver"]["multistart"] = json!({"starts": 10_000_000u64, "seed": 1})
    });
    let line = assert_bad(
        &sb.check(&p),
        &p,
        &["fit.solver.multistart.starts", "allowed range 1-1000"],
    );
    assert!(!line.is_empty());
    let arr = sb.write(
        "array.json",
        &format!("[{}]", serde_json::to_string(&rehab_knee()).unwrap()),
    );
    let line = assert_refused(&sb, &arr, &["holds an array, not a problem"]);
    assert!(!line.contains("[0]"), "{line}");
    let nul = variant(&sb, "nul.json", rehab_knee(), |v| {
        v["name"] = json!("knee\u{0}x")
    });
    assert_refused(&sb, &nul, &["field `name`", "control characters"]);
}

#[test]
fn command_line_overrides_name_what_they_apply_to() {
    let sb = Sandbox::new("rehab-overrides");
    let p = sb.write_json("knee.json", &rehab_knee());
    let (out, before) = earlier_result(&sb);
    let o = sb.run(&[
        "--problem",
        p.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--intervals",
        "100000",
    ]);
    let line = assert_bad(&o, &p, &["field `rehab.intervals`", "allowed range 4-500"]);
    assert!(!line.contains("Optimize"), "{line}");
    assert_eq!(fs::read(out.join("solution.json")).unwrap(), before);
    let s = sb.write_json("sim.json", &good_simulate());
    let o = sb.run(&["--problem", s.to_str().unwrap(), "--intervals", "10"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("a `simulate` problem"), "{err}");
}

#[test]
fn weeks_past_the_last_stage_and_day_entry_are_accepted() {
    let sb = Sandbox::new("rehab-weeks");
    let cases: Vec<(&str, Value)> = vec![
        ("tka8", {
            let mut v = rehab_knee();
            v["rehab"]["week"] = json!(8);
            v
        }),
        ("tka8_surgeon", {
            let mut v = rehab_knee();
            v["rehab"]["week"] = json!(8);
            v["rehab"]["extra_limits"] = json!({"knee_flexion": [0, 120]});
            v
        }),
        ("acl6", {
            let mut v = rehab_knee();
            v["rehab"]["protocol"] = json!("acl");
            v["rehab"]["week"] = json!(6);
            v
        }),
        ("tka_day6", {
            let mut v = rehab_knee();
            v["rehab"].as_object_mut().unwrap().remove("week");
            v["rehab"]["day"] = json!(6);
            v
        }),
    ];
    for (tag, v) in cases {
        let p = sb.write_json(&format!("{tag}.json"), &v);
        let o = sb.check(&p);
        assert_eq!(o.status.code(), Some(0), "{tag}: {}", stderr(&o));
    }
}

#[test]
fn bench_of_a_rehab_problem_is_refused() {
    let sb = Sandbox::new("bench-rehab");
    let p = sb.write("knee.json", &shipped("rehab_knee.json").to_string());
    let out = sb.run(&["bench", "--problem", p.to_str().unwrap()]);
    assert_bad(&out, &p, &["`rehab`", "task: optimize"]);
}

#[test]
fn bench_of_a_simulate_problem_is_refused() {
    let sb = Sandbox::new("bench-simulate");
    let p = sb.write("sim.json", &good_simulate().to_string());
    let out = sb.run(&["bench", "--problem", p.to_str().unwrap()]);
    assert_bad(&out, &p, &["`task`", "task: optimize"]);
}

/// Every shipped problem passes `optimize check` (exit 0, nothing on stderr):
/// the check runs the same set-up as the run, amputee legs included.
#[test]
fn every_shipped_problem_passes_check() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("problems");
    let mut names: Vec<PathBuf> = fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    names.sort();
    assert!(names.len() > 10, "{names:?}");
    for p in names {
        let o = Command::new(BIN)
            .args(["check", "--problem", p.to_str().unwrap()])
            .output()
            .unwrap();
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}: {}",
            p.display(),
            String::from_utf8_lossy(&o.stderr)
        );
    }
}

#[test]
fn an_angle_row_past_the_mesh_is_refused() {
    let sb = Sandbox::new("angle-row");
    let p = variant(&sb, "problem.json", good_optimize(), |v| {
        let n = v["optimize"]["intervals"].as_u64().unwrap();
        v["optimize"]["angle_rows"] = json!([{"terms": [[n, 0, 1.0]], "lower": 0.1}]);
    });
    assert_rejected(&sb, &p, &p, &["optimize.angle_rows[0]", "node below"]);
}

#[test]
fn a_hip_arc_without_the_taught_technique_is_refused() {
    let sb = Sandbox::new("hip-arc");
    // rehab_knee without its technique: the default, "free"
    let p = variant(&sb, "problem.json", shipped("rehab_knee.json"), |v| {
        v["rehab"].as_object_mut().unwrap().remove("technique");
        v["rehab"]["kick"]["hip_arc"] = json!(15)
    });
    assert_rejected(&sb, &p, &p, &["rehab.kick.hip_arc", "taught"]);
}

/// A 3D kick's `leg3d` section: an unknown axis, reversed or non-finite
/// limits, a start outside its range, a term the 3D leg does not take, and
/// a rehab problem each give one line naming the field, exit 2.
#[test]
fn bad_leg3d_sections_are_refused() {
    let sb = Sandbox::new("leg3d");
    let base = shipped("kick3d_turned_out.json");
    type Edit = Box<dyn FnOnce(&mut Value)>;
    let cases: Vec<(&str, Edit, Vec<&str>)> = vec![
        (
            "axis.json",
            Box::new(|v| v["leg3d"]["locked"] = json!(["hip_twist"])),
            vec!["leg3d.locked", "hip_twist", "hip_rotation"],
        ),
        (
            "reversed.json",
            Box::new(|v| v["leg3d"]["limits"]["hip_adduction"] = json!([0.2, -0.2])),
            vec!["leg3d.limits.hip_adduction", "lower"],
        ),
        (
            "huge.json",
            Box::new(|v| v["leg3d"]["limits"]["ankle_inversion"] = json!([-9.0, 0.2])),
            vec!["leg3d.limits.ankle_inversion", "pi/2"],
        ),
        (
            "start.json",
            Box::new(|v| v["leg3d"]["initial"]["hip_adduction"] = json!(1.0)),
            vec!["leg3d.initial.hip_adduction", "outside"],
        ),
        (
            "springs.json",
            Box::new(|v| v["leg3d"]["springs"]["hip_rotation"] = json!([-1.0, 0.0])),
            vec!["leg3d.springs.hip_rotation", ">= 0"],
        ),
        (
            "power.json",
            Box::new(|v| v["optimize"]["cycle"]["max_mean_power"] = json!(40.0)),
            vec!["optimize", "mean-power ceiling", "3D"],
        ),
        (
            "unknown.json",
            Box::new(|v| v["leg3d"]["stifness"] = json!({})),
            vec!["leg3d", "stifness"],
        ),
        (
            "protocol.json",
            Box::new(|v| v["leg3d"]["precautions"] = json!({"protocol": "tha_lateral", "week": 8})),
            vec!["leg3d.precautions.protocol", "tha_posterior"],
        ),
        (
            "week.json",
            Box::new(|v| {
                v["leg3d"]["precautions"] = json!({"protocol": "tha_posterior", "week": -3})
            }),
            vec!["leg3d.precautions.week", "0 to 104"],
        ),
        (
            "margin.json",
            Box::new(|v| v["leg3d"]["margin_deg"] = json!(45)),
            vec!["leg3d.margin_deg", "0 to 10"],
        ),
        (
            "kick.json",
            Box::new(|v| v["leg3d"]["kick"] = json!("eggbeater")),
            vec!["leg3d", "eggbeater"],
        ),
        (
            "samples.json",
            Box::new(|v| v["leg3d"]["uncertainty"] = json!({"samples": 3})),
            vec!["leg3d.uncertainty", "20 to 1000"],
        ),
    ];
    for (name, edit, needles) in cases {
        let p = variant(&sb, name, base.clone(), edit);
        assert_rejected(&sb, &p, &p, &needles);
    }
    let p = variant(&sb, "rehab.json", shipped("rehab_knee.json"), |v| {
        v["leg3d"] = json!({})
    });
    assert_rejected(&sb, &p, &p, &["leg3d", "rehab"]);
}
