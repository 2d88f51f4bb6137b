//! The whole model: eight (or four) SE(3) segments, flexible joints to a
//! tethered pelvis, gravity, water; the right-hand side of the equations of
//! motion, energies and impulses.

use super::body::{quaternion_rate, BodyProps, BodyRate, BodyState};
use super::joint::{hinge, joint_angles, Joint, JointKind, Parent};
use super::water::{drag_wrench, SegmentWater};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// Segments per leg (thigh, shank, foot, toes): the planar chain's
/// [`crate::model::NSEG`], under the name the 3D code reads as "per leg".
pub use crate::model::NSEG as SEGMENTS;

/// The 3D model of one or two legs hanging from a tethered pelvis.
#[derive(Debug, Clone, PartialEq)]
pub struct Model3d {
    /// Segments, leg by leg, proximal first (body `4 leg + i`).
    pub bodies: Vec<BodyProps>,
    /// Water terms per body (`None` in air).
    pub water: Vec<Option<SegmentWater>>,
    /// Joints, leg by leg, hip first (joint `4 leg + j` has child body `4 leg + j`).
    pub joints: Vec<Joint>,
    /// Gravitational acceleration in -y (m/s^2).
    pub gravity: f64,
    /// Angle of the pelvis `x` axis from +x about +z (rad); hip angles are
    /// measured from it (`q_1 = phi_1 - pelvis_angle`).
    pub pelvis_angle: f64,
    /// Prescribed roll of the pelvis about the world `x` (swimming) axis
    /// through the origin; `None` for a fixed (tethered) pelvis.
    pub pelvis_roll: Option<PelvisRoll>,
}

/// A prescribed pelvis roll `theta(t) = amplitude sin(2 pi frequency t)`
/// about the world `x` axis (front-crawl body roll).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PelvisRoll {
    /// Amplitude (rad).
    pub amplitude: f64,
    /// Frequency (Hz).
    pub frequency: f64,
}

impl PelvisRoll {
    /// Roll rotation and the pelvis angular velocity (world) at time `t`.
    pub fn pose(&self, t: f64) -> (Matrix3<f64>, Vector3<f64>) {
        let w = 2.0 * std::f64::consts::PI * self.frequency;
        let (s, c) = (w * t).sin_cos();
        let theta = self.amplitude * s;
        let rate = self.amplitude * w * c;
        let r = nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), theta).into_inner();
        (r, Vector3::new(rate, 0.0, 0.0))
    }
}

/// Most legs a model has.
pub const MAX_LEGS: usize = 2;

/// Quantities integrated along a run, per leg: the drag force on the leg
/// (world, N), the power of its active hinge torques `sum_j tau_j q_j'` (W),
/// and the power the moving pelvis delivers (W, both legs).  As integrands
/// they are rates; [`crate::full3d::Trajectory3d`] holds their integrals.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Integrands {
    /// Drag force per leg.
    pub drag: [Vector3<f64>; MAX_LEGS],
    /// Active power per leg.
    pub active_power: [f64; MAX_LEGS],
    /// Pelvis power.
    pub pelvis_power: f64,
}

impl Integrands {
    /// `self += a * other`.
    #[inline]
    pub fn add_scaled(&mut self, a: f64, other: &Self) {
        for l in 0..MAX_LEGS {
            self.drag[l] += other.drag[l] * a;
            self.active_power[l] += a * other.active_power[l];
        }
        self.pelvis_power += a * other.pelvis_power;
    }
}

/// Per-evaluation scratch space, allocated once.
#[derive(Debug, Clone, Default)]
pub struct Workspace {
    rot: Vec<Matrix3<f64>>,
    vel: Vec<Vector3<f64>>,
    omega: Vec<Vector3<f64>>,
    force: Vec<Vector3<f64>>,
    torque: Vec<Vector3<f64>>,
}

impl Workspace {
    /// Space for `n` bodies.
    pub fn new(n: usize) -> Self {
        Self {
            rot: vec![Matrix3::identity(); n],
            vel: vec![Vector3::zeros(); n],
            omega: vec![Vector3::zeros(); n],
            force: vec![Vector3::zeros(); n],
            torque: vec![Vector3::zeros(); n],
        }
    }
}

