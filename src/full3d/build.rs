//! Assembling a [`Model3d`] from segment tables: mass properties, joint
//! couplings (explicit or from a coupling frequency) and water.

use super::body::{cylinder_added_mass, BodyProps};
use super::dynamics::{Model3d, SEGMENTS};
use super::joint::{Coupling, Joint, JointKind, Parent};
use super::water::SegmentWater;
use crate::model::water::Water;
use nalgebra::{Matrix3, Matrix6, Vector3};
use std::f64::consts::PI;

/// Mass properties of one segment for the 3D model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment3d {
    /// Length (m).
    pub length: f64,
    /// Mass (kg).
    pub mass: f64,
    /// CoM distance from the proximal joint (m).
    pub com: f64,
    /// Principal moments about the CoM: longitudinal, antero-posterior, hinge (kg m^2).
    pub inertia: Vector3<f64>,
}

/// Mass distal to joint `j` (the segments `j..`) and the moment of inertia
/// of those segments about joint `j` with the leg straight (hinge axis).
pub fn distal_mass_and_inertia(seg: &[Segment3d; SEGMENTS], j: usize) -> (f64, f64) {
    let mut m = 0.0;
    let mut inertia = 0.0;
    let mut offset = 0.0;
    for s in &seg[j..] {
        m += s.mass;
        let r = offset + s.com;
        inertia += s.inertia.z + s.mass * r * r;
        offset += s.length;
    }
    (m, inertia)
}

/// Point compliances `(w_t, w_r)` of joint `j` of a straight leg: for the
/// translation `1/m + a^2 / I_min` of each side (`a` the lever arm of the
/// attachment from that side's CoM), for the rotation `1/I_min` of each side;
/// the fixed pelvis adds nothing.  `1 / (k w)` is the squared period of the
/// joint's own, local vibration.
pub fn point_compliance(seg: &[Segment3d; SEGMENTS], j: usize) -> (f64, f64) {
    let c = &seg[j];
    let ic = c.inertia.min();
    let mut wt = 1.0 / c.mass + c.com * c.com / ic;
    let mut wr = 1.0 / ic;
    if j > 0 {
        let p = &seg[j - 1];
        let ip = p.inertia.min();
        let a = p.length - p.com;
        wt += 1.0 / p.mass + a * a / ip;
        wr += 1.0 / ip;
    }
    (wt, wr)
}

/// Joint couplings from a natural frequency `f` (Hz) and damping ratio
/// `zeta`: `k_t = m_j (2 pi f)^2` with `m_j` the mass distal to the joint
/// (so the static stretch under that mass's weight is `g / (2 pi f)^2`),
/// `k_r = J_j (2 pi f)^2` with `J_j` the distal inertia about the joint
/// (leg straight).  The dampers give the joint's own local vibration (see
/// [`point_compliance`]) the damping ratio `zeta`: `c = 2 zeta sqrt(k / w)`.
/// Hinge stiffness and damping as given.
pub fn couplings_from_frequency(
    seg: &[Segment3d; SEGMENTS],
    f: f64,
    zeta: f64,
    hinge_stiffness: &[f64; SEGMENTS],
    hinge_damping: &[f64; SEGMENTS],
) -> [Coupling; SEGMENTS] {
    let w2 = (2.0 * PI * f).powi(2);
    std::array::from_fn(|j| {
        let (m, inertia) = distal_mass_and_inertia(seg, j);
        let (wt, wr) = point_compliance(seg, j);
        let kt = m * w2;
        let kr = inertia * w2;
        Coupling {
            translation_stiffness: kt,
            translation_damping: 2.0 * zeta * (kt / wt).sqrt(),
            off_axis_stiffness: kr,
            off_axis_damping: 2.0 * zeta * (kr / wr).sqrt(),
            hinge_stiffness: hinge_stiffness[j],
            hinge_damping: hinge_damping[j],
            hinge_rest: 0.0,
        }
    })
}

/// Build the model: `legs` identical legs (1 or 2) with hip centres at
/// `z = +hip_width/2` (leg 1, right) and `-hip_width/2` (leg 2, left), a
/// tethered pelvis whose `x` axis is at `pelvis_angle` from +x about +z.
/// In water each segment is the planar model's cylinder ([`Water`]:
/// transverse added mass per unit length, drag constant, buoyant mass) plus
/// an axial added mass of `axial_fraction` times the displaced water.
/// Returns `None` if a segment's mass matrix is not positive definite.
#[allow(clippy::too_many_arguments)]
pub fn build(
    seg: &[Segment3d; SEGMENTS],
    legs: usize,
    hip_width: f64,
    pelvis_angle: f64,
    gravity: f64,
    couplings: &[Coupling; SEGMENTS],
    water: Option<&Water<SEGMENTS>>,
    axial_fraction: f64,
) -> Option<Model3d> {
    let mut bodies: Vec<BodyProps> = Vec::new();
    let mut wat = Vec::new();
    let mut joints = Vec::new();
    let (s, c) = pelvis_angle.sin_cos();
    let axes = Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
    for leg in 0..legs {
        let z = if legs == 1 {
            0.0
        } else if leg == 0 {
            0.5 * hip_width
        } else {
            -0.5 * hip_width
        };
        for (i, sg) in seg.iter().enumerate() {
            let (added, sw) = match water {
                None => (Matrix6::zeros(), None),
                Some(w) => {
                    let displaced = w.settings.density * w.volume[i];
                    let axial = if w.settings.added_mass {
                        axial_fraction * displaced
                    } else {
                        0.0
                    };
                    let added = cylinder_added_mass(sg.length, sg.com, w.added_mass[i], axial);
                    let sw = SegmentWater {
                        buoyancy: w.buoyant_mass[i] * gravity,
                        drag: w.drag[i],
                    };
                    (added, Some(sw))
                }
            };
            let body = BodyProps::with_added_mass(sg.length, sg.mass, sg.com, sg.inertia, added)?;
            let b = bodies.len();
            let (parent, parent_offset) = if i == 0 {
                (
                    Parent::Pelvis {
                        hip: Vector3::new(0.0, 0.0, z),
                        axes,
                    },
                    Vector3::zeros(),
                )
            } else {
                (Parent::Segment(b - 1), bodies[b - 1].distal())
            };
            joints.push(Joint {
                parent,
                child: b,
                parent_offset,
                child_offset: body.proximal(),
                coupling: couplings[i],
                kind: JointKind::Hinge,
                extra_springs: [(0.0, 0.0); 2],
            });
            bodies.push(body);
            wat.push(sw);
        }
    }
    Some(Model3d {
        bodies,
        water: wat,
        joints,
        gravity,
        pelvis_angle,
        pelvis_roll: None,
    })
}
