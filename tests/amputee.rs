//! Legs of one to four segments (residual limbs, prostheses) checked against
//! independent truths: Lagrange's equations derived by automatic
//! differentiation of the Lagrangian (num-dual hyper-duals) written from the
//! segments' centre-of-mass positions and the strips' normal velocities; a
//! locked massless distal segment changing nothing; the water's closed forms
//! on a shortened segment against quadrature.

#![allow(clippy::needless_range_loop)] // index math mirrors the equations

mod common;

use common::uniform;

use nalgebra::SVector;
use num_dual::{DualNum, HyperDual64};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use swimleg::model::water::{Water, WaterSettings};
use swimleg::model::{JointStops, PassiveJoints, PlanarChain, Segment, TorqueConvention};
use swimleg::simulate::{simulate, Method};
use swimleg::torque::{CosineTorque, TorqueLaw};

fn random_segments<const N: usize>(rng: &mut ChaCha8Rng) -> [Segment; N] {
    std::array::from_fn(|_| {
        let length = uniform(rng, 0.1, 0.5);
        let mass = uniform(rng, 0.3, 9.0);
        Segment {
            length,
            mass,
            com: uniform(rng, 0.3, 0.6) * length,
            inertia: mass * (uniform(rng, 0.2, 0.35) * length).powi(2),
        }
    })
}

fn random_vec<const N: usize>(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> SVector<f64, N> {
    SVector::from_fn(|_, _| uniform(rng, lo, hi))
}

/// What the independent Lagrangian contains besides the rigid segments.
struct Extras<'a, const N: usize> {
    /// Joint springs and dampers, with the pelvis angle.
    joints: Option<(&'a PassiveJoints<N>, f64)>,
    /// Added mass per unit length and buoyant mass per segment.
    water: Option<&'a Water<N>>,
}

/// `L = T + T_a - V` at `z = (phi, phi')` (length `2 N`), written from the
/// geometry: `T = sum 1/2 m |v_com|^2 + 1/2 I phi'^2`, `V = sum (m - rho V) g
/// y_com + springs`, and the added mass `T_a = sum int_0^l 1/2 m_a v_n(s)^2 ds`
/// with `v_n(s) = v_joint . n_i + s phi_i'` integrated exactly
/// (`int (u + s w)^2 = l u^2 + l^2 u w + l^3 w^2 / 3`).
fn lagrangian<D: DualNum<f64> + Copy, const N: usize>(
    segs: &[Segment; N],
    g: f64,
    extras: &Extras<N>,
    z: &[D],
) -> D {
    let zero = D::from(0.0);
    let (mut py, mut vx, mut vy) = (zero, zero, zero);
    let (mut t, mut v) = (zero, zero);
    for i in 0..N {
        let s = segs[i];
        let (sn, cs) = z[i].sin_cos();
        let w = z[N + i];
        let vxc = vx - sn * w * s.com;
        let vyc = vy + cs * w * s.com;
        t += (vxc * vxc + vyc * vyc) * (0.5 * s.mass) + w * w * (0.5 * s.inertia);
        let buoyant = extras.water.map_or(0.0, |wt| wt.buoyant_mass[i]);
        v += (py + sn * s.com) * ((s.mass - buoyant) * g);
        if let Some(wt) = extras.water {
            // normal n_i = (-sin, cos): proximal joint's normal velocity
            let u = -vx * sn + vy * cs;
            let l = s.length;
            t += (u * u * l + u * w * (l * l) + w * w * (l * l * l / 3.0))
                * (0.5 * wt.added_mass[i]);
        }
        py += sn * s.length;
        vx -= sn * w * s.length;
        vy += cs * w * s.length;
    }
    if let Some((j, pelvis)) = extras.joints {
        for i in 0..N {
            let q = if i == 0 {
                z[0] - pelvis
            } else {
                z[i] - z[i - 1]
            };
            let e = q - j.rest[i];
            v += e * e * (0.5 * j.stiffness[i]);
        }
    }
    t - v
}

/// Gradient of the Rayleigh dissipation `1/2 sum c_j q_j'^2` in `phi'`.
fn rayleigh_gradient<const N: usize>(
    j: &PassiveJoints<N>,
    dphi: &SVector<f64, N>,
) -> SVector<f64, N> {
    let dq = PlanarChain::<N>::relative_rates(dphi);
    let tau = j.damping.component_mul(&dq);
    // d/dphi'_k of 1/2 sum c_j (phi'_j - phi'_{j-1})^2 = tau_k - tau_{k+1}
    SVector::from_fn(|k, _| tau[k] - if k + 1 < N { tau[k + 1] } else { 0.0 })
}

/// `d/dt dL/dphi' - dL/dphi` at `(phi, phi', phi'')` by hyper-dual numbers.
fn lagrange_residual<const N: usize>(
    segs: &[Segment; N],
    g: f64,
    extras: &Extras<N>,
    phi: &SVector<f64, N>,
    dphi: &SVector<f64, N>,
    acc: &SVector<f64, N>,
) -> SVector<f64, N> {
    let z: Vec<f64> = phi.iter().chain(dphi.iter()).copied().collect();
    let n2 = 2 * N;
    let mut grad = vec![0.0; n2];
    let mut hess = vec![vec![0.0; n2]; n2];
    for a in 0..n2 {
        for b in 0..n2 {
            let x: Vec<HyperDual64> = (0..n2)
                .map(|i| {
                    let e1 = if i == a { 1.0 } else { 0.0 };
                    let e2 = if i == b { 1.0 } else { 0.0 };
                    HyperDual64::new(z[i], e1, e2, 0.0)
                })
                .collect();
            let r = lagrangian(segs, g, extras, &x);
            grad[a] = r.eps1;
            hess[a][b] = r.eps1eps2;
        }
    }
    SVector::from_fn(|i, _| {
        let mut r = -grad[i];
        for j in 0..N {
            r += hess[N + i][N + j] * acc[j] + hess[N + i][j] * dphi[j];
        }
        r
    })
}

fn check_against_lagrange<const N: usize>(seed: u64) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut worst = 0.0_f64;
    for case in 0..40 {
        let segs: [Segment; N] = random_segments(&mut rng);
        let joints = PassiveJoints {
            stiffness: random_vec(&mut rng, 0.0, 30.0),
            damping: random_vec(&mut rng, 0.0, 2.0),
            rest: random_vec(&mut rng, -0.3, 0.3),
        };
        let pelvis = uniform(&mut rng, -3.0, 3.0);
        let in_water = case % 2 == 1;
        let density = random_vec::<N>(&mut rng, 900.0, 1100.0);
        let settings = WaterSettings {
            drag: false,
            ..WaterSettings::default()
        };
        let water = Water::cylinders(&segs, &density, settings);
        let mut chain = PlanarChain::new(segs, 9.81, pelvis).with_joints(joints);
        if in_water {
            chain = chain.with_water(water);
        }
        let extras = Extras {
            joints: Some((&joints, pelvis)),
            water: in_water.then_some(&water),
        };
        let phi = random_vec::<N>(&mut rng, -PI, PI);
        let dphi = random_vec::<N>(&mut rng, -8.0, 8.0);
        let acc = random_vec::<N>(&mut rng, -50.0, 50.0);
        let tau = random_vec::<N>(&mut rng, -40.0, 40.0);
        let q = PlanarChain::<N>::generalized_force(&tau, TorqueConvention::Joint);
        let got = chain.residual(&phi, &dphi, &acc, &q);
        let want = lagrange_residual(&segs, 9.81, &extras, &phi, &dphi, &acc)
            + rayleigh_gradient(&joints, &dphi)
            - q;
        let scale = 1.0 + want.amax().max(q.amax());
        worst = worst.max((got - want).amax() / scale);
    }
    worst
}

