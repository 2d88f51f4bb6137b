//! The leg in three dimensions in reduced (joint) coordinates: the paper's
//! equations (8)-(9) restricted by the joints.
//!
//! Seven coordinates, each a rotation about an axis of the segment it
//! moves ([`Coordinate`]): the hip's flexion (`z`, the medio-lateral hinge
//! axis), adduction (`y`) and rotation (`x`, the long axis) in that order,
//! the knee's flexion (`z`), the ankle's plantar/dorsiflexion (`z`) and
//! inversion (`x`), the toes' flexion (`z`). The sagittal coordinates are
//! the planar chain's relative angles with their signs (the knee's model
//! angle is minus its flexion); a right leg (`+z` its lateral side).
//!
//! Each segment is the body of [`crate::full3d::body`]: its 6x6 mass with the
//! added mass of a slender cylinder, its drag per body axis
//! ([`crate::full3d::water::drag_wrench`]) and its buoyancy. The inverse
//! dynamics is a recursive Newton-Euler pass: forward, every segment's
//! body-frame velocity and its rate; per segment Kirchhoff's equations
//! `F = p' - p x omega`, `T = pi' - pi x omega - p x v` with
//! `(p, pi) = M6 (v, omega)` (the paper's equations (8)-(9)) give the wrench
//! its joints must supply besides weight, buoyancy and drag; backward, the
//! wrenches add up the chain and each coordinate's generalised force is the
//! moment about its joint along its axis. Generic over the scalar, so dual
//! numbers differentiate it exactly.

use crate::full3d::body::{cylinder_added_mass, BodyProps};
use crate::full3d::water::{drag_wrench, SegmentWater};
use crate::model::PlanarChain;
use nalgebra::{SMatrix, SVector, Vector3};
use num_dual::DualNum;

/// Segments of the leg: thigh, shank, foot, toes.
pub const SEGMENTS: usize = 4;
/// Coordinates of the leg.
pub const DOF: usize = 7;

/// A body axis: `x` along the segment, `y` normal to it in the sagittal
/// plane (anterior for the thigh of a prone leg), `z` medio-lateral.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    /// Long axis.
    X,
    /// Sagittal normal.
    Y,
    /// Medio-lateral (the planar hinge).
    Z,
}

/// The leg's coordinates, in their order in every vector of the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Coordinate {
    /// Hip flexion (+), the planar hip angle.
    HipFlexion,
    /// Hip adduction (+, towards the midline).
    HipAdduction,
    /// Hip internal rotation (+).
    HipRotation,
    /// The knee's model angle (the planar knee angle; flexion is minus it).
    Knee,
    /// The ankle's model angle (the planar ankle angle).
    Ankle,
    /// Ankle inversion (+, the sole turned towards the midline).
    AnkleInversion,
    /// The toes' model angle (the planar toe angle).
    Toes,
}

impl Coordinate {
    /// Every coordinate, in the model's order.
    pub const ALL: [Coordinate; DOF] = [
        Coordinate::HipFlexion,
        Coordinate::HipAdduction,
        Coordinate::HipRotation,
        Coordinate::Knee,
        Coordinate::Ankle,
        Coordinate::AnkleInversion,
        Coordinate::Toes,
    ];

    /// The segment this coordinate moves (its joint is the segment's proximal one).
    pub fn segment(self) -> usize {
        match self {
            Coordinate::HipFlexion | Coordinate::HipAdduction | Coordinate::HipRotation => 0,
            Coordinate::Knee => 1,
            Coordinate::Ankle | Coordinate::AnkleInversion => 2,
            Coordinate::Toes => 3,
        }
    }

    /// The body axis of the rotation and its sign (a right leg: internal
    /// rotation turns the thigh's front, `+y`, towards `-z`).
    pub fn axis(self) -> (Axis, f64) {
        match self {
            Coordinate::HipFlexion | Coordinate::Knee | Coordinate::Ankle | Coordinate::Toes => {
                (Axis::Z, 1.0)
            }
            Coordinate::HipAdduction => (Axis::Y, 1.0),
            Coordinate::HipRotation => (Axis::X, -1.0),
            Coordinate::AnkleInversion => (Axis::X, 1.0),
        }
    }

