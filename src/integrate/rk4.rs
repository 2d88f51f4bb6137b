//! The classical fixed-step fourth-order Runge-Kutta method (the paper's).

use super::Ode;
use nalgebra::SVector;

/// One classical RK4 step of size `h` from `(t, x)`.
#[inline]
pub fn rk4_step<const D: usize, F: Ode<D> + ?Sized>(
    f: &F,
    t: f64,
    x: &SVector<f64, D>,
    h: f64,
) -> SVector<f64, D> {
    let k1 = f.rhs(t, x);
    let k2 = f.rhs(t + 0.5 * h, &(x + k1 * (0.5 * h)));
    let k3 = f.rhs(t + 0.5 * h, &(x + k2 * (0.5 * h)));
    let k4 = f.rhs(t + h, &(x + k3 * h));
    x + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0)
}

/// Integrate from `t0` with fixed steps of (at most) `h`, landing exactly on
/// every output time in `t_out` (sorted, `>= t0`). Returns the states there.
pub fn rk4_solve<const D: usize, F: Ode<D> + ?Sized>(
    f: &F,
    t0: f64,
    x0: SVector<f64, D>,
    h: f64,
    t_out: &[f64],
) -> Vec<SVector<f64, D>> {
    let mut out = Vec::with_capacity(t_out.len());
    let (mut t, mut x) = (t0, x0);
    let mut n_steps_done: u64 = 0;
    for &to in t_out {
        // steps on the global grid t0 + k h; a final partial step lands on `to`
        loop {
            let t_next = t0 + (n_steps_done + 1) as f64 * h;
            if t_next <= to + 1e-12 * h.max(to.abs()) {
                x = rk4_step(f, t, &x, t_next - t);
                t = t_next;
                n_steps_done += 1;
            } else {
                break;
            }
        }
        if to - t > 1e-14 * (1.0 + to.abs()) {
            // partial step to the output time, not advancing the grid state
            out.push(rk4_step(f, t, &x, to - t));
        } else {
            out.push(x);
        }
    }
    out
}