const PI: f64 = std::f64::consts::PI;

/// Two- and three-segment legs, dry and in water (added mass, buoyancy),
/// with joint springs and dampers: the chain's residual equals Lagrange's
/// equations of an independently written Lagrangian to 1e-12.
#[test]
fn two_and_three_segment_chains_match_euler_lagrange() {
    let e1 = check_against_lagrange::<1>(1);
    let e2 = check_against_lagrange::<2>(2);
    let e3 = check_against_lagrange::<3>(3);
    assert!(e1 < 1e-12, "1 segment: {e1:e}");
    assert!(e2 < 1e-12, "2 segments: {e2:e}");
    assert!(e3 < 1e-12, "3 segments: {e3:e}");
}

/// Thigh, shank and foot of Model W in water with its passive joints.
fn model_w_three() -> ([Segment; 3], Water<3>, PassiveJoints<3>) {
    let table = [
        (0.42, 10.6, 0.41, 0.33),
        (0.43, 3.25, 0.44, 0.25),
        (0.15, 1.03, 0.44, 0.26),
    ];
    let segs = table.map(|(l, m, c, k): (f64, f64, f64, f64)| Segment {
        length: l,
        mass: m,
        com: c * l,
        inertia: m * (k * l) * (k * l),
    });
    let water = Water::cylinders(
        &segs,
        &[1050.0, 1090.0, 1100.0].into(),
        WaterSettings::default(),
    );
    let joints = PassiveJoints {
        stiffness: [30.0, 20.0, 10.0].into(),
        damping: [1.0, 0.5, 0.2].into(),
        rest: SVector::zeros(),
    };
    (segs, water, joints)
}

/// A four-segment leg whose toes are massless, dry of water terms and
/// locked (with a spring and a damper that the lock must cancel) moves
/// exactly like the three-segment leg, under the same torques, to 1e-9.
#[test]
fn locked_massless_distal_segment_is_the_three_segment_leg() {
    let (s3, w3, j3) = model_w_three();
    let toes = Segment {
        length: 0.06,
        mass: 0.0,
        com: 0.03,
        inertia: 0.0,
    };
    let s4 = [s3[0], s3[1], s3[2], toes];
    let pad = |v: SVector<f64, 3>, x: f64| SVector::<f64, 4>::from([v[0], v[1], v[2], x]);
    let w4 = Water::from_geometry(
        pad(w3.volume, 0.0),
        pad(w3.radius, 0.0),
        WaterSettings::default(),
    );
    let j4 = PassiveJoints {
        stiffness: pad(j3.stiffness, 5.0),
        damping: pad(j3.damping, 0.3),
        rest: [0.0, 0.0, 0.0, 0.2].into(),
    };
    let three = PlanarChain::new(s3, 9.81, PI)
        .with_joints(j3)
        .with_water(w3);
    let four = PlanarChain::new(s4, 9.81, PI)
        .with_joints(j4)
        .with_water(w4)
        .with_locked([false, false, false, true]);
    let omega = 2.0 * PI * 1.6;
    let law3 = TorqueLaw::Cosine(CosineTorque {
        amplitude: [30.0, 12.0, 3.0].into(),
        omega: SVector::repeat(omega),
        delay: [0.0, 0.05, 0.1].into(),
        offset: SVector::zeros(),
    });
    let law4 = TorqueLaw::Cosine(CosineTorque {
        amplitude: [30.0, 12.0, 3.0, 7.0].into(),
        omega: SVector::repeat(omega),
        delay: [0.0, 0.05, 0.1, 0.2].into(),
        offset: SVector::zeros(),
    });
    let phi3 = SVector::<f64, 3>::from([PI + 0.2, PI - 0.1, PI + 0.3]);
    let dphi3 = SVector::<f64, 3>::from([0.5, -1.0, 2.0]);
    let t: Vec<f64> = (0..=200).map(|k| k as f64 * 0.01).collect();
    let m = Method::Rk4 { step: 5e-4 };
    let conv = TorqueConvention::Joint;
    let tr3 = simulate::<3, 6>(&three, &law3, conv, 0.0, phi3, dphi3, &t, m).unwrap();
    let (phi4, dphi4) = (pad(phi3, phi3[2]), pad(dphi3, dphi3[2]));
    let tr4 = simulate::<4, 8>(&four, &law4, conv, 0.0, phi4, dphi4, &t, m).unwrap();
    let mut worst = 0.0_f64;
    for k in 0..t.len() {
        for i in 0..3 {
            worst = worst.max((tr4.phi[k][i] - tr3.phi[k][i]).abs());
            worst = worst.max((tr4.dphi[k][i] - tr3.dphi[k][i]).abs());
        }
        // the lock holds: the toes stay in line with the foot
        worst = worst.max((tr4.phi[k][3] - tr4.phi[k][2]).abs());
    }
    let swing = tr3
        .phi
        .iter()
        .map(|p| (p[1] - PI).abs())
        .fold(0.0, f64::max);
    assert!(swing > 0.2, "the knee barely moved ({swing} rad): no test");
    assert!(worst < 1e-9, "4-segment locked vs 3-segment: {worst:e}");
}