    /// The planar chain's joint this coordinate is, if it is in the sagittal plane.
    pub fn planar_joint(self) -> Option<usize> {
        match self {
            Coordinate::HipFlexion => Some(0),
            Coordinate::Knee => Some(1),
            Coordinate::Ankle => Some(2),
            Coordinate::Toes => Some(3),
            _ => None,
        }
    }

    /// Its index in [`Coordinate::ALL`] (every vector of the model).
    pub fn index(self) -> usize {
        self as usize
    }

    /// The coordinate of a file's or table's name.
    pub fn from_name(name: &str) -> Option<Coordinate> {
        Coordinate::ALL.into_iter().find(|c| c.name() == name)
    }

    /// The name used in files and tables.
    pub fn name(self) -> &'static str {
        match self {
            Coordinate::HipFlexion => "hip_flexion",
            Coordinate::HipAdduction => "hip_adduction",
            Coordinate::HipRotation => "hip_rotation",
            Coordinate::Knee => "knee",
            Coordinate::Ankle => "ankle",
            Coordinate::AnkleInversion => "ankle_inversion",
            Coordinate::Toes => "toes",
        }
    }
}

/// The shank, whose proximal joint is the knee.
pub const KNEE_SEGMENT: usize = 1;

/// Indices of the sagittal coordinates, the planar joints' order.
pub const SAGITTAL: [usize; 4] = [0, 3, 4, 6];
/// Indices of the out-of-plane coordinates.
pub const OUT_OF_PLANE: [usize; 3] = [1, 2, 5];

/// The 3D leg hanging from a fixed pelvis.
#[derive(Debug, Clone, PartialEq)]
pub struct Leg3d {
    /// The segments, thigh first, with their added mass.
    pub bodies: [BodyProps; SEGMENTS],
    /// Their water terms (`None` in air).
    pub water: [Option<SegmentWater>; SEGMENTS],
    /// Gravitational acceleration in `-y` (m/s^2).
    pub gravity: f64,
    /// Angle of the pelvis `x` axis from `+x` about `+z` (rad).
    pub pelvis_angle: f64,
    /// Passive stiffness per coordinate (N m/rad).
    pub stiffness: [f64; DOF],
    /// Passive damping per coordinate (N m s/rad).
    pub damping: [f64; DOF],
    /// Relaxed angle of each spring (rad).
    pub rest: [f64; DOF],
}

/// One segment's pose and velocities ([`Leg3d::segment_states`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentState {
    /// Rotation body to world (rows).
    pub rotation: [[f64; 3]; 3],
    /// Centre of mass (world).
    pub com: [f64; 3],
    /// Centre-of-mass velocity in body axes.
    pub v_body: [f64; 3],
    /// Angular velocity in body axes.
    pub w_body: [f64; 3],
}

/// What one inverse-dynamics pass gives at a point.
#[derive(Debug, Clone, Copy)]
pub struct InverseDynamics<T> {
    /// Generalised force each coordinate's muscles must supply (N m).
    pub torque: [T; DOF],
    /// Drag force on the leg, world frame (N); its `x` is the thrust.
    pub drag: [T; 3],
    /// The moments the knee's structures (not its flexors and extensors)
    /// supply to the shank, about the axes the hinge does not turn on
    /// (N m): about the shank's antero-posterior axis, positive towards
    /// adduction (varus) of the shank, and about its long axis, positive
    /// towards internal rotation.
    pub knee_off_axis: [T; 2],
}

