//! Time integration on the group: classical RK4 on (position, quaternion,
//! body velocities) with the quaternion kinematics `q' = 1/2 q (0, omega)`
//! and renormalisation of every quaternion after each step (Crouch-Grossman
//! style projection back onto SO(3)).  Fixed steps; the step must resolve the
//! stiff joint couplings (see [`stable_step`]).

use super::body::{BodyRate, BodyState};
use super::dynamics::{Integrands, Model3d, Workspace};
use super::joint::Parent;
use nalgebra::Quaternion;

/// Reusable RK4 stage storage for a model of `n` bodies.
#[derive(Debug, Clone)]
pub struct Rk4Group {
    k: [Vec<BodyRate>; 4],
    stage: Vec<BodyState>,
    tau: Vec<f64>,
    ws: Workspace,
}

fn axpy(out: &mut [BodyState], x: &[BodyState], k: &[BodyRate], h: f64) {
    for ((o, s), r) in out.iter_mut().zip(x).zip(k) {
        o.x = s.x + r.dx * h;
        o.q = s.q + r.dq * h;
        o.v = s.v + r.dv * h;
        o.w = s.w + r.dw * h;
    }
}

impl Rk4Group {
    /// Workspace for `model`.
    pub fn new(model: &Model3d) -> Self {
        let n = model.bodies.len();
        Self {
            k: std::array::from_fn(|_| vec![BodyRate::default(); n]),
            stage: vec![
                BodyState {
                    x: Default::default(),
                    q: Quaternion::identity(),
                    v: Default::default(),
                    w: Default::default(),
                };
                n
            ],
            tau: vec![0.0; model.num_coordinates()],
            ws: Workspace::new(n),
        }
    }

    /// One RK4 step of size `h` from time `t`; `torque(t, tau)` fills the
    /// hinge torques (joint convention) at time `t`.  Returns the step's
    /// integrals (same RK4 quadrature) of the [`Integrands`].
    pub fn step<F: FnMut(f64, &mut [f64])>(
        &mut self,
        model: &Model3d,
        torque: &mut F,
        t: f64,
        x: &mut [BodyState],
        h: f64,
    ) -> Integrands {
        let [k1, k2, k3, k4] = &mut self.k;
        torque(t, &mut self.tau);
        let e1 = model.rates(t, x, &self.tau, k1, &mut self.ws);
        axpy(&mut self.stage, x, k1, 0.5 * h);
        torque(t + 0.5 * h, &mut self.tau);
        let e2 = model.rates(t + 0.5 * h, &self.stage, &self.tau, k2, &mut self.ws);
        axpy(&mut self.stage, x, k2, 0.5 * h);
        let e3 = model.rates(t + 0.5 * h, &self.stage, &self.tau, k3, &mut self.ws);
        axpy(&mut self.stage, x, k3, h);
        torque(t + h, &mut self.tau);
        let e4 = model.rates(t + h, &self.stage, &self.tau, k4, &mut self.ws);
        let c = h / 6.0;
        for (i, s) in x.iter_mut().enumerate() {
            let (a, b, d, e) = (&k1[i], &k2[i], &k3[i], &k4[i]);
            s.x += (a.dx + (b.dx + d.dx) * 2.0 + e.dx) * c;
            s.q += (a.dq + (b.dq + d.dq) * 2.0 + e.dq) * c;
            s.v += (a.dv + (b.dv + d.dv) * 2.0 + e.dv) * c;
            s.w += (a.dw + (b.dw + d.dw) * 2.0 + e.dw) * c;
            s.q = s.q.normalize();
        }
        let mut w = Integrands::default();
        w.add_scaled(c, &e1);
        w.add_scaled(2.0 * c, &e2);
        w.add_scaled(2.0 * c, &e3);
        w.add_scaled(c, &e4);
        w
    }
}

