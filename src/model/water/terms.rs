//! The water's terms in the equations of motion, generic over the scalar so
//! that dual numbers give their exact derivatives.
//!
//! Notation for link `i` (length `l`, added mass `m_a`, drag `k_d`):
//! `c_ij = cos(phi_i - phi_j)`, `s_ij = sin(phi_i - phi_j)`,
//! `u = sum_{j<i} l_j c_ij w_j` and `w_t = sum_{j<i} l_j s_ij w_j` (normal and
//! tangential velocity of the proximal joint), `v_n(s) = u + s w_i`.
//!
//! **Added mass.** `dv_n/dphi'_k = l_k c_ik` (`k < i`), `s` (`k = i`), so
//! Lagrange's `d/dt dT_a/dphi'_k - dT_a/dphi_k` is
//!
//! ```text
//! k < i:  m_a l_k [ c_ik int v_n' ds - s_ik w_i int v_n ds ]
//! k = i:  m_a     [ int s v_n' ds + w_t int v_n ds ]
//! ```
//!
//! with `int v_n = l u + l^2/2 w_i`, `int v_n' = l u' + l^2/2 w_i'`,
//! `int s v_n' = l^2/2 u' + l^3/3 w_i'` and
//! `u' = sum_{j<i} l_j [c_ij w_j' - s_ij (w_i - w_j) w_j]`. The accelerations'
//! part is `M_a = m_a [l a a^T + l^2/2 (a e_i^T + e_i a^T) + l^3/3 e_i e_i^T]`,
//! `a_j = l_j c_ij` (`j < i`); the rest is the velocity (Coriolis and Munk)
//! term. The `- s_ik w_i int v_n` and `w_t int v_n` parts are the Munk couple.
//!
//! **Drag.** `dr/dphi_j . n_i = l_j c_ij` (`j < i`), `s` (`j = i`), so
//! `Q_j = -k_d l_j c_ij I0` (`j < i`), `Q_i = -k_d I1` with the strip
//! integrals `I0, I1` of [`super::strip`]; the force on the leg is
//! `-k_d I0 n_i`, `n_i = (-sin phi_i, cos phi_i)`.
//!
//! **Oncoming flow** (the swimmer at `U`, [`super::WaterSettings::swimming_speed`]):
//! every velocity above is relative to the water, so `u` gains
//! `-U sin phi_i`, `w_t` gains `U cos phi_i` and `u'` gains
//! `-U cos phi_i w_i` ([`Stream`]); the formulas are otherwise unchanged
//! (the `w_t` term is `-dT_a/dphi_i`, and `dv_n/dphi_i` gains `-U cos phi_i`).

use super::strip::drag_moments;
use super::Water;
use num_dual::DualNum;

/// Angle-difference table `c[i][j] = cos(phi_i - phi_j)`, `s[i][j] = sin(phi_i - phi_j)`.
#[derive(Debug, Clone, Copy)]
pub struct Trig<T, const N: usize> {
    /// `cos(phi_i - phi_j)`.
    pub c: [[T; N]; N],
    /// `sin(phi_i - phi_j)`.
    pub s: [[T; N]; N],
    /// `sin(phi_i)`.
    pub sin: [T; N],
    /// `cos(phi_i)`.
    pub cos: [T; N],
}

impl<T: DualNum<f64> + Copy, const N: usize> Trig<T, N> {
    /// The table at `phi`. Only the strict lower triangle is computed (the
    /// difference formulas from the angles' sines and cosines; the water
    /// terms read no other entry); the rest follows from `cos` even and
    /// `sin` odd
    /// (`c[j][i] = c[i][j]`, `s[j][i] = -s[i][j]`, `c[i][i] = 1`,
    /// `s[i][i] = 0`). Half the products: this table is rebuilt for every
    /// dual-number pass of the exact Hessian.
    pub fn new(phi: &[T; N]) -> Self {
        let sc: [(T, T); N] = std::array::from_fn(|i| phi[i].sin_cos());
        let sin: [T; N] = std::array::from_fn(|i| sc[i].0);
        let cos: [T; N] = std::array::from_fn(|i| sc[i].1);
        let mut c = [[T::one(); N]; N];
        let mut s = [[T::zero(); N]; N];
        for i in 0..N {
            for j in 0..i {
                c[i][j] = cos[i] * cos[j] + sin[i] * sin[j];
                s[i][j] = sin[i] * cos[j] - cos[i] * sin[j];
                c[j][i] = c[i][j];
                s[j][i] = -s[i][j];
            }
        }
        Self { c, s, sin, cos }
    }
}