impl Leg3d {
    /// The planar `chain` as a 3D leg: the same segments, the sagittal
    /// inertia about both transverse axes and `longitudinal` about the
    /// long axis, the planar water's cylinders (no axial added mass, so the
    /// sagittal restriction is exactly the planar model), the planar
    /// springs on the sagittal coordinates and `out_of_plane`
    /// `(stiffness, damping)` on the others. `None` if a segment's mass
    /// matrix is not positive definite or the chain is in a stream.
    pub fn from_planar(
        chain: &PlanarChain<SEGMENTS>,
        longitudinal: [f64; SEGMENTS],
        out_of_plane: [(f64, f64); 3],
    ) -> Option<Self> {
        if chain
            .water
            .is_some_and(|w| w.settings.swimming_speed != 0.0)
        {
            return None;
        }
        let mut bodies = Vec::with_capacity(SEGMENTS);
        for (i, s) in chain.segments.iter().enumerate() {
            let inertia = Vector3::new(longitudinal[i], s.inertia, s.inertia);
            let added = match &chain.water {
                Some(w) => cylinder_added_mass(s.length, s.com, w.added_mass[i], 0.0),
                None => nalgebra::Matrix6::zeros(),
            };
            bodies.push(BodyProps::with_added_mass(
                s.length, s.mass, s.com, inertia, added,
            )?);
        }
        let water = std::array::from_fn(|i| {
            chain.water.as_ref().map(|w| SegmentWater {
                buoyancy: w.buoyant_mass[i] * chain.gravity,
                drag: w.drag[i],
            })
        });
        let mut stiffness = [0.0; DOF];
        let mut damping = [0.0; DOF];
        let mut rest = [0.0; DOF];
        for (j, &k) in SAGITTAL.iter().enumerate() {
            stiffness[k] = chain.joints.stiffness[j];
            damping[k] = chain.joints.damping[j];
            rest[k] = chain.joints.rest[j];
        }
        for (&k, &(s, d)) in OUT_OF_PLANE.iter().zip(&out_of_plane) {
            stiffness[k] = s;
            damping[k] = d;
        }
        Some(Self {
            bodies: bodies.try_into().ok()?,
            water,
            gravity: chain.gravity,
            pelvis_angle: chain.pelvis_angle,
            stiffness,
            damping,
            rest,
        })
    }

    /// Longitudinal moments of inertia of the chain's segments as solid
    /// cylinders of its water radii, `m r^2 / 2` (zero in air).
    pub fn cylinder_longitudinal(chain: &PlanarChain<SEGMENTS>) -> [f64; SEGMENTS] {
        std::array::from_fn(|i| match &chain.water {
            Some(w) => 0.5 * chain.segments[i].mass * w.radius[i] * w.radius[i],
            None => 0.0,
        })
    }

    /// Inverse dynamics at `(q, q', q'')`: the muscle torques that produce
    /// this motion, springs, weight, buoyancy, drag and added mass included.
    pub fn inverse_dynamics<T: DualNum<f64> + Copy>(
        &self,
        q: &[T; DOF],
        v: &[T; DOF],
        a: &[T; DOF],
    ) -> InverseDynamics<T> {
        let pass = self.forward_pass(q, v, a);
        let (mut torque, knee_off_axis) = self.backward_pass(&pass);
        for (k, t) in torque.iter_mut().enumerate() {
            // the springs' torque is the muscles' help: subtract it
            let passive = (q[k] - self.rest[k]) * (-self.stiffness[k]) + v[k] * (-self.damping[k]);
            *t -= passive;
        }
        let mut drag = [T::zero(); 3];
        for s in &pass.segments {
            drag = add(&drag, &s.drag);
        }
        InverseDynamics {
            torque,
            drag,
            knee_off_axis,
        }
    }

    /// Mass matrix `M(q)` (added mass included) and the bias `b(q, q')` of
    /// `M q'' + b = tau` ([`Self::inverse_dynamics`] is linear in `q''`).
    pub fn mass_and_bias(
        &self,
        q: &[f64; DOF],
        v: &[f64; DOF],
    ) -> (SMatrix<f64, DOF, DOF>, SVector<f64, DOF>) {
        let zero = [0.0; DOF];
        let b = SVector::from(self.inverse_dynamics(q, v, &zero).torque);
        let m = SMatrix::from_fn(|r, c| {
            let mut e = [0.0; DOF];
            e[c] = 1.0;
            self.inverse_dynamics(q, v, &e).torque[r] - b[r]
        });
        (m, b)
    }

    /// Forward dynamics: `q''` under muscle torques `tau`; `None` if the
    /// mass matrix is singular.
    pub fn accelerations(
        &self,
        q: &[f64; DOF],
        v: &[f64; DOF],
        tau: &[f64; DOF],
    ) -> Option<[f64; DOF]> {
        let (m, b) = self.mass_and_bias(q, v);
        let a = m.cholesky()?.solve(&(SVector::from(*tau) - b));
        Some(a.into())
    }