/// Gauss-Legendre on `[a, b]` with 5 nodes (exact for degree 9).
fn gauss5(f: &dyn Fn(f64) -> f64, a: f64, b: f64) -> f64 {
    const X: [f64; 5] = [
        0.0,
        -0.538_469_310_105_683,
        0.538_469_310_105_683,
        -0.906_179_845_938_664,
        0.906_179_845_938_664,
    ];
    const W: [f64; 5] = [
        0.568_888_888_888_889,
        0.478_628_670_499_366,
        0.478_628_670_499_366,
        0.236_926_885_056_189,
        0.236_926_885_056_189,
    ];
    let (m, h) = (0.5 * (a + b), 0.5 * (b - a));
    (0..5).map(|k| W[k] * f(m + h * X[k])).sum::<f64>() * h
}

/// `int_0^l f(s) ds` of a piecewise polynomial with a kink where `v`
/// changes sign: split there, then Gauss-Legendre on each piece, each on
/// 64 panels.
fn strip_quadrature(f: &dyn Fn(f64) -> f64, v0: f64, v1: f64, l: f64) -> f64 {
    let mut cuts = vec![0.0, l];
    if v0 * v1 < 0.0 {
        cuts.insert(1, l * v0 / (v0 - v1));
    }
    let mut sum = 0.0;
    for w in cuts.windows(2) {
        let h = (w[1] - w[0]) / 64.0;
        for k in 0..64 {
            sum += gauss5(f, w[0] + k as f64 * h, w[0] + (k + 1) as f64 * h);
        }
    }
    sum
}

/// A thigh and a residual shank of 35 % of its intact length in water: the
/// added-mass kinetic energy `1/2 phi'^T M_a phi'`, the drag's generalised
/// forces and its thrust equal strip quadratures of the local normal
/// velocity, with sign changes of `v_n` inside the residual segment.
#[test]
fn shortened_segment_water_terms_equal_quadrature() {
    let (s3, _, _) = model_w_three();
    let mut residual = s3[1];
    residual.length *= 0.35;
    residual.mass *= 0.35;
    residual.com = 0.5 * residual.length;
    residual.inertia = residual.mass * residual.length.powi(2) / 12.0;
    let segs = [s3[0], residual];
    let water = Water::cylinders(&segs, &[1050.0, 1090.0].into(), WaterSettings::default());
    let chain = PlanarChain::new(segs, 9.81, PI).with_water(water);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut sign_changes = 0;
    for _ in 0..500 {
        let phi = random_vec::<2>(&mut rng, -PI, PI);
        let dphi = random_vec::<2>(&mut rng, -10.0, 10.0);
        // strip geometry: joint positions and velocities, normal velocity
        let (mut jx, mut jy, mut vx, mut vy) = (0.0, 0.0, 0.0, 0.0);
        let (mut ta, mut q, mut f) = (0.0, [0.0; 2], [0.0; 2]);
        for i in 0..2 {
            let (sn, cs) = phi[i].sin_cos();
            let l = segs[i].length;
            let u = -vx * sn + vy * cs;
            let vn = |s: f64| u + s * dphi[i];
            let (ma, kd) = (water.added_mass[i], water.drag[i]);
            if vn(0.0) * vn(l) < 0.0 && i == 1 {
                sign_changes += 1;
            }
            ta += strip_quadrature(&|s| 0.5 * ma * vn(s).powi(2), vn(0.0), vn(l), l);
            // normal force per length -kd |vn| vn along n = (-sin, cos)
            let fn_ = |s: f64| -kd * vn(s).abs() * vn(s);
            f[0] += strip_quadrature(&|s| -sn * fn_(s), vn(0.0), vn(l), l);
            f[1] += strip_quadrature(&|s| cs * fn_(s), vn(0.0), vn(l), l);
            // d r(s)/d phi_j . n_i: l_j cos(phi_i - phi_j) (j < i), s (j = i)
            for j in 0..=i {
                let arm = |s: f64| {
                    if j < i {
                        segs[j].length * (phi[i] - phi[j]).cos()
                    } else {
                        s
                    }
                };
                q[j] += strip_quadrature(&|s| fn_(s) * arm(s), vn(0.0), vn(l), l);
            }
            jx += l * cs;
            jy += l * sn;
            vx -= l * sn * dphi[i];
            vy += l * cs * dphi[i];
        }
        let _ = (jx, jy);
        let m_a = chain.mass_matrix(&phi) - PlanarChain::new(segs, 9.81, PI).mass_matrix(&phi);
        let got_ta = 0.5 * dphi.dot(&(m_a * dphi));
        let (got_q, got_f) = chain.drag(&phi, &dphi);
        let scale = 1.0 + ta.abs();
        assert!((got_ta - ta).abs() < 1e-12 * scale, "T_a {got_ta} vs {ta}");
        let fscale = 1.0 + f[0].abs().max(f[1].abs()).max(q[0].abs());
        for k in 0..2 {
            assert!(
                (got_f[k] - f[k]).abs() < 1e-12 * fscale,
                "F[{k}] {got_f:?} vs {f:?}"
            );
            assert!(
                (got_q[k] - q[k]).abs() < 1e-12 * fscale,
                "Q[{k}] {got_q:?} vs {q:?}"
            );
        }
    }
    assert!(sign_changes > 50, "too few sign changes: {sign_changes}");
}