/// Force `F` on the child at its attachment (the parent gets `-F` at its
/// own), couple `T` on the child (the parent gets `-T`) and the power of
/// the active torques `tau` (one per coordinate of the joint).
#[inline]
fn joint_wrench(
    j: &Joint,
    k: &JointKin,
    rc: &Matrix3<f64>,
    tau: &[f64],
) -> (Vector3<f64>, Vector3<f64>, f64) {
    let cp = &j.coupling;
    let f = -(k.d * cp.translation_stiffness + k.dd * cp.translation_damping);
    let mut t = off_axis_couple(j, k, rc);
    let coords = joint_angles(j.kind, &k.axes_p, rc);
    let mut power = 0.0;
    for (c, &active) in tau.iter().enumerate().take(j.kind.coordinates()) {
        let rate = coords.rates[c].dot(&k.dw);
        let (stiffness, damping, rest) = spring(j, c);
        let total = active - stiffness * (coords.angles[c] - rest) - damping * rate;
        t += coords.rates[c] * total;
        power += active * rate;
    }
    (f, t, power)
}

/// `(stiffness, damping, rest)` of coordinate `c` of joint `j`.
fn spring(j: &Joint, c: usize) -> (f64, f64, f64) {
    let cp = &j.coupling;
    match c {
        0 => (cp.hinge_stiffness, cp.hinge_damping, cp.hinge_rest),
        _ => (j.extra_springs[c - 1].0, j.extra_springs[c - 1].1, 0.0),
    }
}

/// The couple of the off-axis coupling on the child (the parent gets its
/// negative): what holds the rotations the joint does not have.
fn off_axis_couple(j: &Joint, k: &JointKin, rc: &Matrix3<f64>) -> Vector3<f64> {
    let cp = &j.coupling;
    let zp: Vector3<f64> = k.axes_p.column(2).into();
    match j.kind {
        JointKind::Hinge => {
            let zc: Vector3<f64> = rc.column(2).into();
            let mut t = zc.cross(&zp) * cp.off_axis_stiffness;
            if cp.off_axis_damping != 0.0 {
                // mean hinge axis (the parent's if the two are opposed)
                let axis = (zp + zc).try_normalize(1e-12).unwrap_or(zp);
                let perp = k.dw - axis * k.dw.dot(&axis);
                t -= perp * cp.off_axis_damping;
            }
            t
        }
        JointKind::Universal => {
            // potential 1/2 k_r s^2, s = x_C . z_P; the held axis n = z_P x x_C
            let xc: Vector3<f64> = rc.column(0).into();
            let s = xc.dot(&zp);
            let mut t = xc.cross(&zp) * (-cp.off_axis_stiffness * s);
            if let Some(n) = zp.cross(&xc).try_normalize(1e-12) {
                t -= n * (n.dot(&k.dw) * cp.off_axis_damping);
            }
            t
        }
        JointKind::Ball => Vector3::zeros(),
    }
}

/// Elastic energy of joint `j`'s off-axis coupling and coordinate springs.
fn joint_energy(j: &Joint, k: &JointKin, rc: &Matrix3<f64>) -> f64 {
    let cp = &j.coupling;
    let zp: Vector3<f64> = k.axes_p.column(2).into();
    let off_axis = match j.kind {
        JointKind::Hinge => cp.off_axis_stiffness * (1.0 - rc.column(2).dot(&zp)),
        JointKind::Universal => 0.5 * cp.off_axis_stiffness * rc.column(0).dot(&zp).powi(2),
        JointKind::Ball => 0.0,
    };
    let coords = joint_angles(j.kind, &k.axes_p, rc);
    let springs: f64 = (0..j.kind.coordinates())
        .map(|c| {
            let (stiffness, _, rest) = spring(j, c);
            0.5 * stiffness * (coords.angles[c] - rest).powi(2)
        })
        .sum();
    0.5 * cp.translation_stiffness * k.d.norm_squared() + off_axis + springs
}

/// Every body's rotation and its CoM and angular velocities in the world frame.
#[allow(clippy::type_complexity)]
fn world_motion(states: &[BodyState]) -> (Vec<Matrix3<f64>>, Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
    let rot: Vec<Matrix3<f64>> = states.iter().map(|s| s.rotation()).collect();
    let vel = states.iter().zip(&rot).map(|(s, r)| r * s.v).collect();
    let omega = states.iter().zip(&rot).map(|(s, r)| r * s.w).collect();
    (rot, vel, omega)
}