    /// Total energy: kinetic (body and entrained water), weight less
    /// buoyancy, springs.
    pub fn energy(&self, q: &[f64; DOF], v: &[f64; DOF]) -> f64 {
        let pass = self.forward_pass(q, v, &[0.0; DOF]);
        let mut e = 0.0;
        for (i, s) in pass.segments.iter().enumerate() {
            let body = &self.bodies[i];
            let (vb, wb) = (vec3(&s.v_body), vec3(&s.w_body));
            e += body.kinetic_energy(&vb, &wb) + self.weight(i) * s.com[1];
        }
        let springs = (0..DOF).map(|k| 0.5 * self.stiffness[k] * (q[k] - self.rest[k]).powi(2));
        e + springs.sum::<f64>()
    }

    /// World positions of the hip, knee, ankle, toe joint and toe tip.
    pub fn joint_positions(&self, q: &[f64; DOF]) -> [[f64; 3]; SEGMENTS + 1] {
        let pass = self.forward_pass(q, &[0.0; DOF], &[0.0; DOF]);
        let mut out = [[0.0; 3]; SEGMENTS + 1];
        for (i, s) in pass.segments.iter().enumerate() {
            out[i] = s.joint;
            out[i + 1] = add(&s.joint, &s.to_next);
        }
        out
    }

    /// Every segment's pose and body-frame velocities at `(q, q')`:
    /// `(rotation body to world (rows), CoM position, CoM velocity in body
    /// axes, angular velocity in body axes)`.
    pub fn segment_states(&self, q: &[f64; DOF], v: &[f64; DOF]) -> [SegmentState; SEGMENTS] {
        let pass = self.forward_pass(q, v, &[0.0; DOF]);
        std::array::from_fn(|i| {
            let s = &pass.segments[i];
            SegmentState {
                rotation: s.rotation,
                com: s.com,
                v_body: s.v_body,
                w_body: s.w_body,
            }
        })
    }

    /// Orientation (body to world, rows) of every segment.
    pub fn orientations(&self, q: &[f64; DOF]) -> [[[f64; 3]; 3]; SEGMENTS] {
        let pass = self.forward_pass(q, &[0.0; DOF], &[0.0; DOF]);
        std::array::from_fn(|i| pass.segments[i].rotation)
    }

    /// Weight less buoyancy of segment `i` (N, acting in `-y`).
    fn weight(&self, i: usize) -> f64 {
        let b = self.water[i].map_or(0.0, |w| w.buoyancy);
        self.bodies[i].mass * self.gravity - b
    }