/// An end stop: no torque inside, the spring's torque beyond, and its
/// energy the integral of minus the torque.
#[test]
fn joint_stops_push_back_beyond_the_stop_only() {
    let stops = JointStops::<2> {
        lower: [f64::NEG_INFINITY, -0.1].into(),
        upper: [f64::INFINITY, 1.2].into(),
        stiffness: [0.0, 200.0].into(),
    };
    let (tau, _) = stops.torque_and_slope(&[0.3, 0.5].into());
    assert_eq!(tau, SVector::<f64, 2>::zeros());
    let (tau, slope) = stops.torque_and_slope(&[0.3, 1.3].into());
    assert!((tau[1] + 200.0 * 0.1).abs() < 1e-12 && slope[1] == -200.0);
    let (tau, _) = stops.torque_and_slope(&[0.3, -0.3].into());
    assert!((tau[1] - 200.0 * 0.2).abs() < 1e-12);
    // energy: int_{1.2}^{1.5} 200 (q - 1.2) dq = 100 * 0.09
    assert!((stops.energy(&[0.0, 1.5].into()) - 9.0).abs() < 1e-12);
}

// ---------------------------------------------------------------------------
// Amputee presets.
// ---------------------------------------------------------------------------

use swimleg::model::amputee::{
    frustum_taper, intact_frustum, residual_segment, Frustum, JointBehaviour, Leg, LegError, Level,
    ProstheticSegment, ResidualLimb, Stops,
};
use swimleg::model::presets::{deleva_fractions, Sex, DELEVA_TABLE};

/// Mass, CoM and transverse inertia of a frustum by slicing it into
/// 20000 discs (midpoint rule), independent of the closed quadrature.
fn sliced(f: &Frustum) -> (f64, f64, f64) {
    let n = 20000;
    let h = f.length / n as f64;
    let discs: Vec<(f64, f64, f64)> = (0..n)
        .map(|k| {
            let s = (k as f64 + 0.5) * h;
            let r = f.r0 + (f.r1 - f.r0) * s / f.length;
            (s, r, f.density * PI * r * r * h)
        })
        .collect();
    let m: f64 = discs.iter().map(|d| d.2).sum();
    let c = discs.iter().map(|d| d.0 * d.2).sum::<f64>() / m;
    let i = discs
        .iter()
        .map(|&(s, r, dm)| dm * (r * r / 4.0 + (s - c) * (s - c)))
        .sum();
    (m, c, i)
}

/// The frustum's taper puts its centroid at de Leva's CoM, its integrals
/// equal slicing, and the whole residual (fraction 1) is de Leva's intact
/// segment exactly.
#[test]
fn residual_frustum_reproduces_de_leva_at_full_length() {
    for sex in [Sex::Male, Sex::Female] {
        let fr = deleva_fractions(DELEVA_TABLE, sex).unwrap();
        let intact = Leg::intact(80.0, 1.78, &fr);
        for (k, density) in [(0usize, 1050.0), (1, 1090.0)] {
            let seg = intact.segments[k].segment;
            let (whole, factor) = intact_frustum(&seg, density);
            assert!((whole.com() - seg.com).abs() < 1e-12 * seg.length);
            assert!((whole.mass() - seg.mass).abs() < 1e-12 * seg.mass);
            let (m, c, i) = sliced(&whole.proximal_part(0.4));
            let part = whole.proximal_part(0.4);
            assert!(
                (part.mass() - m).abs() < 1e-7 * m,
                "mass {} {m}",
                part.mass()
            );
            assert!((part.com() - c).abs() < 1e-7 * c);
            assert!((part.inertia() - i).abs() < 1e-6 * i);
            let (full, _) = residual_segment(&seg, density, 1.0);
            for (a, b) in [
                (full.mass, seg.mass),
                (full.com, seg.com),
                (full.inertia, seg.inertia),
                (full.length, seg.length),
            ] {
                assert!((a - b).abs() < 1e-12 * b.abs(), "{sex:?} {k}: {a} vs {b}");
            }
            assert!(factor > 0.5 && factor < 2.0, "inertia factor {factor}");
        }
    }
    // the tapers quoted in data/amputee_residual_limb.csv (male de Leva)
    assert!((frustum_taper(0.4095) - 0.564).abs() < 5e-4);
    assert!((frustum_taper(0.4395) - 0.690).abs() < 5e-4);
    // a cylinder's centroid is mid-length, a cone's at a quarter
    assert!((frustum_taper(0.5) - 1.0).abs() < 1e-12 && frustum_taper(0.25).abs() < 1e-12);
}

fn male() -> [swimleg::model::presets::SegmentFractions; 3] {
    deleva_fractions(DELEVA_TABLE, Sex::Male).unwrap()
}

/// A transtibial residual shank of 40 % weighs less than 40 % of the
/// shank (the frustum narrows distally) and has its CoM nearer the knee
/// than mid-length; bare legs have 2 (transtibial) and 1 (transfemoral)
/// segments named after their joints.
#[test]
fn bare_residual_limbs_are_short_tapered_segments() {
    let fr = male();
    let intact = Leg::intact(80.0, 1.78, &fr);
    let shank = intact.segments[1].segment;
    let tt = Leg::amputee(
        80.0,
        1.78,
        &fr,
        ResidualLimb {
            level: Level::Transtibial,
            fraction: 0.4,
        },
        &[],
    )
    .unwrap();
    assert_eq!(tt.joint_names(), ["hip", "knee"]);
    assert_eq!(tt.segments[0], intact.segments[0]);
    let r = tt.segments[1].segment;
    assert!((r.length - 0.4 * shank.length).abs() < 1e-12);
    assert!(
        r.mass > 0.4 * shank.mass && r.mass < shank.mass * 0.6,
        "{} of {}",
        r.mass,
        shank.mass
    );
    // proximal part of a frustum narrowing distally: heavier than 40 % of it
    let (whole, _) = intact_frustum(&shank, 1090.0);
    let k = whole.r1 / whole.r0;
    let kf = 1.0 - (1.0 - k) * 0.4;
    let frac = 0.4 * (1.0 + kf + kf * kf) / (1.0 + k + k * k);
    assert!((r.mass / shank.mass - frac).abs() < 1e-12);
    assert!(r.com < 0.5 * r.length);
    let tf = Leg::amputee(
        80.0,
        1.78,
        &fr,
        ResidualLimb {
            level: Level::Transfemoral,
            fraction: 0.55,
        },
        &[],
    )
    .unwrap();
    assert_eq!(tf.joint_names(), ["hip"]);
    let chain = tf.chain::<1>(9.81, PI, WaterSettings::default()).unwrap();
    assert_eq!(chain.segments[0], tf.segments[0].segment);
    assert_eq!(
        tf.chain::<2>(9.81, PI, WaterSettings::default())
            .unwrap_err(),
        LegError::Count { have: 1, want: 2 }
    );
    assert_eq!(
        Leg::amputee(
            80.0,
            1.78,
            &fr,
            ResidualLimb {
                level: Level::Transtibial,
                fraction: 1.2
            },
            &[]
        )
        .unwrap_err(),
        LegError::Fraction(1.2)
    );
}

