//! Parameter presets: the paper's normalised leg (Model P) and an adult leg
//! scaled from body mass and height with de Leva's (1996) segment table.

use super::chain::{PassiveJoints, PlanarChain, Segment};
use super::water::{Water, WaterSettings};
use std::f64::consts::FRAC_PI_2;
use thiserror::Error;

/// The de Leva (1996) table shipped in `data/`, embedded at build time.
pub const DELEVA_TABLE: &str = include_str!("../../data/anthropometry_deleva1996.csv");

/// Segment lengths as fractions of body height for the adult preset.
///
/// Thigh (hip to knee) and shank (knee to ankle): Winter (2009) Fig. 4.1,
/// 0.245 H and 0.246 H.  de Leva has no separate toes segment and the
/// published foot length runs heel to toe tip, so the foot link (ankle to
/// metatarsal heads) and the toes link use the lengths of benchmarks.md's
/// Model W scaled to its 1.75 m subject: 0.15 m and 0.06 m, i.e. 0.0857 H and
/// 0.0343 H.
pub const ADULT_LENGTH_FRAC: [f64; 4] = [0.245, 0.246, 0.15 / 1.75, 0.06 / 1.75];

/// The toes segment (not in de Leva): mass fraction, CoM fraction and radius
/// of gyration fraction of Model W (0.20 kg of a 75 kg subject, mid-length,
/// k = 0.30).
pub const TOES_FRACTIONS: (f64, f64, f64) = (0.20 / 75.0, 0.5, 0.3);

/// Sex of the de Leva reference population to scale from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sex {
    /// de Leva's male table.
    Male,
    /// de Leva's female table.
    Female,
}

/// One row of de Leva's table: fractions of body mass and segment length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentFractions {
    /// Segment mass / body mass.
    pub mass_frac: f64,
    /// CoM distance from the proximal landmark / segment length.
    pub com_frac: f64,
    /// Sagittal radius of gyration about the CoM / segment length.
    pub rg_frac: f64,
}

/// Why a segment table could not be used.
#[derive(Debug, Error)]
pub enum TableError {
    /// A row or field could not be read.
    #[error("line {line}: {msg}")]
    Parse {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        msg: String,
    },
    /// A segment needed by the leg is not in the table.
    #[error("no row for segment '{segment}', sex '{sex}' (need Thigh, Shank and Foot rows)")]
    Missing {
        /// Segment name.
        segment: String,
        /// Sex column value.
        sex: String,
    },
}

/// Thigh, shank and foot fractions from a de Leva-format CSV (comment lines
/// start with '#').
pub fn deleva_fractions(csv: &str, sex: Sex) -> Result<[SegmentFractions; 3], TableError> {
    let sex_name = match sex {
        Sex::Male => "male",
        Sex::Female => "female",
    };
    let mut header: Option<Vec<String>> = None;
    let mut found: [Option<SegmentFractions>; 3] = [None; 3];
    let names = ["Thigh", "Shank", "Foot"];
    for (i, raw) in csv.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let cols: Vec<String> = line.split(',').map(|s| s.trim().to_string()).collect();
        let Some(h) = &header else {
            header = Some(cols);
            continue;
        };
        let col = |name: &str| -> Result<usize, TableError> {
            h.iter().position(|c| c == name).ok_or(TableError::Parse {
                line: i + 1,
                msg: format!("header has no column '{name}'"),
            })
        };
        let (iseg, isex) = (col("segment")?, col("sex")?);
        let Some(slot) = names
            .iter()
            .position(|n| cols.get(iseg).map(|s| s.as_str()) == Some(*n))
        else {
            continue;
        };
        if cols.get(isex).map(|s| s.as_str()) != Some(sex_name) {
            continue;
        }
        let num = |name: &str| -> Result<f64, TableError> {
            let c = col(name)?;
            let v: f64 = cols
                .get(c)
                .and_then(|s| s.parse().ok())
                .ok_or(TableError::Parse {
                    line: i + 1,
                    msg: format!("column '{name}' is not a number"),
                })?;
            if !v.is_finite() || v <= 0.0 {
                return Err(TableError::Parse {
                    line: i + 1,
                    msg: format!("column '{name}' must be a positive number, got {v}"),
                });
            }
            Ok(v)
        };
        found[slot] = Some(SegmentFractions {
            mass_frac: num("mass_frac")?,
            com_frac: num("com_frac_from_origin")?,
            rg_frac: num("rg_sagittal_frac")?,
        });
    }
    let mut out = [SegmentFractions {
        mass_frac: 0.0,
        com_frac: 0.0,
        rg_frac: 0.0,
    }; 3];
    for (k, f) in found.iter().enumerate() {
        out[k] = f.ok_or_else(|| TableError::Missing {
            segment: names[k].to_string(),
            sex: sex_name.to_string(),
        })?;
    }
    Ok(out)
}

