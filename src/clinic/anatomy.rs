//! Anatomical limits: the normative active range of motion of every joint
//! of the leg (`data/anatomical_rom.csv`, AAOS values with provenance),
//! applied to both legs of every rehab problem on top of the protocol's, and
//! the passive joints' anatomical rest angles.

use super::protocol::{relative_interval, ClinicalLimits, MOTIONS};
use crate::model::NSEG;

/// The shipped table, embedded at build time.
pub const ANATOMICAL_ROM: &str = include_str!("../../data/anatomical_rom.csv");

/// Where the anatomical limits come from (for summaries).
pub const SOURCE: &str = "normative active range of motion, AAOS (1965) / Greene & Heckman (1994), data/anatomical_rom.csv (textbook values)";

/// The anatomical ranges, in clinical degrees, every joint limited.
pub fn limits() -> ClinicalLimits {
    let mut r = [None; NSEG];
    for line in ANATOMICAL_ROM
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("joint,"))
    {
        let cells: Vec<&str> = line.split(',').collect();
        let motion = cells[1].replace('_', " ");
        let i = MOTIONS
            .iter()
            .position(|m| m.starts_with(&motion))
            .expect("data/anatomical_rom.csv names the four motions (tested)");
        let num = |k: usize| -> f64 { cells[k].parse().expect("numeric limits (tested)") };
        r[i] = Some([num(2), num(3)]);
    }
    ClinicalLimits::from_joints(r)
}

/// The out-of-plane table of the 3D leg, embedded at build time.
pub const ANATOMICAL_ROM_3D: &str = include_str!("../../data/anatomical_rom_3d.csv");

/// The out-of-plane ranges of the 3D leg (`data/anatomical_rom_3d.csv`):
/// `(coordinate name, lower deg, upper deg)` per row, in the leg's signs.
pub fn out_of_plane_ranges() -> Vec<(String, f64, f64)> {
    ANATOMICAL_ROM_3D
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("coordinate,"))
        .map(|line| {
            let f: Vec<&str> = line.split(',').collect();
            let num = |k: usize| -> f64 {
                f[k].parse()
                    .unwrap_or_else(|_| panic!("data/anatomical_rom_3d.csv: bad row {line}"))
            };
            (f[0].to_string(), num(1), num(2))
        })
        .collect()
}

/// Ankle plantarflexion of the relaxed foot at rest (deg): the neutral
/// body posture a relaxed body takes without gravity loading (NASA
/// Man-Systems Integration Standards, NASA-STD-3000, neutral body posture:
/// foot-shank angle about 111 deg, i.e. about 20 deg of plantarflexion;
/// quoted from memory, the stored pages confirm only that the foot is
/// plantarflexed), the nearest measured posture to a leg floating in water.
pub const RELAXED_ANKLE_PLANTARFLEXION_DEG: f64 = 20.0;

/// The passive joints' rest angles (relative, rad) in a rehab problem: hip
/// and knee at anatomical neutral (straight), the ankle relaxed at
/// [`RELAXED_ANKLE_PLANTARFLEXION_DEG`] of plantarflexion, the toes in line
/// with the foot; i.e. clinical (0, 0, -20, 0) deg. Model W's springs are
/// relaxed with the leg straight (`q = 0`), which puts the relaxed foot in
/// line with the shank: 90 deg of plantarflexion, beyond any ankle.
pub fn rest_angles() -> [f64; NSEG] {
    let clinical = [0.0, 0.0, -RELAXED_ANKLE_PLANTARFLEXION_DEG, 0.0];
    std::array::from_fn(|i| relative_interval(i, [clinical[i], clinical[i]])[0])
}