/// The oncoming water's velocity relative to link `i`'s strips (`U e_x`,
/// the swimmer moving at `U`): its normal and tangential components and
/// the normal one's rate. `None` in still water, so that still-water
/// results stay bit for bit those of Model W.
#[derive(Debug, Clone, Copy)]
pub struct Stream<T> {
    /// `U e_x . n_i = -U sin phi_i`.
    pub normal: T,
    /// `U e_x . t_i = U cos phi_i`.
    pub tangential: T,
    /// `d/dt (U e_x . n_i) = -U cos phi_i phi_i'`.
    pub normal_rate: T,
}

impl<T: DualNum<f64> + Copy> Stream<T> {
    /// The stream on link `i`, or `None` when the swimmer is still.
    pub fn on<const N: usize>(
        water: &Water<N>,
        trig: &Trig<T, N>,
        dphi: &[T; N],
        i: usize,
    ) -> Option<Self> {
        let speed = water.settings.swimming_speed;
        (speed != 0.0).then(|| Self {
            normal: trig.sin[i] * -speed,
            tangential: trig.cos[i] * speed,
            normal_rate: trig.cos[i] * dphi[i] * -speed,
        })
    }
}

/// The added-mass matrix `M_a(phi)`.
pub fn added_mass_matrix<T: DualNum<f64> + Copy, const N: usize>(
    water: &Water<N>,
    lengths: &[f64; N],
    trig: &Trig<T, N>,
) -> [[T; N]; N] {
    let zero = T::from(0.0);
    let mut m = [[zero; N]; N];
    for i in 0..N {
        let (ma, l) = (water.added_mass[i], lengths[i]);
        if ma == 0.0 {
            continue;
        }
        let a: [T; N] = std::array::from_fn(|j| {
            if j < i {
                trig.c[i][j] * lengths[j]
            } else {
                zero
            }
        });
        for j in 0..i {
            for k in 0..i {
                m[j][k] += a[j] * a[k] * (ma * l);
            }
            let v = a[j] * (ma * l * l / 2.0);
            m[j][i] += v;
            m[i][j] += v;
        }
        m[i][i] += T::from(ma * l * l * l / 3.0);
    }
    m
}

/// The added mass's velocity terms (Coriolis and the Munk couple): the part of
/// `d/dt dT_a/dphi' - dT_a/dphi` without accelerations.
pub fn added_mass_bias<T: DualNum<f64> + Copy, const N: usize>(
    water: &Water<N>,
    lengths: &[f64; N],
    trig: &Trig<T, N>,
    dphi: &[T; N],
) -> [T; N] {
    let zero = T::from(0.0);
    let mut e = [zero; N];
    for i in 0..N {
        let (ma, l) = (water.added_mass[i], lengths[i]);
        if ma == 0.0 {
            continue;
        }
        let (mut u, mut wt, mut ud) = (zero, zero, zero);
        for j in 0..i {
            u += trig.c[i][j] * dphi[j] * lengths[j];
            wt += trig.s[i][j] * dphi[j] * lengths[j];
            ud -= trig.s[i][j] * (dphi[i] - dphi[j]) * dphi[j] * lengths[j];
        }
        if let Some(st) = Stream::on(water, trig, dphi, i) {
            u += st.normal;
            wt += st.tangential;
            ud += st.normal_rate;
        }
        let s0 = u * l + dphi[i] * (l * l / 2.0);
        for k in 0..i {
            e[k] += (trig.c[i][k] * ud * l - trig.s[i][k] * dphi[i] * s0) * (ma * lengths[k]);
        }
        e[i] += (ud * (l * l / 2.0) + wt * s0) * ma;
    }
    e
}

