//! The `leg3d` section of an optimize problem: design the kick on the 3D
//! leg ([`crate::leg3d`]) instead of the planar one, with the out-of-plane
//! axes' locks, limits, starting values and springs. Every other term
//! comes from the `optimize` section, checked as for the planar leg.

use crate::io::InputError;
use crate::leg3d::nlp::{PointRow, Problem3d, Q};
use crate::leg3d::{Coordinate, Leg3d, DOF, OUT_OF_PLANE};
use crate::spec::problem::Problem;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The out-of-plane anatomical ranges (data/anatomical_rom_3d.csv), the
/// default limits.
pub const ANATOMICAL_ROM_3D: &str = include_str!("../../data/anatomical_rom_3d.csv");

/// The `leg3d` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Leg3dSpec {
    /// Out-of-plane coordinates held at zero (`hip_adduction`,
    /// `hip_rotation`, `ankle_inversion`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub locked: Vec<String>,
    /// Limits `[lower, upper]` (rad) of out-of-plane coordinates, by name;
    /// default the anatomical ranges (data/anatomical_rom_3d.csv). Equal
    /// bounds hold the coordinate at that value.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub limits: BTreeMap<String, [f64; 2]>,
    /// Values (rad) of out-of-plane coordinates at `t = 0`, by name.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub initial: BTreeMap<String, f64>,
    /// Passive `[stiffness (N m/rad), damping (N m s/rad)]` of out-of-plane
    /// coordinates, by name; default its joint's sagittal spring.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub springs: BTreeMap<String, [f64; 2]>,
}

/// The out-of-plane coordinate named `name`, or the error naming `field`.
fn coordinate(file: &Path, field: &str, name: &str) -> Result<usize, InputError> {
    OUT_OF_PLANE
        .iter()
        .copied()
        .find(|&k| Coordinate::ALL[k].name() == name)
        .ok_or_else(|| {
            InputError::new(
                file,
                field,
                format!("{name:?} is not an out-of-plane axis"),
                "use hip_adduction, hip_rotation or ankle_inversion",
            )
        })
}

/// A finite value within a quarter turn.
fn angle(file: &Path, field: &str, v: f64) -> Result<f64, InputError> {
    if v.is_finite() && v.abs() <= std::f64::consts::FRAC_PI_2 {
        Ok(v)
    } else {
        Err(InputError::new(
            file,
            field,
            format!("is {v}, not an angle within +-pi/2 rad"),
            "give radians between -1.5708 and 1.5708",
        ))
    }
}

/// The default out-of-plane limits (rad) from the anatomical table.
pub fn anatomical_limits() -> [(f64, f64); 3] {
    let mut out = [(f64::NEG_INFINITY, f64::INFINITY); 3];
    for line in ANATOMICAL_ROM_3D
        .lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
    {
        let f: Vec<&str> = line.split(',').collect();
        let k = OUT_OF_PLANE
            .iter()
            .position(|&k| Coordinate::ALL[k].name() == f[0]);
        let (Some(i), Ok(lo), Ok(hi)) = (k, f[1].parse::<f64>(), f[2].parse::<f64>()) else {
            panic!("data/anatomical_rom_3d.csv: bad row {line}");
        };
        out[i] = (lo.to_radians(), hi.to_radians());
    }
    out
}

impl Leg3dSpec {
    /// The 3D problem of `problem` (its `optimize` section on its leg,
    /// checked) with this section's locks, limits, starting values and
    /// springs.
    pub fn problem3d(
        &self,
        problem: &Problem,
        file: &Path,
    ) -> Result<(Problem3d, crate::ocp::ControlProblem), InputError> {
        if problem.rehab.is_some() {
            return Err(InputError::new(
                file,
                "leg3d",
                "a rehab problem is designed on the planar leg",
                "remove the leg3d section (3D rehab kicks are not available yet)",
            ));
        }
        let chain = problem.chain(file)?;
        let planar = problem.optimize_spec(file)?.problem(file, &chain)?;
        let leg = self.leg(&chain, file)?;
        let locked = self.locked(file)?;
        let mut p3 = Problem3d::from_planar(&planar, leg, locked).map_err(|e| {
            InputError::new(
                file,
                "optimize",
                format!("has {}, which the 3D leg does not take yet", e.0),
                "remove it, or remove the leg3d section to design the kick on the planar leg",
            )
        })?;
        self.apply_limits(&mut p3, file)?;
        self.apply_initial(&mut p3, file)?;
        Ok((p3, planar))
    }