/// World-frame kinematics of both sides of a joint.
struct JointKin {
    /// Parent attachment offset from the parent's CoM (world; zero for the pelvis).
    rp: Vector3<f64>,
    /// Child attachment offset from the child's CoM (world).
    rc: Vector3<f64>,
    /// Translation `d = p_C - p_P`.
    d: Vector3<f64>,
    /// Its rate.
    dd: Vector3<f64>,
    /// Parent axes.
    axes_p: Matrix3<f64>,
    /// Relative angular velocity `omega_C - omega_P` (world).
    dw: Vector3<f64>,
}

impl Model3d {
    /// Number of legs.
    pub fn legs(&self) -> usize {
        self.bodies.len() / SEGMENTS
    }

    /// Joint coordinates: one per hinge, more for multi-axis joints (the
    /// length of the torque vector of [`Self::rates`]).
    pub fn num_coordinates(&self) -> usize {
        self.joints.iter().map(|j| j.kind.coordinates()).sum()
    }

    /// Every joint coordinate and its rate at time `t`, in torque order.
    pub fn coordinates(&self, t: f64, states: &[BodyState]) -> Vec<(f64, f64)> {
        let (rot, vel, omega) = world_motion(states);
        let pelvis = self.pelvis_pose(t);
        let mut out = Vec::with_capacity(self.num_coordinates());
        for j in &self.joints {
            let k = self.joint_kin(&pelvis, j, states, &rot, &vel, &omega);
            let c = joint_angles(j.kind, &k.axes_p, &rot[j.child]);
            for i in 0..j.kind.coordinates() {
                out.push((c.angles[i], c.rates[i].dot(&k.dw)));
            }
        }
        out
    }

    /// Degrees of freedom (6 per segment).
    pub fn dof(&self) -> usize {
        6 * self.bodies.len()
    }