/// An example swim prosthesis for a transfemoral leg: a rigid socket, a
/// prosthetic shank on a passive knee with stops, and a locked foot.
fn tf_prosthesis() -> Vec<ProstheticSegment> {
    let seg = |l: f64, m: f64, c: f64, k: f64| Segment {
        length: l,
        mass: m,
        com: c * l,
        inertia: m * (k * l).powi(2),
    };
    vec![
        ProstheticSegment {
            joint: "socket".into(),
            segment: seg(0.12, 0.6, 0.5, 0.3),
            volume: 0.8e-3,
            radius: 0.06,
            joint_behaviour: JointBehaviour::Locked,
        },
        ProstheticSegment {
            joint: "prosthetic knee".into(),
            segment: seg(0.42, 0.9, 0.4, 0.3),
            volume: 1.2e-3,
            radius: 0.03,
            joint_behaviour: JointBehaviour::Passive {
                stiffness: 2.0,
                damping: 0.5,
                rest: 0.0,
                stops: Some(Stops {
                    lower: -0.05,
                    upper: 1.4,
                    stiffness: 300.0,
                }),
            },
        },
        ProstheticSegment {
            joint: "prosthetic ankle".into(),
            segment: seg(0.2, 0.4, 0.4, 0.3),
            volume: 0.5e-3,
            radius: 0.04,
            joint_behaviour: JointBehaviour::Locked,
        },
    ]
}

/// Locked joints merge into one rigid body: the merged 2-segment leg moves
/// exactly (dry, to 1e-9) like the 4-segment leg of its pieces with the
/// socket and ankle locked in the chain; a prosthetic shank lighter than
/// water floats (negative net weight).
#[test]
fn prosthesis_locked_joints_merge_into_rigid_segments() {
    let fr = male();
    let residual = ResidualLimb {
        level: Level::Transfemoral,
        fraction: 0.55,
    };
    let p = tf_prosthesis();
    let leg = Leg::amputee(80.0, 1.78, &fr, residual, &p).unwrap();
    assert_eq!(leg.joint_names(), ["hip", "prosthetic knee"]);
    let bare = Leg::amputee(80.0, 1.78, &fr, residual, &[]).unwrap();
    let (mb, vb) = bare.mass_and_volume();
    let (m, v) = leg.mass_and_volume();
    assert!((m - mb - 1.9).abs() < 1e-12 && (v - vb - 2.5e-3).abs() < 1e-15);
    // the same pieces as four chain segments with the locks in the chain
    let pieces = [
        bare.segments[0].segment,
        p[0].segment,
        p[1].segment,
        p[2].segment,
    ];
    let knee = JointStops::<4> {
        lower: [
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
            -0.05,
            f64::NEG_INFINITY,
        ]
        .into(),
        upper: [f64::INFINITY, f64::INFINITY, 1.4, f64::INFINITY].into(),
        stiffness: [0.0, 0.0, 300.0, 0.0].into(),
    };
    let joints = PassiveJoints::<4> {
        stiffness: [30.0, 0.0, 2.0, 0.0].into(),
        damping: [1.0, 0.0, 0.5, 0.0].into(),
        rest: SVector::zeros(),
    };
    let four = PlanarChain::new(pieces, 9.81, -PI / 2.0)
        .with_joints(joints)
        .with_stops(knee)
        .with_locked([false, true, false, true]);
    let dry = WaterSettings {
        buoyancy: false,
        added_mass: false,
        drag: false,
        ..Default::default()
    };
    let two = leg.chain::<2>(9.81, -PI / 2.0, dry).unwrap();
    let law2 = TorqueLaw::Cosine(CosineTorque {
        amplitude: [25.0, 0.0].into(),
        omega: SVector::repeat(2.0 * PI),
        delay: SVector::zeros(),
        offset: SVector::zeros(),
    });
    let law4 = TorqueLaw::Cosine(CosineTorque {
        amplitude: [25.0, 0.0, 0.0, 0.0].into(),
        omega: SVector::repeat(2.0 * PI),
        delay: SVector::zeros(),
        offset: SVector::zeros(),
    });
    let t: Vec<f64> = (0..=150).map(|k| k as f64 * 0.01).collect();
    let m4 = Method::Rk4 { step: 5e-4 };
    let c = TorqueConvention::Joint;
    let (p2, w2) = (
        SVector::from([-PI / 2.0 + 0.3, -PI / 2.0 + 0.5]),
        SVector::from([0.0, 1.0]),
    );
    let tr2 = simulate::<2, 4>(&two, &law2, c, 0.0, p2, w2, &t, m4).unwrap();
    let p4 = SVector::from([p2[0], p2[0], p2[1], p2[1]]);
    let w4 = SVector::from([w2[0], w2[0], w2[1], w2[1]]);
    let tr4 = simulate::<4, 8>(&four, &law4, c, 0.0, p4, w4, &t, m4).unwrap();
    let mut worst = 0.0_f64;
    let mut knee_max = f64::NEG_INFINITY;
    for k in 0..t.len() {
        worst = worst.max((tr2.phi[k][0] - tr4.phi[k][0]).abs());
        worst = worst.max((tr2.phi[k][1] - tr4.phi[k][2]).abs());
        knee_max = knee_max.max(tr2.phi[k][1] - tr2.phi[k][0]);
    }
    assert!(
        knee_max > 1.4,
        "the knee never reached its stop ({knee_max} rad): no test"
    );
    assert!(worst < 1e-9, "merged vs locked: {worst:e}");
    // a pylon lighter than water
    let mut light = tf_prosthesis();
    light[1].volume = 2.0 * light[1].segment.mass / 1000.0;
    let leg = Leg::amputee(80.0, 1.78, &fr, residual, &light).unwrap();
    let w = leg.water::<2>(WaterSettings::default()).unwrap();
    let sh = &leg.segments[1];
    assert!(
        w.buoyant_mass[1] > sh.segment.mass,
        "{} vs {}",
        w.buoyant_mass[1],
        sh.segment.mass
    );
    let chain = leg.chain::<2>(9.81, PI, WaterSettings::default()).unwrap();
    assert!(chain.gravity_coefficients()[1] < 0.0);
}