/// Drag: generalised forces `Q` on the absolute angles and the total force
/// `(F_x, F_y)` on the leg (`F_x` along the swimming direction is the thrust).
pub fn drag_forces<T: DualNum<f64> + Copy, const N: usize>(
    water: &Water<N>,
    lengths: &[f64; N],
    trig: &Trig<T, N>,
    dphi: &[T; N],
) -> ([T; N], [T; 2]) {
    let zero = T::from(0.0);
    let mut q = [zero; N];
    let mut f = [zero; 2];
    for i in 0..N {
        let (kd, l) = (water.drag[i], lengths[i]);
        if kd == 0.0 {
            continue;
        }
        let mut u = zero;
        for j in 0..i {
            u += trig.c[i][j] * dphi[j] * lengths[j];
        }
        if let Some(st) = Stream::on(water, trig, dphi, i) {
            u += st.normal;
        }
        let (i0, i1) = drag_moments(u, u + dphi[i] * l, l);
        for j in 0..i {
            q[j] -= trig.c[i][j] * i0 * (kd * lengths[j]);
        }
        q[i] -= i1 * kd;
        f[0] += trig.sin[i] * i0 * kd;
        f[1] -= trig.cos[i] * i0 * kd;
    }
    (q, f)
}

/// Normal velocities at both ends of every link, `(v_n(0), v_n(l))`.
pub fn end_normal_velocities<const N: usize>(
    lengths: &[f64; N],
    trig: &Trig<f64, N>,
    dphi: &[f64; N],
) -> [(f64, f64); N] {
    std::array::from_fn(|i| {
        let u: f64 = (0..i).map(|j| trig.c[i][j] * dphi[j] * lengths[j]).sum();
        (u, u + dphi[i] * lengths[i])
    })
}

/// The water's part of the inverse-dynamics residual,
/// `M_a(phi) a + bias_a(phi, phi') - Q_drag(phi, phi')` (buoyancy is in
/// the chain's gravity terms), generic for automatic differentiation.
pub fn water_residual<T: DualNum<f64> + Copy, const N: usize>(
    water: &Water<N>,
    lengths: &[f64; N],
    phi: &[T; N],
    dphi: &[T; N],
    acc: &[T; N],
) -> [T; N] {
    water_residual_and_force(water, lengths, phi, dphi, acc).0
}

/// [`water_residual`] and the drag force on the leg `(F_x, F_y)`
/// ([`drag_force`]) from one evaluation of the drag (zero without drag),
/// generic for automatic differentiation.
pub fn water_residual_and_force<T: DualNum<f64> + Copy, const N: usize>(
    water: &Water<N>,
    lengths: &[f64; N],
    phi: &[T; N],
    dphi: &[T; N],
    acc: &[T; N],
) -> ([T; N], [T; 2]) {
    let trig = Trig::new(phi);
    let mut r = [T::from(0.0); N];
    let mut force = [T::from(0.0); 2];
    if water.has_added_mass() {
        let m = added_mass_matrix(water, lengths, &trig);
        let b = added_mass_bias(water, lengths, &trig, dphi);
        for i in 0..N {
            r[i] = b[i];
            for j in 0..N {
                r[i] += m[i][j] * acc[j];
            }
        }
    }
    if water.has_drag() {
        let (q, f) = drag_forces(water, lengths, &trig, dphi);
        for i in 0..N {
            r[i] -= q[i];
        }
        force = f;
    }
    (r, force)
}

/// The drag force on the leg `(F_x, F_y)` at `(phi, phi')`, generic.
pub fn drag_force<T: DualNum<f64> + Copy, const N: usize>(
    water: &Water<N>,
    lengths: &[f64; N],
    phi: &[T; N],
    dphi: &[T; N],
) -> [T; 2] {
    drag_forces(water, lengths, &Trig::new(phi), dphi).1
}
