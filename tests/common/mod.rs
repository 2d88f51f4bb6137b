//! Helpers shared by the integration tests (each test file that needs them
//! says `mod common;`): loading problem files, fresh temporary directories,
//! seeded uniform draws, benchmark fixtures, and [`nlp_check`], the
//! finite-difference harness every NLP implementation runs.

#![allow(dead_code)]

pub mod browser;
pub mod nlp_check;

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use swimleg::model::{PlanarChain, NSEG};
use swimleg::ocp::Scheme;
use swimleg::spec::ocp::OcpSpec;
use swimleg::spec::problem::{self, Problem};
use swimleg::torque::TorqueLaw;
use swimleg::transcription::Transcribed;

/// A path relative to the repository root.
pub fn manifest(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// A problem file (path relative to the repository root), loaded and
/// checked, with its full path.
pub fn load(p: &str) -> (Problem, PathBuf) {
    let file = manifest(p);
    (problem::load(&file).expect("problem loads"), file)
}

/// A problem from its text, as if read from `name` (leaked, so that error
/// messages and relative paths can name it for the whole test).
pub fn parse(text: &str, name: &str) -> (Problem, &'static Path) {
    let file: &'static Path = Box::leak(Path::new(name).to_path_buf().into_boxed_path());
    (problem::parse(file, text).expect("problem parses"), file)
}

/// The `optimize` section and the chain of a shipped problem (`problems/NAME`).
pub fn optimize(name: &str) -> (OcpSpec, PlanarChain<NSEG>, PathBuf) {
    let path = manifest("problems").join(name);
    let text = std::fs::read_to_string(&path).expect("problem file readable");
    let prob = problem::parse(&path, &text).expect("problem parses");
    let spec = prob.optimize.clone().expect("an optimize section");
    let chain = prob.chain(&path).expect("chain builds");
    (spec, chain, path)
}

/// A shipped optimize problem (`problems/NAME`) transcribed with `scheme` on
/// `intervals` intervals.
pub fn transcribed(name: &str, scheme: Scheme, intervals: usize) -> Transcribed {
    let (mut spec, chain, path) = optimize(name);
    spec.intervals = intervals;
    spec.transcription = scheme;
    swimleg::spec::ocp::transcribe(&spec, &path, chain).expect("problem transcribes")
}

/// problems/rehab_knee.json as the free kick with a thrust target it shipped
/// as before it became a taught kick (technique "free", 1.6 Hz, 4 N from
/// both legs, no hip arc): the template of the tests of a least-effort kick
/// asked for thrust.
pub fn free_knee_kick() -> serde_json::Value {
    let text = std::fs::read_to_string(manifest("problems/rehab_knee.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let r = &mut v["rehab"];
    r["technique"] = "free".into();
    r["kick"] = serde_json::json!({"style": "freestyle", "frequency": 1.6});
    r["target_thrust"] = 4.0.into();
    v
}

/// A fresh, empty directory path under the system temp dir, unique per test
/// file (`group`), process and test (`name`); not created.
pub fn temp_dir(group: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("swimleg-{group}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A fresh directory for one CLI test, removed when dropped; `run` calls the
/// `optimize` binary from `cwd` (the sandbox itself, or the project root).
pub struct Sandbox {
    dir: PathBuf,
    cwd: Option<PathBuf>,
}

impl Sandbox {
    /// A new empty sandbox; the binary runs inside it.
    pub fn new(group: &str, name: &str) -> Self {
        let dir = temp_dir(group, name);
        std::fs::create_dir_all(&dir).unwrap();
        Self { dir, cwd: None }
    }

    /// The same, with the binary run from the project root.
    pub fn from_root(group: &str, name: &str) -> Self {
        let mut sb = Self::new(group, name);
        sb.cwd = Some(manifest(""));
        sb
    }

    /// A path inside the sandbox.
    pub fn path(&self, n: &str) -> PathBuf {
        self.dir.join(n)
    }

    /// Run `optimize` with `args` (no backtraces) and collect its output.
    pub fn run(&self, args: &[&str]) -> std::process::Output {
        std::process::Command::new(env!("CARGO_BIN_EXE_optimize"))
            .args(args)
            .current_dir(self.cwd.as_ref().unwrap_or(&self.dir))
            .env("RUST_BACKTRACE", "0")
            .output()
            .unwrap()
    }
}

impl Drop for Sandbox {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// A uniform draw from `[lo, hi)`.
pub fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

/// B3's truth torques (benchmarks.md), as problems/b3_truth.json gives them:
/// `T_i = A_i cos(pi (t - d_i))`, A = (0.3, 0.2, 0.15, 0.1), d = (0, 0.1, 0.2, 0.3).
pub fn b3_truth_law() -> TorqueLaw<NSEG> {
    let (p, file) = load("problems/b3_truth.json");
    p.torque_law(&file).expect("B3's torque law").0
}