// ---------------------------------------------------------------------------
// Collocation over legs of 1-3 segments: derivatives against finite differences.
// ---------------------------------------------------------------------------

use swimleg::ocp::Bounds;
use swimleg::sqp::nlp::{HessianModel, Nlp};
use swimleg::transcription::nlp::{
    BoundaryConditions, CollocationNlp, CycleTerms, PathLimits, Reference,
};
use swimleg::transcription::{HermiteSimpson, Layout, Scheme, Trapezoidal};

/// A travelling-wave reference for the tracking term.
struct Wave<const N: usize>;

impl<const N: usize> Reference<N> for Wave<N> {
    fn eval(&self, t: f64) -> (SVector<f64, N>, SVector<f64, N>) {
        let r = SVector::from_fn(|i, _| PI + 0.3 * (2.0 * PI * t - 0.6 * i as f64).sin());
        let dr = SVector::from_fn(|i, _| 0.6 * PI * (2.0 * PI * t - 0.6 * i as f64).cos());
        (r, dr)
    }
}

/// An `N`-segment collocation problem with every kind of row: defects,
/// periodicity, a fixed initial rate, relative-angle and torque limits,
/// the mean-thrust row and the thrust and tracking objective terms.
fn amputee_nlp<const N: usize>(chain: PlanarChain<N>, scheme: &dyn Scheme) -> CollocationNlp<N> {
    let free = Bounds::<N> {
        lower: SVector::repeat(f64::NEG_INFINITY),
        upper: SVector::repeat(f64::INFINITY),
    };
    let limits = PathLimits {
        relative: Bounds {
            lower: SVector::repeat(-1.0),
            upper: SVector::repeat(1.5),
        },
        absolute: free,
        rate: free,
        torque: Bounds {
            lower: SVector::repeat(-60.0),
            upper: SVector::repeat(60.0),
        },
        at_interior_points: true,
        angle_rows: Vec::new(),
    };
    let bc = BoundaryConditions {
        initial: vec![(Layout::<N>::W, 0, 0.0)],
        last: vec![],
        periodic: true,
    };
    CollocationNlp::new(
        chain,
        TorqueConvention::Joint,
        scheme,
        0.6,
        3,
        (1.0, 2.0, SVector::repeat(1.0)),
        Some(&Wave::<N>),
        limits,
        &bc,
    )
    .with_cycle(CycleTerms {
        thrust_weight: 3.0,
        power_weight: 0.0,
        min_mean_thrust: Some(1.0),
        max_mean_power: None,
    })
}

fn random_point<const N: usize>(nlp: &CollocationNlp<N>, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let mut x = vec![0.0; nlp.num_vars()];
    let var = Layout::<N>::var;
    for p in 0..nlp.num_points() {
        for i in 0..N {
            // relative angles up to 1.5 rad: the prosthetic knee passes its stop
            x[var(p, Layout::<N>::PHI, i)] = PI + uniform(rng, -0.3, 0.3) + 0.5 * i as f64;
            x[var(p, Layout::<N>::W, i)] = uniform(rng, -6.0, 6.0);
            x[var(p, Layout::<N>::ACC, i)] = uniform(rng, -40.0, 40.0);
            x[var(p, Layout::<N>::TAU, i)] = uniform(rng, -30.0, 30.0);
        }
    }
    x
}

fn values(nlp: &dyn Nlp, x: &[f64]) -> (f64, Vec<f64>, Vec<f64>) {
    let mut g = vec![0.0; nlp.num_vars()];
    let mut c = vec![0.0; nlp.constraint_bounds().0.len()];
    nlp.gradient(x, &mut g);
    nlp.constraints(x, &mut c);
    (nlp.objective(x), g, c)
}

/// Gradient of the Lagrangian `f + lambda^T c` from the analytic gradient
/// and Jacobian.
fn lagrangian_gradient(nlp: &dyn Nlp, x: &[f64], lambda: &[f64]) -> Vec<f64> {
    let (_, mut g, _) = values(nlp, x);
    let pat = nlp.jacobian_pattern();
    let mut v = vec![0.0; pat.len()];
    nlp.jacobian_values(x, &mut v);
    for (k, &(r, c)) in pat.iter().enumerate() {
        g[c] += lambda[r] * v[k];
    }
    g
}