    /// Pelvis roll rotation and angular velocity at `t` (identity and zero
    /// when tethered).
    pub fn pelvis_pose(&self, t: f64) -> (Matrix3<f64>, Vector3<f64>) {
        match &self.pelvis_roll {
            None => (Matrix3::identity(), Vector3::zeros()),
            Some(r) => r.pose(t),
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn joint_kin(
        &self,
        pelvis: &(Matrix3<f64>, Vector3<f64>),
        j: &Joint,
        states: &[BodyState],
        rot: &[Matrix3<f64>],
        vel: &[Vector3<f64>],
        omega: &[Vector3<f64>],
    ) -> JointKin {
        let c = j.child;
        let rc = rot[c] * j.child_offset;
        let pc = states[c].x + rc;
        let uc = vel[c] + omega[c].cross(&rc);
        let (rp, pp, up, axes_p, wp) = match j.parent {
            Parent::Pelvis { hip, axes } => {
                let (r, w) = pelvis;
                let hip = r * hip;
                (Vector3::zeros(), hip, w.cross(&hip), r * axes, *w)
            }
            Parent::Segment(p) => {
                let rp = rot[p] * j.parent_offset;
                (
                    rp,
                    states[p].x + rp,
                    vel[p] + omega[p].cross(&rp),
                    rot[p],
                    omega[p],
                )
            }
        };
        JointKin {
            rp,
            rc,
            d: pc - pp,
            dd: uc - up,
            axes_p,
            dw: omega[c] - wp,
        }
    }

    /// Right-hand side: the rates of every body under joint torques `tau`
    /// (joint convention, one per coordinate of every joint in order,
    /// `tau.len() == num_coordinates()`; one per joint for hinges).
    /// Returns the integrands of the run's summaries (see [`Integrands`] and
    /// [`Model3d::pelvis_power`]).
    pub fn rates(
        &self,
        t: f64,
        states: &[BodyState],
        tau: &[f64],
        out: &mut [BodyRate],
        ws: &mut Workspace,
    ) -> Integrands {
        let n = self.bodies.len();
        let mut out_i = Integrands::default();
        let pelvis = self.pelvis_pose(t);
        for (b, s) in states.iter().enumerate() {
            let r = s.rotation();
            ws.rot[b] = r;
            ws.vel[b] = r * s.v;
            ws.omega[b] = r * s.w;
            let mut fy = -self.bodies[b].mass * self.gravity;
            if let Some(w) = &self.water[b] {
                fy += w.buoyancy;
            }
            ws.force[b] = Vector3::new(0.0, fy, 0.0);
            ws.torque[b] = Vector3::zeros();
        }
        let mut first = 0;
        for (ji, j) in self.joints.iter().enumerate() {
            let k = self.joint_kin(&pelvis, j, states, &ws.rot, &ws.vel, &ws.omega);
            let n = j.kind.coordinates();
            let (f, t, power) = joint_wrench(j, &k, &ws.rot[j.child], &tau[first..first + n]);
            first += n;
            out_i.active_power[ji / SEGMENTS] += power;
            if let Parent::Pelvis { hip, .. } = j.parent {
                if self.pelvis_roll.is_some() {
                    let up = pelvis.1.cross(&(pelvis.0 * hip));
                    out_i.pelvis_power += f.dot(&up) + t.dot(&pelvis.1);
                }
            }
            ws.force[j.child] += f;
            ws.torque[j.child] += k.rc.cross(&f) + t;
            if let Parent::Segment(p) = j.parent {
                ws.force[p] -= f;
                ws.torque[p] -= k.rp.cross(&f) + t;
            }
        }
        for b in 0..n {
            let s = &states[b];
            let rt = ws.rot[b].transpose();
            let mut fb = rt * ws.force[b];
            let mut tb = rt * ws.torque[b];
            let body = &self.bodies[b];
            if let Some(w) = &self.water[b] {
                let (fd, td) = drag_wrench(w.drag, body.com, body.length, &s.v, &s.w);
                fb += fd;
                tb += td;
                out_i.drag[b / SEGMENTS] += ws.rot[b] * fd;
            }
            let (dv, dw) = body.accelerations(&s.v, &s.w, &fb, &tb);
            out[b] = BodyRate {
                dx: ws.vel[b],
                dq: quaternion_rate(&s.q, &s.w),
                dv,
                dw,
            };
        }
        out_i
    }

    /// Per joint at time `t`: hinge angle `q`, its rate `q'`, and the
    /// translation `d` expressed in the parent's axes.
    pub fn joint_coordinates(&self, t: f64, states: &[BodyState]) -> Vec<(f64, f64, Vector3<f64>)> {
        let (rot, vel, omega) = world_motion(states);
        let pelvis = self.pelvis_pose(t);
        self.joints
            .iter()
            .map(|j| {
                let k = self.joint_kin(&pelvis, j, states, &rot, &vel, &omega);
                let (q, g) = hinge(&k.axes_p, &rot[j.child]);
                (q, g.dot(&k.dw), k.axes_p.transpose() * k.d)
            })
            .collect()
    }

    /// Power the moving pelvis delivers to the legs at time `t` under hinge
    /// torques `tau`: `sum (F . u_P + T . omega_P)` over the hip joints, with
    /// `F`, `T` the joint's force and couple on the thigh and `u_P`,
    /// `omega_P` the pelvis's attachment velocity and angular velocity (zero
    /// when tethered).  With the active power and the dissipation it closes
    /// the energy balance.
    pub fn pelvis_power(&self, t: f64, states: &[BodyState], tau: &[f64]) -> f64 {
        let (rot, vel, omega) = world_motion(states);
        let pelvis = self.pelvis_pose(t);
        let mut p = 0.0;
        let mut first = 0;
        for j in &self.joints {
            let n = j.kind.coordinates();
            first += n;
            if let Parent::Pelvis { hip, .. } = j.parent {
                let k = self.joint_kin(&pelvis, j, states, &rot, &vel, &omega);
                let own = &tau[first - n..first];
                let (f, tq, _) = joint_wrench(j, &k, &rot[j.child], own);
                let up = pelvis.1.cross(&(pelvis.0 * hip));
                p += f.dot(&up) + tq.dot(&pelvis.1);
            }
        }
        p
    }

    /// Largest angle between a joint's two hinge axes `z_P`, `z_C` at time
    /// `t` (rad), with the joint's index.  The hinge angle needs the child's
    /// long axis out of the parent's hinge direction; below 1 rad it is.
    pub fn max_off_axis_angle(&self, t: f64, states: &[BodyState]) -> (f64, usize) {
        let rot: Vec<Matrix3<f64>> = states.iter().map(|s| s.rotation()).collect();
        let (r, _) = self.pelvis_pose(t);
        let mut worst = (0.0, 0);
        for (ji, j) in self.joints.iter().enumerate() {
            let zp: Vector3<f64> = match j.parent {
                Parent::Pelvis { axes, .. } => (r * axes).column(2).into(),
                Parent::Segment(p) => rot[p].column(2).into(),
            };
            let zc: Vector3<f64> = rot[j.child].column(2).into();
            let a = zp.dot(&zc).clamp(-1.0, 1.0).acos();
            if a > worst.0 {
                worst = (a, ji);
            }
        }
        worst
    }

    /// Total energy at time `t`: kinetic (body and entrained water),
    /// gravity, buoyancy and every joint spring (conserved without water,
    /// damping, torques and pelvis roll).
    pub fn energy(&self, t: f64, states: &[BodyState]) -> f64 {
        let mut e = 0.0;
        for (b, s) in states.iter().enumerate() {
            let body = &self.bodies[b];
            e += body.kinetic_energy(&s.v, &s.w);
            let mut wy = body.mass * self.gravity;
            if let Some(w) = &self.water[b] {
                wy -= w.buoyancy;
            }
            e += wy * s.x.y;
        }
        let rot: Vec<Matrix3<f64>> = states.iter().map(|s| s.rotation()).collect();
        let zeros = vec![Vector3::zeros(); states.len()];
        let pelvis = self.pelvis_pose(t);
        for j in &self.joints {
            let k = self.joint_kin(&pelvis, j, states, &rot, &zeros, &zeros);
            e += joint_energy(j, &k, &rot[j.child]);
        }
        e
    }

    /// Total Kirchhoff impulses in the world frame: linear `sum R p` and
    /// angular about `point`, `sum (x - point) x R p + R pi`.
    pub fn impulses(
        &self,
        states: &[BodyState],
        point: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let mut lin = Vector3::zeros();
        let mut ang = Vector3::zeros();
        for (b, s) in states.iter().enumerate() {
            let r = s.rotation();
            let (p, pi) = self.bodies[b].impulses(&s.v, &s.w);
            let pw = r * p;
            lin += pw;
            ang += (s.x - point).cross(&pw) + r * pi;
        }
        (lin, ang)
    }

    /// Total water drag force on all segments, world frame (zero in air);
    /// its `x` component is the thrust (+x forward for the prone leg).
    pub fn drag_force(&self, states: &[BodyState]) -> Vector3<f64> {
        let mut f = Vector3::zeros();
        for ((s, body), w) in states.iter().zip(&self.bodies).zip(&self.water) {
            if let Some(w) = w {
                let (fd, _) = drag_wrench(w.drag, body.com, body.length, &s.v, &s.w);
                f += s.rotation() * fd;
            }
        }
        f
    }

    /// Hip centre of leg `leg` with the pelvis at its reference pose (world;
    /// the origin if the leg's first joint is not on the pelvis).
    pub fn hip(&self, leg: usize) -> Vector3<f64> {
        match self.joints.get(SEGMENTS * leg).map(|j| j.parent) {
            Some(Parent::Pelvis { hip, .. }) => hip,
            _ => Vector3::zeros(),
        }
    }

    /// A state with every leg in the sagittal pose of absolute angles `phi`
    /// and rates `dphi` (one set per leg), all joints closed (`d = 0`).
    pub fn planar_state(
        &self,
        phi: &[[f64; SEGMENTS]],
        dphi: &[[f64; SEGMENTS]],
    ) -> Vec<BodyState> {
        let mut out = Vec::with_capacity(self.bodies.len());
        for leg in 0..self.legs() {
            let mut p = self.hip(leg);
            let mut vp = Vector3::<f64>::zeros();
            for i in 0..SEGMENTS {
                let b = &self.bodies[SEGMENTS * leg + i];
                let (ph, w) = (phi[leg][i], dphi[leg][i]);
                let e = Vector3::new(ph.cos(), ph.sin(), 0.0);
                let n = Vector3::new(-ph.sin(), ph.cos(), 0.0);
                let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), ph);
                let x = p + e * b.com;
                let v = vp + n * (w * b.com);
                out.push(BodyState {
                    x,
                    q: q.into_inner(),
                    v: q.inverse() * v,
                    w: Vector3::new(0.0, 0.0, w),
                });
                p += e * b.length;
                vp += n * (w * b.length);
            }
        }
        out
    }
}
