//! Safety under uncertainty: replay a schedule for several kick cycles, on
//! the nominal leg and on a seeded Monte Carlo of perturbed legs and water.

use super::trace::Envelope;
use crate::clinic::protocol::clinical_deg;
use crate::integrate::{Dopri5Settings, IntegrationError};
use crate::model::NSEG;
use crate::model::{PlanarChain, TorqueConvention};
use crate::ocp::Bounds;
use crate::simulate::{output_times, simulate, Method, Trajectory};
use crate::spec::rehab::UncertaintySpec;
use crate::torque::{TableTorque, TorqueLaw};
use nalgebra::SVector;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// Output samples per kick cycle of a replay.
pub const SAMPLES_PER_CYCLE: usize = 400;

/// The sample times of a replay over `cycles` periods ([`SAMPLES_PER_CYCLE`]
/// per period, both ends included), shared by the verdict and the report.
pub fn replay_times(period: f64, cycles: usize) -> Vec<f64> {
    output_times(
        0.0,
        period * cycles as f64,
        period / SAMPLES_PER_CYCLE as f64,
    )
}

/// The integrator of every replay (the verdict's and the report's):
/// Dormand-Prince with relative and absolute tolerance 1e-9.
fn replay_method() -> Method {
    Method::Adaptive(Dopri5Settings {
        rtol: 1e-9,
        atol: 1e-9,
        ..Default::default()
    })
}

/// Replay joint torques `law` for `cycles` periods from `x0` on `chain`,
/// sampled at [`replay_times`] with [`replay_method`]: the one simulation
/// behind the verdict's checks and the report's traces (`N` segments,
/// `D = 2 N + 3`: the state with its thrust, drag-work and power integrals).
pub fn simulate_replay<const N: usize, const D: usize>(
    chain: &PlanarChain<N>,
    law: &TorqueLaw<N>,
    x0: (SVector<f64, N>, SVector<f64, N>),
    period: f64,
    cycles: usize,
) -> Result<Trajectory<N>, IntegrationError> {
    assert_eq!(D, 2 * N + 3, "the replay state carries the three integrals");
    let t = replay_times(period, cycles);
    simulate::<N, D>(
        chain,
        law,
        TorqueConvention::Joint,
        0.0,
        x0.0,
        x0.1,
        &t,
        replay_method(),
    )
}

/// A one-period table repeated `cycles` times (each later cycle starts at
/// its own first interval, its first row being the previous cycle's last time).
pub fn repeat_table<const N: usize>(
    t: &TableTorque<N>,
    period: f64,
    cycles: usize,
) -> TableTorque<N> {
    let mut out = t.clone();
    for k in 1..cycles {
        for (time, v) in t.times.iter().zip(&t.values).skip(1) {
            out.times.push(time + k as f64 * period);
            out.values.push(*v);
        }
    }
    out
}

/// What a replay shows against the limits: crossings, ranges, thrust and power.
#[derive(Debug, Clone, Serialize)]
pub struct ReplayCheck {
    /// Largest crossing of the given bounds by a relative joint angle (rad;
    /// <= 0: inside with that much to spare).
    pub max_crossing: f64,
    /// Achieved clinical range per joint of the leg (deg; hip flexion, knee
    /// flexion, ankle dorsiflexion, toe extension, see `protocol::clinical_deg`;
    /// fewer entries for a leg of fewer segments).
    pub joints_deg: Vec<[f64; 2]>,
    /// Largest crossing of each joint's limits (deg; <= 0: inside with that
    /// much to spare; -inf for a joint without limits).
    pub crossing_deg: Vec<f64>,
    /// Mean thrust over the last cycle (N).
    pub mean_thrust_last_cycle: f64,
    /// Mean active power over the last cycle (W).
    pub mean_power_last_cycle: f64,
    /// Clinical angle per joint and sample time (deg), for the envelope.
    #[serde(skip)]
    pub clinical: Vec<Vec<f64>>,
}