/// Jacobian, gradient and exact Hessian of `nlp` at `x` against central
/// differences (step 1e-6): the largest mismatch relative to `1 + |entry|`
/// (the shared harness checks the first two and the patterns; the exact
/// Lagrangian Hessian is checked here).
fn derivative_errors(nlp: &dyn Nlp, x: &[f64], lambda: &[f64]) -> [f64; 3] {
    let h = 1e-6;
    let n = nlp.num_vars();
    let m = nlp.constraint_bounds().0.len();
    // analytic dense Jacobian and Hessian
    let mut jd = vec![vec![0.0; n]; m];
    let pat = nlp.jacobian_pattern();
    let mut v = vec![f64::NAN; pat.len()];
    nlp.jacobian_values(x, &mut v);
    for (k, &(r, c)) in pat.iter().enumerate() {
        jd[r][c] = v[k];
    }
    let mut hd = vec![vec![0.0; n]; n];
    let hp = nlp.hessian_pattern();
    let mut hv = vec![f64::NAN; hp.len()];
    nlp.hessian_values(x, lambda, HessianModel::Exact, &mut hv);
    for (k, &(r, c)) in hp.iter().enumerate() {
        hd[r][c] = hv[k];
        hd[c][r] = hv[k];
    }
    let (_, g, _) = values(nlp, x);
    let mut err = [0.0_f64; 3];
    let mut xp = x.to_vec();
    for col in 0..n {
        xp[col] = x[col] + h;
        let (fp, _, cp) = values(nlp, &xp);
        let lp = lagrangian_gradient(nlp, &xp, lambda);
        xp[col] = x[col] - h;
        let (fm, _, cm) = values(nlp, &xp);
        let lm = lagrangian_gradient(nlp, &xp, lambda);
        xp[col] = x[col];
        for r in 0..m {
            let fd = (cp[r] - cm[r]) / (2.0 * h);
            err[0] = err[0].max((fd - jd[r][col]).abs() / (1.0 + fd.abs()));
        }
        let fd = (fp - fm) / (2.0 * h);
        err[1] = err[1].max((fd - g[col]).abs() / (1.0 + fd.abs()));
        for r in 0..n {
            let fd = (lp[r] - lm[r]) / (2.0 * h);
            err[2] = err[2].max((fd - hd[r][col]).abs() / (1.0 + fd.abs()));
        }
    }
    err
}

fn check_nlp_derivatives<const N: usize>(chain: PlanarChain<N>, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for scheme in [&Trapezoidal as &dyn Scheme, &HermiteSimpson] {
        let nlp = amputee_nlp(chain.clone(), scheme);
        assert_eq!(nlp.num_vars(), 4 * N * nlp.num_points());
        let x = random_point(&nlp, &mut rng);
        let lambda: Vec<f64> = (0..nlp.constraint_bounds().0.len())
            .map(|_| uniform(&mut rng, -5.0, 5.0))
            .collect();
        let name = scheme.name();
        let d: Vec<f64> = (0..x.len()).map(|_| uniform(&mut rng, -0.1, 0.1)).collect();
        common::nlp_check::check_all(&nlp, &x, &d, &format!("{N} segments, {name}"));
        let [ej, eg, eh] = derivative_errors(&nlp, &x, &lambda);
        assert!(ej < 1e-6, "{N} segments, {name}: Jacobian off by {ej:e}");
        assert!(eg < 1e-6, "{N} segments, {name}: gradient off by {eg:e}");
        assert!(eh < 1e-5, "{N} segments, {name}: Hessian off by {eh:e}");
    }
}

/// The collocation NLP of a transfemoral (1 segment), a transtibial
/// (2 segments) and a transfemoral leg with a prosthetic knee and ankle on
/// stops (3 segments), all in water with passive joints: Jacobian,
/// gradient and exact Lagrangian Hessian equal central differences.
#[test]
fn collocation_derivatives_of_short_legs_match_finite_differences() {
    let fr = male();
    let ws = WaterSettings::default();
    let tf = Leg::amputee(
        80.0,
        1.78,
        &fr,
        ResidualLimb {
            level: Level::Transfemoral,
            fraction: 0.55,
        },
        &[],
    )
    .unwrap();
    check_nlp_derivatives(tf.chain::<1>(9.81, PI, ws).unwrap(), 21);
    let tt = Leg::amputee(
        80.0,
        1.78,
        &fr,
        ResidualLimb {
            level: Level::Transtibial,
            fraction: 0.4,
        },
        &[],
    )
    .unwrap();
    check_nlp_derivatives(tt.chain::<2>(9.81, PI, ws).unwrap(), 22);
    let mut p = tf_prosthesis();
    p[2].joint_behaviour = JointBehaviour::Passive {
        stiffness: 4.0,
        damping: 0.2,
        rest: 0.0,
        stops: Some(Stops {
            lower: -0.3,
            upper: 0.6,
            stiffness: 150.0,
        }),
    };
    let tfp = Leg::amputee(
        80.0,
        1.78,
        &fr,
        ResidualLimb {
            level: Level::Transfemoral,
            fraction: 0.55,
        },
        &p,
    )
    .unwrap();
    assert_eq!(
        tfp.joint_names(),
        ["hip", "prosthetic knee", "prosthetic ankle"]
    );
    check_nlp_derivatives(tfp.chain::<3>(9.81, PI, ws).unwrap(), 23);
}

use swimleg::integrate::dopri5::Dopri5Settings;
use swimleg::sqp::{solve, SqpSettings, SqpStatus};
use swimleg::torque::TableTorque;