/// Model P: unit lengths, unit point masses at the distal ends, g = 1,
/// pelvis hanging (`q_1 = phi_1 + pi/2`).
pub fn paper() -> PlanarChain<4> {
    let s = Segment {
        length: 1.0,
        mass: 1.0,
        com: 1.0,
        inertia: 0.0,
    };
    PlanarChain::new([s; 4], 1.0, -FRAC_PI_2)
}

/// Adult leg segments (thigh, shank, foot, toes) for a body mass (kg) and
/// height (m), from de Leva fractions: `m = f_m M`, `l = f_l H`,
/// `c = f_c l`, `I = m (f_r l)^2`.
pub fn adult_segments(body_mass: f64, height: f64, fr: &[SegmentFractions; 3]) -> [Segment; 4] {
    let toes = SegmentFractions {
        mass_frac: TOES_FRACTIONS.0,
        com_frac: TOES_FRACTIONS.1,
        rg_frac: TOES_FRACTIONS.2,
    };
    let all = [fr[0], fr[1], fr[2], toes];
    let mut segs = [Segment {
        length: 0.0,
        mass: 0.0,
        com: 0.0,
        inertia: 0.0,
    }; 4];
    for i in 0..4 {
        let l = ADULT_LENGTH_FRAC[i] * height;
        let m = all[i].mass_frac * body_mass;
        let rg = all[i].rg_frac * l;
        segs[i] = Segment {
            length: l,
            mass: m,
            com: all[i].com_frac * l,
            inertia: m * rg * rg,
        };
    }
    segs
}

/// Adult leg hanging from the hip in air (g = 9.81, pelvis angle -pi/2).
pub fn adult(body_mass: f64, height: f64, fr: &[SegmentFractions; 3]) -> PlanarChain<4> {
    PlanarChain::new(adult_segments(body_mass, height, fr), 9.81, -FRAC_PI_2)
}

/// Tissue densities (kg/m^3) of thigh, shank, foot and toes: Winter (2009)
/// Table 4.1 after Dempster (1955), `data/segment_densities.csv`; the toes
/// take the foot's. These are Model W's densities.
pub const TISSUE_DENSITY: [f64; 4] = [1050.0, 1090.0, 1100.0, 1100.0];

/// Model W's passive joints (benchmarks.md): stiffness (N m/rad) and damping
/// (N m s/rad) of hip, knee, ankle and toes, relaxed with the leg straight.
pub const MODEL_W_JOINTS: ([f64; 4], [f64; 4]) = ([30.0, 20.0, 10.0, 2.0], [1.0, 0.5, 0.2, 0.05]);

/// Model W of benchmarks.md: the 75 kg adult leg, prone and tethered in
/// still water (g = 9.81 in -y, the leg trailing straight behind at
/// `phi = pi`, which is the pelvis angle), with its passive joints and water
/// terms (`C_a = 1`, `C_d = 1`, rho = 1000).
pub fn model_w() -> PlanarChain<4> {
    let table = [
        (0.42, 10.6, 0.41, 0.33),
        (0.43, 3.25, 0.44, 0.25),
        (0.15, 1.03, 0.44, 0.26),
        (0.06, 0.20, 0.50, 0.30),
    ];
    let segs = table.map(|(l, m, c, k): (f64, f64, f64, f64)| Segment {
        length: l,
        mass: m,
        com: c * l,
        inertia: m * (k * l) * (k * l),
    });
    let joints = PassiveJoints {
        stiffness: MODEL_W_JOINTS.0.into(),
        damping: MODEL_W_JOINTS.1.into(),
        rest: nalgebra::SVector::zeros(),
    };
    let water = Water::cylinders(&segs, &TISSUE_DENSITY.into(), WaterSettings::default());
    PlanarChain::new(segs, 9.81, std::f64::consts::PI)
        .with_joints(joints)
        .with_water(water)
}