/// Replay `law` (joint torques) for `cycles` periods from `(phi0, dphi0)`
/// with the adaptive integrator, against the relative-angle `bounds`.
pub fn replay(
    chain: &PlanarChain<NSEG>,
    law: &TorqueLaw<NSEG>,
    x0: (SVector<f64, NSEG>, SVector<f64, NSEG>),
    period: f64,
    cycles: usize,
    bounds: &Bounds,
) -> Result<ReplayCheck, IntegrationError> {
    replay_n::<NSEG, { 2 * NSEG + 3 }>(chain, law, x0, period, cycles, bounds)
}

/// [`replay`] for a leg of `N` segments (`D = 2 N + 3`: the state with the
/// thrust, drag-work and power integrals).
pub fn replay_n<const N: usize, const D: usize>(
    chain: &PlanarChain<N>,
    law: &TorqueLaw<N>,
    x0: (SVector<f64, N>, SVector<f64, N>),
    period: f64,
    cycles: usize,
    bounds: &Bounds<N>,
) -> Result<ReplayCheck, IntegrationError> {
    let t_end = period * cycles as f64;
    let tr = simulate_replay::<N, D>(chain, law, x0, period, cycles)?;
    let mut crossing = vec![f64::NEG_INFINITY; N];
    let mut range = vec![[f64::INFINITY, f64::NEG_INFINITY]; N];
    let mut clinical = vec![Vec::with_capacity(tr.phi.len()); N];
    for phi in &tr.phi {
        let q = chain.relative_angles(&SVector::from(*phi));
        for i in 0..N {
            if bounds.lower[i].is_finite() {
                crossing[i] = crossing[i].max((bounds.lower[i] - q[i]).to_degrees());
            }
            if bounds.upper[i].is_finite() {
                crossing[i] = crossing[i].max((q[i] - bounds.upper[i]).to_degrees());
            }
            let c = clinical_deg(i, q[i]);
            range[i] = [range[i][0].min(c), range[i][1].max(c)];
            clinical[i].push(c);
        }
    }
    let last = tr
        .window_means(t_end - period, t_end)
        .unwrap_or([f64::NAN; 3]);
    Ok(ReplayCheck {
        max_crossing: crossing
            .iter()
            .fold(f64::NEG_INFINITY, |a, &b| a.max(b))
            .to_radians(),
        joints_deg: range,
        crossing_deg: crossing,
        mean_thrust_last_cycle: last[0],
        mean_power_last_cycle: last[2],
        clinical,
    })
}

/// `chain` with every segment's mass and length and the water's density,
/// `C_d` and `C_a` scaled by independent uniform factors in `1 +/- rel`
/// (CoM and radius of gyration stay the same fractions of the length;
/// tissue densities stay, so volumes follow the masses).
pub fn perturbed(chain: &PlanarChain<NSEG>, rel: f64, rng: &mut ChaCha8Rng) -> PlanarChain<NSEG> {
    perturbed_n(chain, rel, rng)
}

/// [`perturbed`] for a leg of `N` segments ([`crate::model::uncertainty::perturbed_chain`]).
pub fn perturbed_n<const N: usize>(
    chain: &PlanarChain<N>,
    rel: f64,
    rng: &mut ChaCha8Rng,
) -> PlanarChain<N> {
    crate::model::uncertainty::perturbed_chain(chain, rel, rng)
}

/// The Monte Carlo result.
#[derive(Debug, Clone, Serialize)]
pub struct MonteCarlo {
    /// Samples drawn.
    pub samples: usize,
    /// Seed of the generator (ChaCha8).
    pub seed: u64,
    /// Relative half-width of the perturbations.
    pub relative: f64,
    /// Kick cycles replayed per sample.
    pub cycles: usize,
    /// Worst crossing of the clinical limits over all samples (rad; -inf
    /// without samples).
    pub worst_crossing: f64,
    /// Which sample was worst.
    pub worst_sample: usize,
    /// Samples that crossed a clinical limit (or failed to integrate).
    pub unsafe_samples: usize,
    /// Samples whose integration failed (counted in `unsafe_samples`).
    pub failed_samples: usize,
    /// Smallest and largest last-cycle mean thrust (N; null without samples).
    pub thrust_range: [f64; 2],
    /// Widest achieved clinical range per joint over the samples (deg).
    pub joints_deg: Vec<[f64; 2]>,
    /// Worst crossing of each joint's limits over the samples (deg; <= 0:
    /// inside with that much to spare).
    pub crossing_deg: Vec<f64>,
    /// Samples were drawn and none crossed a clinical limit.
    pub safe: bool,
    /// Per joint and sample time, the range of the clinical angle over the
    /// samples that integrated (what the report draws).
    #[serde(skip)]
    pub envelope: Envelope,
}