/// A periodic freestyle kick of a bare transtibial leg (80 kg, 1.78 m,
/// 40 % residual shank, prone in water) within hip +/-25 deg and knee
/// 0-118 deg flexion, designed by the SQP at minimum effort for 2 N of
/// mean thrust, converges to a KKT point (exact Hessian with clipped
/// eigenvalues: the Gauss-Newton model stalls at a scaled dual residual
/// near 1e-3 on this leg); re-simulating its torque schedule from its
/// initial state reproduces the mesh states, the thrust and the limits
/// (the collocation's integration error only).
#[test]
fn transtibial_kick_design_converges_and_resimulates() {
    let fr = male();
    let leg = Leg::amputee(
        80.0,
        1.78,
        &fr,
        ResidualLimb {
            level: Level::Transtibial,
            fraction: 0.4,
        },
        &[],
    )
    .unwrap();
    let chain = leg.chain::<2>(9.81, PI, WaterSettings::default()).unwrap();
    let period = 1.0 / 1.6;
    let deg = PI / 180.0;
    let free = Bounds::<2> {
        lower: SVector::repeat(f64::NEG_INFINITY),
        upper: SVector::repeat(f64::INFINITY),
    };
    let limits = PathLimits {
        relative: Bounds {
            lower: [-25.0 * deg, -118.0 * deg].into(),
            upper: [25.0 * deg, 0.0].into(),
        },
        absolute: free,
        rate: free,
        torque: Bounds {
            lower: [-60.0, -40.0].into(),
            upper: [60.0, 40.0].into(),
        },
        at_interior_points: true,
        angle_rows: Vec::new(),
    };
    let bc = BoundaryConditions {
        initial: vec![(Layout::<2>::W, 0, 0.0)],
        last: vec![],
        periodic: true,
    };
    let n = 40;
    let nlp = CollocationNlp::new(
        chain.clone(),
        TorqueConvention::Joint,
        &HermiteSimpson,
        period,
        n,
        (1.0, 0.0, SVector::repeat(0.0)),
        None,
        limits.clone(),
        &bc,
    )
    .with_cycle(CycleTerms {
        min_mean_thrust: Some(2.0),
        ..Default::default()
    });
    // start: a travelling wave, hip in phase with a turning point at t = 0
    let var = Layout::<2>::var;
    let omega = 2.0 * PI / period;
    let mut x0 = vec![0.0; nlp.num_vars()];
    for (p, &t) in nlp.times.iter().enumerate() {
        for (i, (amp, ph)) in [(0.2, 0.0), (0.5, -1.0)].into_iter().enumerate() {
            let a = (omega * t + ph).cos();
            let b = (omega * t + ph).sin();
            x0[var(p, Layout::<2>::PHI, i)] = PI + amp * a - if i == 1 { 0.5 } else { 0.0 };
            x0[var(p, Layout::<2>::W, i)] = -amp * omega * b;
            x0[var(p, Layout::<2>::ACC, i)] = -amp * omega * omega * a;
        }
    }
    let settings = SqpSettings {
        max_iterations: 800,
        hessian: HessianModel::ExactConvexified,
        ..Default::default()
    };
    let r = solve(&nlp, x0, &settings);
    assert_eq!(r.status, SqpStatus::Converged, "{}", r.message);
    let thrust = nlp.mean_thrust(&r.x);
    assert!(thrust > 2.0 - 1e-6, "mean thrust {thrust}");
    // re-simulate one period under the quadratic torque schedule
    let law = TorqueLaw::Table(TableTorque {
        times: nlp.times.clone(),
        values: (0..nlp.num_points())
            .map(|p| SVector::from_fn(|i, _| r.x[var(p, Layout::<2>::TAU, i)]))
            .collect(),
        interpolation: HermiteSimpson.interpolation(),
    });
    let state = |p: usize, off: usize| SVector::<f64, 2>::from_fn(|i, _| r.x[var(p, off, i)]);
    let method = Method::Adaptive(Dopri5Settings {
        rtol: 1e-10,
        atol: 1e-10,
        ..Default::default()
    });
    let (phi0, w0) = (state(0, Layout::<2>::PHI), state(0, Layout::<2>::W));
    let tr = simulate::<2, 7>(
        &chain,
        &law,
        TorqueConvention::Joint,
        0.0,
        phi0,
        w0,
        &nlp.times,
        method,
    )
    .unwrap();
    let mut worst = 0.0_f64;
    let mut crossing = 0.0_f64;
    for p in 0..nlp.num_points() {
        let phi = state(p, Layout::<2>::PHI);
        for i in 0..2 {
            worst = worst.max((tr.phi[p][i] - phi[i]).abs());
        }
        let q = chain.relative_angles(&SVector::from(tr.phi[p]));
        for i in 0..2 {
            crossing = crossing
                .max(limits.relative.lower[i] - q[i])
                .max(q[i] - limits.relative.upper[i]);
        }
    }
    assert!(
        crossing < 0.5 * deg,
        "re-simulation crosses a limit by {} deg",
        crossing / deg
    );
    let sim_thrust = tr.window_means(0.0, period).unwrap()[0];
    assert!(
        worst < 2e-3,
        "re-simulation drifts {worst} rad from the mesh"
    );
    assert!(
        (sim_thrust - thrust).abs() < 0.05 * thrust,
        "simulated thrust {sim_thrust} vs mesh {thrust}"
    );
    let peak = |i: usize| {
        (0..nlp.num_points())
            .map(|p| r.x[var(p, Layout::<2>::TAU, i)].abs())
            .fold(0.0, f64::max)
    };
    let range = |i: usize| {
        let q: Vec<f64> = (0..nlp.num_points())
            .map(|p| chain.relative_angles(&state(p, Layout::<2>::PHI))[i] / deg)
            .collect();
        let lo = q.iter().copied().fold(f64::INFINITY, f64::min);
        (lo, q.iter().copied().fold(f64::NEG_INFINITY, f64::max))
    };
    eprintln!(
        "transtibial kick: {} SQP iterations, effort {:.3}, thrust {thrust:.4} N (simulated {sim_thrust:.4}), drift {worst:.2e} rad, peak torque hip {:.1} knee {:.1} N m, relative angle ranges hip {:.1?} knee {:.1?} deg",
        r.iterations, r.objective, peak(0), peak(1), range(0), range(1)
    );
}

/// The amputee guidance in data/ names a source and its type for every
/// pool-entry criterion and precaution, for both levels, and marks its own
/// translations into kick limits as assumptions.
#[test]
fn amputee_guidance_names_its_sources() {
    let text = include_str!("../data/amputee_protocols.json");
    let v: serde_json::Value = serde_json::from_str(text).unwrap();
    let levels = v["levels"].as_array().unwrap();
    let ids: Vec<&str> = levels.iter().map(|l| l["id"].as_str().unwrap()).collect();
    assert_eq!(ids, ["transtibial", "transfemoral"]);
    for l in levels {
        let mut items = vec![&l["pool_entry"]];
        items.extend(l["precautions"].as_array().unwrap());
        for it in items {
            for key in ["source", "quality"] {
                let s = it[key].as_str().unwrap_or("");
                assert!(s.len() > 10, "{}: {key} missing in {it}", l["id"]);
            }
        }
        let note = l["kick_guidance"]["note"].as_str().unwrap();
        assert!(note.starts_with("ASSUMPTION"), "{}", l["id"]);
    }
}
