//! The kick-design grid of the solver's acceptance test (issue 12): the
//! water kick of `problems/kick_freestyle_design.json` retuned to other
//! cycle frequencies and minimum mean thrusts, each solved by the SQP.
//! Shared by `tests/sqp.rs`, `optimize bench` and `examples/sqp_profile`.

use crate::ocp::Scheme;
use crate::spec::ocp::{transcribe, OcpSpec, ReferenceSpec};
use crate::sqp::{self, SqpResult};
use std::path::Path;

/// The shipped kick design (1.6 Hz, at least 3 N), embedded for the grid
/// and `bench`.
pub const KICK_DESIGN: &str = include_str!("../../problems/kick_freestyle_design.json");

/// Its path in the repository, which messages about it name.
pub const KICK_DESIGN_FILE: &str = "problems/kick_freestyle_design.json";

/// Cycle frequencies (Hz) of the grid.
pub const FREQUENCIES: [f64; 4] = [1.0, 1.4, 1.8, 2.2];

/// Minimum mean thrusts (N) of the grid.
pub const THRUSTS: [f64; 3] = [1.5, 3.0, 5.0];

/// Retune a kick design to cycle frequency `freq` (Hz): the duration is one
/// cycle and the seeding sinusoid's `omega` follows; with `thrust`, the
/// minimum mean thrust (N) too.
pub fn retune(spec: &mut OcpSpec, freq: f64, thrust: Option<f64>) {
    spec.duration = 1.0 / freq;
    if let Some(t) = spec.objective.tracking.as_mut() {
        if let ReferenceSpec::Sinusoid { omega, .. } = &mut t.reference {
            *omega = 2.0 * std::f64::consts::PI * freq;
        }
    }
    if let Some(t) = thrust {
        spec.cycle
            .get_or_insert_with(Default::default)
            .min_mean_thrust = Some(t);
    }
}

/// One grid problem's outcome.
#[derive(Debug, Clone)]
pub struct GridRow {
    /// Cycle frequency (Hz).
    pub freq: f64,
    /// Minimum mean thrust (N).
    pub thrust: f64,
    /// The SQP's result.
    pub result: SqpResult,
}

/// Solve the kick design at `freq` Hz and at least `thrust` N with `n`
/// intervals of `scheme`.
pub fn solve_one(freq: f64, thrust: f64, n: usize, scheme: Scheme) -> SqpResult {
    let file = Path::new(KICK_DESIGN_FILE);
    let p = crate::spec::problem::parse(file, KICK_DESIGN).expect("shipped problem parses");
    let mut spec = p.optimize.clone().expect("an optimize problem");
    spec.intervals = n;
    spec.transcription = scheme;
    retune(&mut spec, freq, Some(thrust));
    let chain = p.chain(file).expect("Model W");
    let t = transcribe(&spec, file, chain).expect("kick design transcribes");
    sqp::solve(&t.nlp, t.x0.clone(), &t.settings)
}

/// The whole grid ([`FREQUENCIES`] x [`THRUSTS`]) at one mesh.
pub fn run(n: usize, scheme: Scheme) -> Vec<GridRow> {
    let mut rows = Vec::new();
    for &freq in &FREQUENCIES {
        for &thrust in &THRUSTS {
            rows.push(GridRow {
                freq,
                thrust,
                result: solve_one(freq, thrust, n, scheme),
            });
        }
    }
    rows
}