/// Replay the schedule on `spec.samples` perturbed legs.
pub fn monte_carlo(
    chain: &PlanarChain<NSEG>,
    law: &TorqueLaw<NSEG>,
    x0: (SVector<f64, NSEG>, SVector<f64, NSEG>),
    period: f64,
    spec: &UncertaintySpec,
    clinical: &Bounds,
) -> MonteCarlo {
    monte_carlo_with_progress(chain, law, x0, period, spec, clinical, &mut |_| {})
}

/// [`monte_carlo`], calling `progress(k)` after the `k`-th sample.
pub fn monte_carlo_with_progress(
    chain: &PlanarChain<NSEG>,
    law: &TorqueLaw<NSEG>,
    x0: (SVector<f64, NSEG>, SVector<f64, NSEG>),
    period: f64,
    spec: &UncertaintySpec,
    clinical: &Bounds,
    progress: &mut dyn FnMut(usize),
) -> MonteCarlo {
    monte_carlo_n::<NSEG, { 2 * NSEG + 3 }>(chain, law, x0, period, spec, clinical, progress)
}

/// [`monte_carlo_with_progress`] for a leg of `N` segments (`D = 2 N + 3`).
pub fn monte_carlo_n<const N: usize, const D: usize>(
    chain: &PlanarChain<N>,
    law: &TorqueLaw<N>,
    x0: (SVector<f64, N>, SVector<f64, N>),
    period: f64,
    spec: &UncertaintySpec,
    clinical: &Bounds<N>,
    progress: &mut dyn FnMut(usize),
) -> MonteCarlo {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let mut mc = MonteCarlo {
        samples: spec.samples,
        seed: spec.seed,
        relative: spec.relative,
        cycles: spec.cycles,
        worst_crossing: f64::NEG_INFINITY,
        worst_sample: 0,
        unsafe_samples: 0,
        failed_samples: 0,
        thrust_range: [f64::INFINITY, f64::NEG_INFINITY],
        joints_deg: vec![[f64::INFINITY, f64::NEG_INFINITY]; N],
        crossing_deg: vec![f64::NEG_INFINITY; N],
        safe: false,
        envelope: Envelope::new(replay_times(period, spec.cycles), N),
    };
    for s in 0..spec.samples {
        let c = perturbed_n(chain, spec.relative, &mut rng);
        match replay_n::<N, D>(&c, law, x0, period, spec.cycles, clinical) {
            Ok(r) => {
                if r.max_crossing > mc.worst_crossing {
                    mc.worst_crossing = r.max_crossing;
                    mc.worst_sample = s;
                }
                if r.max_crossing > 0.0 {
                    mc.unsafe_samples += 1;
                }
                let t = r.mean_thrust_last_cycle;
                mc.thrust_range = [mc.thrust_range[0].min(t), mc.thrust_range[1].max(t)];
                for i in 0..N {
                    let (a, b) = (mc.joints_deg[i], r.joints_deg[i]);
                    mc.joints_deg[i] = [a[0].min(b[0]), a[1].max(b[1])];
                    mc.crossing_deg[i] = mc.crossing_deg[i].max(r.crossing_deg[i]);
                }
                mc.envelope.include(&r.clinical);
            }
            Err(_) => {
                mc.unsafe_samples += 1;
                mc.failed_samples += 1;
                mc.worst_crossing = f64::INFINITY;
                mc.worst_sample = s;
            }
        }
        progress(s + 1);
    }
    mc.safe = mc.samples > 0 && mc.unsafe_samples == 0;
    mc
}