/// An upper estimate of the largest eigenvalue magnitude (1/s) of the joint
/// couplings: for each body, the sum over its joints of stiffness times the
/// compliance of each side bounds the squared natural frequency, and the
/// same sum with the dampers bounds the damping rate (a Gershgorin bound on
/// the dry stiffness- and damping-to-mass ratios); the larger of the two,
/// over all bodies.  The compliances: `1/m + a^2 / min(I_y, I_z)` for the
/// translation (the attachment lies on the body's `x` axis at `a`, so its
/// force turns the body about `y` and `z`), `1 / min(I_x, I_y)` for the
/// off-axis couple (normal to the hinge axis `z`), `1 / I_z` for the hinge.
/// Added mass only lowers them.
pub fn highest_frequency(model: &Model3d) -> f64 {
    let n = model.bodies.len();
    let mut load = vec![0.0_f64; n];
    let mut rate = vec![0.0_f64; n];
    // (translation, off-axis, hinge) compliances of one side
    let comp = |b: usize, a: &nalgebra::Vector3<f64>| {
        let i = &model.bodies[b].inertia;
        (
            1.0 / model.bodies[b].mass + a.norm_squared() / i.y.min(i.z),
            1.0 / i.x.min(i.y),
            1.0 / i.z,
        )
    };
    for j in &model.joints {
        let cp = &j.coupling;
        let (tc, oc, hc) = comp(j.child, &j.child_offset);
        let (tp, op, hp) = match j.parent {
            Parent::Pelvis { .. } => (0.0, 0.0, 0.0),
            Parent::Segment(p) => comp(p, &j.parent_offset),
        };
        // a multi-axis joint's extra springs act off the hinge axis
        let extra: f64 = j.extra_springs.iter().map(|s| s.0).sum();
        let w2 = cp.translation_stiffness * (tc + tp)
            + (cp.off_axis_stiffness + extra) * (oc + op)
            + cp.hinge_stiffness * (hc + hp);
        let extra_damping: f64 = j.extra_springs.iter().map(|s| s.1).sum();
        let c = cp.translation_damping * (tc + tp)
            + (cp.off_axis_damping + extra_damping) * (oc + op)
            + cp.hinge_damping * (hc + hp);
        load[j.child] += w2;
        rate[j.child] += c;
        if let Parent::Segment(p) = j.parent {
            load[p] += w2;
            rate[p] += c;
        }
    }
    let w = load.iter().fold(0.0_f64, |m, v| m.max(*v)).sqrt();
    rate.iter().fold(w, |m, v| m.max(*v))
}

/// Largest RK4 step that keeps the stiffest coupling mode inside RK4's
/// stability region with a margin: `2.5 / lambda_max` with
/// [`highest_frequency`] (the region reaches `2.83` on the imaginary and
/// `2.79` on the real axis).
pub fn stable_step(model: &Model3d) -> f64 {
    2.5 / highest_frequency(model)
}

/// A sampled 3D trajectory.
#[derive(Debug, Clone)]
pub struct Trajectory3d {
    /// Sample times.
    pub t: Vec<f64>,
    /// Body states at each sample.
    pub states: Vec<Vec<BodyState>>,
    /// RK4 steps taken.
    pub steps: u64,
    /// Integrals from the start to each sample of the drag force (x, y, z,
    /// world, N s), of the active torques' power (J) and of the moving
    /// pelvis's power (J).
    pub integrals: Vec<Integrands>,
}

impl Trajectory3d {
    /// Means of the [`Trajectory3d::integrals`] between two sample times
    /// (`None` if either is not a sample or `t1 <= t0`).
    pub fn window_means(&self, t0: f64, t1: f64) -> Option<Integrands> {
        if t1 <= t0 {
            return None;
        }
        let find = |t: f64| self.t.iter().position(|&s| (s - t).abs() <= 1e-9);
        let (a, b) = (find(t0)?, find(t1)?);
        let span = self.t[b] - self.t[a];
        let mut m = Integrands::default();
        m.add_scaled(1.0 / span, &self.integrals[b]);
        m.add_scaled(-1.0 / span, &self.integrals[a]);
        Some(m)
    }
}

/// Integrate from `x0` at `t_out[0]` through the sorted output times with
/// RK4 steps of at most `h` (each output interval is cut into equal steps).
/// Stops with the samples so far if the state becomes non-finite.
pub fn simulate<F: FnMut(f64, &mut [f64])>(
    model: &Model3d,
    mut torque: F,
    x0: Vec<BodyState>,
    t_out: &[f64],
    h: f64,
) -> Trajectory3d {
    let mut rk = Rk4Group::new(model);
    let mut x = x0;
    let mut tr = Trajectory3d {
        t: Vec::with_capacity(t_out.len()),
        states: Vec::with_capacity(t_out.len()),
        steps: 0,
        integrals: Vec::with_capacity(t_out.len()),
    };
    let mut acc = Integrands::default();
    let Some(&t0) = t_out.first() else {
        return tr;
    };
    let mut t = t0;
    for &to in t_out {
        let span = to - t;
        if span > 0.0 {
            let n = (span / h - 1e-9).ceil().max(1.0) as u64;
            let hs = span / n as f64;
            for k in 0..n {
                let d = rk.step(model, &mut torque, t + k as f64 * hs, &mut x, hs);
                acc.add_scaled(1.0, &d);
            }
            tr.steps += n;
            t = to;
        }
        if !x.iter().all(|s| {
            s.x.iter()
                .chain(s.v.iter())
                .chain(s.w.iter())
                .all(|v| v.is_finite())
        }) {
            break;
        }
        tr.t.push(to);
        tr.states.push(x.clone());
        tr.integrals.push(acc);
    }
    tr
}
