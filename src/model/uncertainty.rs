//! Parameter uncertainty: a leg whose segments and water are drawn around
//! the nominal ones (the Monte Carlo of the rehab verdict and of the 3D
//! kick's check).

use crate::model::water::Water;
use crate::model::{PlanarChain, Segment};
use nalgebra::SVector;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// `chain` with every segment's mass and length and the water's density,
/// `C_d` and `C_a` scaled by independent uniform factors in `1 +/- rel`
/// (CoM and radius of gyration stay the same fractions of the length), its
/// water terms scaled in place: each segment's volume with its mass (densities stay), its
/// radius with `sqrt(mass / length)` (for a cylinder of the same density:
/// `r = sqrt(V / (pi l))`), so added mass per length with `r^2` and drag with
/// `r`; passive joints, stops and locks are kept. For cylinders this is
/// `Water::cylinders` of the perturbed segments (the same draws in the same
/// order as before: mass and length per segment, then density, C_d, C_a).
pub fn perturbed_chain<const N: usize>(
    chain: &PlanarChain<N>,
    rel: f64,
    rng: &mut ChaCha8Rng,
) -> PlanarChain<N> {
    let mut f = || 1.0 + rng.random_range(-rel..=rel);
    let mut segs = chain.segments;
    let mut scale = [(1.0, 1.0); N];
    for (s, k) in segs.iter_mut().zip(scale.iter_mut()) {
        let (fm, fl) = (f(), f());
        *k = (fm, fl);
        *s = Segment {
            length: s.length * fl,
            mass: s.mass * fm,
            com: s.com * fl,
            inertia: s.inertia * fm * fl * fl,
        };
    }
    let mut out =
        PlanarChain::new(segs, chain.gravity, chain.pelvis_angle).with_joints(chain.joints);
    if let Some(st) = chain.stops {
        out = out.with_stops(st);
    }
    out.locked = chain.locked;
    if let Some(w) = &chain.water {
        let mut settings = w.settings;
        let (fr, fd, fa) = (f(), f(), f());
        settings.density *= fr;
        settings.drag_coefficient *= fd;
        settings.added_mass_coefficient *= fa;
        let volume = SVector::from_fn(|i, _| w.volume[i] * scale[i].0);
        let radius = SVector::from_fn(|i, _| w.radius[i] * (scale[i].0 / scale[i].1).sqrt());
        let mut pw = Water::from_geometry(volume, radius, settings);
        // added mass from the chain's own (length-weighted mean) r^2
        pw.added_mass =
            SVector::from_fn(|i, _| w.added_mass[i] * fr * fa * scale[i].0 / scale[i].1);
        out = out.with_water(pw);
    }
    out
}