    /// Kinematics and the joints' wrench of every segment.
    fn forward_pass<T: DualNum<f64> + Copy>(
        &self,
        q: &[T; DOF],
        v: &[T; DOF],
        a: &[T; DOF],
    ) -> Pass<T> {
        let (s, c) = self.pelvis_angle.sin_cos();
        let mut rot: Mat<T> = constant(&[[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]);
        let zero = [T::zero(); 3];
        let (mut w, mut alpha) = (zero, zero);
        let (mut joint, mut vj, mut aj) = (zero, zero, zero);
        let mut axes = [zero; DOF];
        let segments = std::array::from_fn(|i| {
            for k in (0..DOF).filter(|&k| Coordinate::ALL[k].segment() == i) {
                let (axis, sign) = Coordinate::ALL[k].axis();
                rot = matmul(&rot, &rotation(axis, q[k] * sign));
                let u = scale(&column(&rot, axis), T::from(sign));
                let wu = scale(&u, v[k]);
                // alpha += u q'' + omega x (u q'), omega before this rotation
                alpha = add(&add(&alpha, &scale(&u, a[k])), &cross(&w, &wu));
                w = add(&w, &wu);
                axes[k] = u;
            }
            let body = &self.bodies[i];
            let seg = self.segment_terms(i, body, &rot, &w, &alpha, (&joint, &vj, &aj));
            // the next joint
            let d = seg.to_next;
            let (vd, ad) = point_motion(&w, &alpha, &d);
            joint = add(&joint, &d);
            vj = add(&vj, &vd);
            aj = add(&aj, &ad);
            seg
        });
        Pass { segments, axes }
    }

    /// One segment's kinematics and the wrench its proximal joint must
    /// supply (world frame, moment about the centre of mass).
    fn segment_terms<T: DualNum<f64> + Copy>(
        &self,
        i: usize,
        body: &BodyProps,
        rot: &Mat<T>,
        w: &Vec3<T>,
        alpha: &Vec3<T>,
        (joint, vj, aj): (&Vec3<T>, &Vec3<T>, &Vec3<T>),
    ) -> SegmentPass<T> {
        let long = column(rot, Axis::X);
        let to_com = scale(&long, T::from(body.com));
        let to_next = scale(&long, T::from(body.length));
        let (vc, ac) = point_motion(w, alpha, &to_com);
        let (vc, ac) = (add(vj, &vc), add(aj, &ac));
        // body-frame velocities and the rates of their components
        let vb = mat_t_vec(rot, &vc);
        let wb = mat_t_vec(rot, w);
        let dvb = sub(&mat_t_vec(rot, &ac), &cross(&wb, &vb));
        let dwb = mat_t_vec(rot, alpha);
        // Kirchhoff: F = p' - p x omega, T = pi' - pi x omega - p x v
        let (p, pi) = impulses(body, &vb, &wb);
        let (dp, dpi) = impulses(body, &dvb, &dwb);
        let force = sub(&dp, &cross(&p, &wb));
        let torque = sub(&sub(&dpi, &cross(&pi, &wb)), &cross(&p, &vb));
        // less weight and buoyancy (world -y) and drag, all in body axes
        let gravity = mat_t_vec(rot, &[T::zero(), T::from(-self.weight(i)), T::zero()]);
        let (fd, td) = match &self.water[i] {
            Some(wt) if wt.drag != 0.0 => {
                let (f, t) = drag_wrench(wt.drag, body.com, body.length, &v3(&vb), &v3(&wb));
                ([f.x, f.y, f.z], [t.x, t.y, t.z])
            }
            _ => ([T::zero(); 3], [T::zero(); 3]),
        };
        let f_joint = sub(&sub(&force, &gravity), &fd);
        let t_joint = sub(&torque, &td);
        SegmentPass {
            rotation: rot.map(|r| r.map(|x| x.re())),
            joint: joint.map(|x| x.re()),
            com: add(joint, &to_com).map(|x| x.re()),
            to_com,
            to_next,
            long,
            normal: column(rot, Axis::Y),
            v_body: vb.map(|x| x.re()),
            w_body: wb.map(|x| x.re()),
            force: mat_vec(rot, &f_joint),
            moment: mat_vec(rot, &t_joint),
            drag: mat_vec(rot, &fd),
        }
    }

    /// Each coordinate's generalised force: the moment about its joint of
    /// the wrenches of its segment and every segment beyond, along its
    /// axis; and the knee's moments off its hinge axis.
    fn backward_pass<T: DualNum<f64> + Copy>(&self, pass: &Pass<T>) -> ([T; DOF], [T; 2]) {
        let zero = [T::zero(); 3];
        let (mut f_next, mut n_next) = (zero, zero);
        let mut out = [T::zero(); DOF];
        let mut knee = [T::zero(); 2];
        for i in (0..SEGMENTS).rev() {
            let s = &pass.segments[i];
            let f = add(&s.force, &f_next);
            let n = add(
                &add(&s.moment, &cross(&s.to_com, &s.force)),
                &add(&n_next, &cross(&s.to_next, &f_next)),
            );
            for k in (0..DOF).filter(|&k| Coordinate::ALL[k].segment() == i) {
                out[k] = dot(&pass.axes[k], &n);
            }
            if i == KNEE_SEGMENT {
                // +y turns the shank's distal end to -z (adduction), -x is
                // internal rotation (as the hip's axes)
                knee = [dot(&s.normal, &n), -dot(&s.long, &n)];
            }
            f_next = f;
            n_next = n;
        }
        (out, knee)
    }
}

/// The forward pass of one inverse-dynamics evaluation.
struct Pass<T> {
    segments: [SegmentPass<T>; SEGMENTS],
    /// Each coordinate's rotation axis, world frame.
    axes: [Vec3<T>; DOF],
}

/// One segment of the forward pass (values of the real part where only
/// reports need them).
struct SegmentPass<T> {
    rotation: [[f64; 3]; 3],
    joint: [f64; 3],
    com: [f64; 3],
    to_com: Vec3<T>,
    to_next: Vec3<T>,
    /// The segment's long axis (world).
    long: Vec3<T>,
    /// Its sagittal normal `y` (world).
    normal: Vec3<T>,
    v_body: [f64; 3],
    w_body: [f64; 3],
    /// Force the proximal joint supplies (world).
    force: Vec3<T>,
    /// Moment the proximal joint supplies about the centre of mass (world).
    moment: Vec3<T>,
    /// Drag force (world).
    drag: Vec3<T>,
}

type Vec3<T> = [T; 3];
/// Rows of a 3x3 matrix.
type Mat<T> = [[T; 3]; 3];

fn add<T: DualNum<f64> + Copy>(a: &Vec3<T>, b: &Vec3<T>) -> Vec3<T> {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn sub<T: DualNum<f64> + Copy>(a: &Vec3<T>, b: &Vec3<T>) -> Vec3<T> {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn scale<T: DualNum<f64> + Copy>(a: &Vec3<T>, s: T) -> Vec3<T> {
    [a[0] * s, a[1] * s, a[2] * s]
}

fn dot<T: DualNum<f64> + Copy>(a: &Vec3<T>, b: &Vec3<T>) -> T {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross<T: DualNum<f64> + Copy>(a: &Vec3<T>, b: &Vec3<T>) -> Vec3<T> {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn mat_vec<T: DualNum<f64> + Copy>(m: &Mat<T>, v: &Vec3<T>) -> Vec3<T> {
    std::array::from_fn(|r| dot(&m[r], v))
}

fn mat_t_vec<T: DualNum<f64> + Copy>(m: &Mat<T>, v: &Vec3<T>) -> Vec3<T> {
    std::array::from_fn(|c| m[0][c] * v[0] + m[1][c] * v[1] + m[2][c] * v[2])
}

fn matmul<T: DualNum<f64> + Copy>(a: &Mat<T>, b: &Mat<T>) -> Mat<T> {
    std::array::from_fn(|r| {
        std::array::from_fn(|c| a[r][0] * b[0][c] + a[r][1] * b[1][c] + a[r][2] * b[2][c])
    })
}

fn column<T: Copy>(m: &Mat<T>, axis: Axis) -> Vec3<T> {
    let c = axis as usize;
    [m[0][c], m[1][c], m[2][c]]
}

fn constant<T: DualNum<f64> + Copy>(m: &[[f64; 3]; 3]) -> Mat<T> {
    m.map(|r| r.map(T::from))
}

/// Rotation by `angle` about a body axis.
fn rotation<T: DualNum<f64> + Copy>(axis: Axis, angle: T) -> Mat<T> {
    let (s, c) = (angle.sin(), angle.cos());
    let (o, l) = (T::zero(), T::one());
    match axis {
        Axis::X => [[l, o, o], [o, c, -s], [o, s, c]],
        Axis::Y => [[c, o, s], [o, l, o], [-s, o, c]],
        Axis::Z => [[c, -s, o], [s, c, o], [o, o, l]],
    }
}

/// Velocity and acceleration of a point `d` from a frame's origin relative
/// to the origin's, for the frame's `omega` and `alpha`.
fn point_motion<T: DualNum<f64> + Copy>(
    w: &Vec3<T>,
    alpha: &Vec3<T>,
    d: &Vec3<T>,
) -> (Vec3<T>, Vec3<T>) {
    let wd = cross(w, d);
    (wd, add(&cross(alpha, d), &cross(w, &wd)))
}

/// `(p, pi) = M6 (v, omega)` for a generic scalar.
fn impulses<T: DualNum<f64> + Copy>(
    body: &BodyProps,
    v: &Vec3<T>,
    w: &Vec3<T>,
) -> (Vec3<T>, Vec3<T>) {
    let x = [v[0], v[1], v[2], w[0], w[1], w[2]];
    let row = |r: usize| {
        (0..6)
            .filter(|&c| body.m6[(r, c)] != 0.0)
            .fold(T::zero(), |acc, c| acc + x[c] * body.m6[(r, c)])
    };
    ([row(0), row(1), row(2)], [row(3), row(4), row(5)])
}

fn v3<T: DualNum<f64> + Copy>(a: &Vec3<T>) -> Vector3<T> {
    Vector3::new(a[0], a[1], a[2])
}

fn vec3(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}