    /// The 3D leg of `chain` with this section's springs.
    fn leg(&self, chain: &crate::model::PlanarChain<4>, file: &Path) -> Result<Leg3d, InputError> {
        if chain
            .water
            .is_some_and(|w| w.settings.swimming_speed != 0.0)
        {
            return Err(InputError::new(
                file,
                "water.swimming_speed",
                "the 3D leg kicks in still water only",
                "set the swimming speed to 0",
            ));
        }
        // default: each axis gets its joint's sagittal spring
        let mut springs = OUT_OF_PLANE.map(|k| {
            let j = Coordinate::ALL[k].segment();
            (chain.joints.stiffness[j], chain.joints.damping[j])
        });
        for (name, &[s, d]) in &self.springs {
            let field = format!("leg3d.springs.{name}");
            let k = coordinate(file, &field, name)?;
            if !(s.is_finite() && d.is_finite() && s >= 0.0 && d >= 0.0) {
                return Err(InputError::new(
                    file,
                    field,
                    format!("is [{s}, {d}]"),
                    "give [stiffness N m/rad, damping N m s/rad], both finite and >= 0",
                ));
            }
            springs[OUT_OF_PLANE.iter().position(|&o| o == k).unwrap()] = (s, d);
        }
        let long = Leg3d::cylinder_longitudinal(chain);
        Leg3d::from_planar(chain, long, springs).ok_or_else(|| {
            InputError::new(
                file,
                "model",
                "a segment's mass matrix is not positive definite",
                "give positive masses and inertias",
            )
        })
    }

    /// The locked coordinates.
    fn locked(&self, file: &Path) -> Result<[bool; DOF], InputError> {
        let mut locked = [false; DOF];
        for name in &self.locked {
            let k = coordinate(file, "leg3d.locked", name)?;
            if std::mem::replace(&mut locked[k], true) {
                return Err(InputError::new(
                    file,
                    "leg3d.locked",
                    format!("names {name} twice"),
                    "name each axis once",
                ));
            }
        }
        Ok(locked)
    }

    /// The anatomical limits, overridden by the section's.
    fn apply_limits(&self, p3: &mut Problem3d, file: &Path) -> Result<(), InputError> {
        for (i, (lo, hi)) in anatomical_limits().into_iter().enumerate() {
            p3.angle.lower[OUT_OF_PLANE[i]] = lo;
            p3.angle.upper[OUT_OF_PLANE[i]] = hi;
        }
        for (name, &[lo, hi]) in &self.limits {
            let field = format!("leg3d.limits.{name}");
            let k = coordinate(file, &field, name)?;
            let (lo, hi) = (angle(file, &field, lo)?, angle(file, &field, hi)?);
            if lo > hi {
                return Err(InputError::new(
                    file,
                    field,
                    format!("lower {lo} is above upper {hi}"),
                    "give [lower, upper] with lower <= upper",
                ));
            }
            p3.angle.lower[k] = lo;
            p3.angle.upper[k] = hi;
        }
        Ok(())
    }

    /// The starting values, each within its limits and not locked.
    fn apply_initial(&self, p3: &mut Problem3d, file: &Path) -> Result<(), InputError> {
        for (name, &v) in &self.initial {
            let field = format!("leg3d.initial.{name}");
            let k = coordinate(file, &field, name)?;
            let v = angle(file, &field, v)?;
            let (lo, hi) = (p3.angle.lower[k], p3.angle.upper[k]);
            if p3.locked[k] || v < lo || v > hi {
                return Err(InputError::new(
                    file,
                    field,
                    format!("{v} rad is outside the axis's range [{lo:.4}, {hi:.4}] (or it is locked)"),
                    "give a value within leg3d.limits (or the anatomical range), on an axis not locked",
                ));
            }
            p3.boundary.push(PointRow {
                point: 0,
                terms: vec![(Q, k, 1.0)],
                lower: v,
                upper: v,
            });
        }
        Ok(())
    }
}
