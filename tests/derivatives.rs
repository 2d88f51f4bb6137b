//! Derivative checks of the collocation NLP (Crocoddyl style): every
//! analytic derivative against a numerical one.
//!
//! * the constraint Jacobian and the objective gradient against central
//!   finite differences, and the sparsity patterns against the numerical
//!   nonzeros;
//! * the inverse-dynamics residual Jacobian and the residual Hessian against
//!   forward-mode automatic differentiation (num-dual) of an independent,
//!   generic implementation of `M a + C + G - Q_passive`, and the Hessian
//!   also against finite differences of the analytic Jacobian;
//! * the Lagrangian Hessian (Gauss-Newton and block-convexified exact)
//!   against finite differences of the gradient and the Jacobian;
//! * the defects of both schemes vanish on polynomials they integrate
//!   exactly, and the quadrature weights integrate polynomials exactly.
//!
//! Every case runs at random points (seeded ChaCha8), for both schemes, both
//! torque conventions, with and without passive joints, on the B1 (effort)
//! and B2 (tracking + periodic) problems with a small mesh.

mod common;

use common::nlp_check::{
    check_gradient, check_hessian_pattern, check_jacobian, check_linear_rows, close, constraints,
    fd_columns, gradient, lagrangian_gradient, num_constraints, report, ATOL, RTOL, STEP,
};
use common::uniform;

use nalgebra::{SMatrix, SVector};
use num_dual::{Dual64, DualNum, HyperDual64};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use swimleg::model::presets;
use swimleg::model::{PassiveJoints, PlanarChain, TorqueConvention};
use swimleg::ocp::Scheme as SchemeKind;
use swimleg::spec::ocp::transcribe;
use swimleg::sqp::nlp::{HessianModel, Nlp};
use swimleg::transcription::nlp::{convexify, CollocationNlp, PointVars};
use swimleg::transcription::Transcribed;
use swimleg::transcription::{HermiteSimpson, Scheme, Trapezoidal, ACC, NV, PHI, TAU, W};

const NSEG: usize = 4;
/// Tolerance of automatic-differentiation comparisons (exact up to rounding).
const AD_TOL: f64 = 1e-10;

// ---------------------------------------------------------------------------
// Set-up
// ---------------------------------------------------------------------------

/// Passive joints with some zero stiffness / damping entries so that the
/// "stiffness only" and "damping only" branches are exercised too.
fn passive() -> PassiveJoints<NSEG> {
    PassiveJoints {
        stiffness: SVector::from([3.0, 0.0, 2.0, 1.5]),
        damping: SVector::from([0.5, 0.3, 0.0, 0.1]),
        rest: SVector::from([0.1, 0.2, -0.1, 0.05]),
    }
}

struct Case {
    name: String,
    t: Transcribed,
    seed: u64,
}

/// All combinations: problem x scheme x torque convention x passive joints.
fn cases() -> Vec<Case> {
    let mut out = Vec::new();
    let mut seed = 1000;
    for problem in ["bench_b1.json", "bench_b2.json"] {
        for scheme in [SchemeKind::Trapezoidal, SchemeKind::HermiteSimpson] {
            for conv in [TorqueConvention::Absolute, TorqueConvention::Joint] {
                for with_joints in [false, true] {
                    let (mut spec, mut chain, path) = common::optimize(problem);
                    spec.transcription = scheme;
                    spec.torque_convention = conv;
                    spec.intervals = match scheme {
                        SchemeKind::Trapezoidal => 4,
                        SchemeKind::HermiteSimpson => 3,
                    };
                    if with_joints {
                        chain = chain.with_joints(passive());
                    }
                    let t = transcribe(&spec, &path, chain).expect("transcribes");
                    assert_eq!(t.nlp.chain.has_passive_joints(), with_joints);
                    let name =
                        format!("{problem} {} {conv:?} passive={with_joints}", scheme.name());
                    seed += 1;
                    out.push(Case { name, t, seed });
                }
            }
            // Model W in water: added mass, drag (with sign changes at the
            // random rates), buoyancy and its passive joints; then with the
            // thrust terms, then with thrust and power terms
            let cycles = [
                ("plain", 0.0, 0.0, None, None),
                ("thrust", 0.7, 0.0, Some(1.0), None),
                ("thrust+power", 0.7, 0.3, Some(1.0), Some(10.0)),
            ];
            for (what, tw, pw, tmin, pmax) in cycles {
                let (mut spec, _, path) = common::optimize(problem);
                spec.transcription = scheme;
                spec.torque_convention = TorqueConvention::Joint;
                spec.intervals = 3;
                spec.objective.thrust = tw;
                spec.objective.power = pw;
                spec.cycle = Some(swimleg::spec::ocp::CycleSpec {
                    min_mean_thrust: tmin,
                    max_mean_power: pmax,
                });
                // hanging, so that the problem's boundary states stay valid
                let mw = presets::model_w();
                let wet = PlanarChain::new(mw.segments, mw.gravity, -std::f64::consts::FRAC_PI_2)
                    .with_joints(mw.joints)
                    .with_water(mw.water.unwrap());
                let t = transcribe(&spec, &path, wet).expect("transcribes");
                seed += 1;
                let name = format!("{problem} {} model_w in water, {what}", scheme.name());
                out.push(Case { name, t, seed });
            }
        }
    }
    out
}

/// A random point: angles around hanging, rates, accelerations and torques
/// of realistic size.
fn random_x(nlp: &CollocationNlp, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let mut x = vec![0.0; nlp.num_vars()];
    for p in 0..nlp.num_points() {
        for i in 0..NSEG {
            x[p * NV + PHI + i] = -std::f64::consts::FRAC_PI_2 + uniform(rng, -1.5, 1.5);
            x[p * NV + W + i] = uniform(rng, -3.0, 3.0);
            x[p * NV + ACC + i] = uniform(rng, -10.0, 10.0);
            x[p * NV + TAU + i] = uniform(rng, -30.0, 30.0);
        }
    }
    x
}

/// A random point ([`random_x`]) and random multipliers in [-50, 50], one
/// per constraint row, drawn in that order from `seed`.
fn random_point_and_multipliers(nlp: &CollocationNlp, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let x = random_x(nlp, &mut rng);
    let lambda = (0..num_constraints(nlp))
        .map(|_| uniform(&mut rng, -50.0, 50.0))
        .collect();
    (x, lambda)
}

// ---------------------------------------------------------------------------
// Numerical derivatives of the NLP functions
// ---------------------------------------------------------------------------

/// The Lagrangian Hessian values as a dense symmetric matrix, and a mask of
/// the (symmetrised) pattern.
fn dense_hessian(
    nlp: &CollocationNlp,
    x: &[f64],
    lambda: &[f64],
    model: HessianModel,
) -> (Vec<Vec<f64>>, Vec<Vec<bool>>) {
    let n = nlp.num_vars();
    let pat = nlp.hessian_pattern();
    let mut vals = vec![f64::NAN; pat.len()];
    nlp.hessian_values(x, lambda, model, &mut vals);
    let mut h = vec![vec![0.0; n]; n];
    let mut mask = vec![vec![false; n]; n];
    for (k, &(r, c)) in pat.iter().enumerate() {
        assert!(
            vals[k].is_finite(),
            "hessian value {k} at ({r}, {c}) not written"
        );
        h[r][c] = vals[k];
        h[c][r] = vals[k];
        mask[r][c] = true;
        mask[c][r] = true;
    }
    (h, mask)
}

// ---------------------------------------------------------------------------
// Independent generic inverse-dynamics residual for num-dual
// ---------------------------------------------------------------------------

/// `r(phi, w, a) = M(phi) a + C(phi, w) + G(phi) - Q_passive(phi, w)` with
/// `z = (phi, w, a)`, written from the chain's public coefficients only:
/// `M_jk = h_jk cos(phi_j - phi_k)`, `C_j = sum_k h_jk sin(phi_j - phi_k) w_k^2`,
/// `G_j = g_j cos phi_j`, `Q_passive = B^T tau_p` with
/// `tau_p = -(K (q - rest) + D q')` and `(B^T tau)_j = tau_j - tau_{j+1}`.
fn residual_generic<D: DualNum<f64> + Copy>(chain: &PlanarChain<NSEG>, z: &[D; 12]) -> [D; NSEG] {
    let h = chain.coupling();
    let g = chain.gravity_coefficients();
    let jt = &chain.joints;
    let phi = |i: usize| z[PHI + i];
    let w = |i: usize| z[W + i];
    let a = |i: usize| z[ACC + i];
    // relative angles and rates
    let q = |i: usize| {
        if i == 0 {
            phi(0) - chain.pelvis_angle
        } else {
            phi(i) - phi(i - 1)
        }
    };
    let dq = |i: usize| if i == 0 { w(0) } else { w(i) - w(i - 1) };
    let tau_p: Vec<D> = (0..NSEG)
        .map(|i| -((q(i) - jt.rest[i]) * jt.stiffness[i] + dq(i) * jt.damping[i]))
        .collect();
    let mut r = [D::from(0.0); NSEG];
    for j in 0..NSEG {
        let mut s = phi(j).cos() * g[j];
        for k in 0..NSEG {
            let d = phi(j) - phi(k);
            s += d.cos() * a(k) * h[(j, k)] + d.sin() * w(k) * w(k) * h[(j, k)];
        }
        let q_passive = if j + 1 < NSEG {
            tau_p[j] - tau_p[j + 1]
        } else {
            tau_p[j]
        };
        r[j] = s - q_passive;
    }
    r
}

fn z_of(v: &PointVars) -> [f64; 12] {
    std::array::from_fn(|i| v.0[i])
}

/// `dr/dz` by forward-mode AD, one direction at a time.
fn ad_jacobian(chain: &PlanarChain<NSEG>, z: &[f64; 12]) -> SMatrix<f64, NSEG, 12> {
    let mut jm = SMatrix::zeros();
    for c in 0..12 {
        let zd: [Dual64; 12] =
            std::array::from_fn(|i| Dual64::new(z[i], if i == c { 1.0 } else { 0.0 }));
        let r = residual_generic(chain, &zd);
        for j in 0..NSEG {
            jm[(j, c)] = r[j].eps;
        }
    }
    jm
}

/// `d^2 (lambda^T r) / dz^2` by hyper-dual numbers, and the gradient
/// `J^T lambda` from their first-order parts.
fn ad_hessian(
    chain: &PlanarChain<NSEG>,
    z: &[f64; 12],
    lambda: &SVector<f64, NSEG>,
) -> (SMatrix<f64, 12, 12>, SVector<f64, 12>) {
    let mut hs = SMatrix::zeros();
    let mut gr = SVector::zeros();
    for c1 in 0..12 {
        for c2 in c1..12 {
            let zd: [HyperDual64; 12] = std::array::from_fn(|i| {
                HyperDual64::new(
                    z[i],
                    if i == c1 { 1.0 } else { 0.0 },
                    if i == c2 { 1.0 } else { 0.0 },
                    0.0,
                )
            });
            let r = residual_generic(chain, &zd);
            let mut l = HyperDual64::from_re(0.0);
            for j in 0..NSEG {
                l += r[j] * lambda[j];
            }
            hs[(c1, c2)] = l.eps1eps2;
            hs[(c2, c1)] = l.eps1eps2;
            gr[c1] = l.eps1;
        }
    }
    (hs, gr)
}

fn mat_scale<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> f64 {
    m.iter().fold(1.0_f64, |s, v| s.max(v.abs()))
}

// ---------------------------------------------------------------------------
// 1. Derivatives at random points
// ---------------------------------------------------------------------------

#[test]
fn constraint_jacobian_matches_finite_differences() {
    for case in cases() {
        let nlp = &case.t.nlp;
        let mut rng = ChaCha8Rng::seed_from_u64(case.seed);
        let x = random_x(nlp, &mut rng);
        check_jacobian(nlp, &x, &case.name);
    }
}

#[test]
fn linear_rows_are_linear() {
    // rows flagged linear: c(x + d) - c(x) = J d exactly
    for case in cases() {
        let nlp = &case.t.nlp;
        let mut rng = ChaCha8Rng::seed_from_u64(case.seed + 77);
        let x = random_x(nlp, &mut rng);
        let d = random_x(nlp, &mut rng);
        check_linear_rows(nlp, &x, &d, &case.name);
    }
}

#[test]
fn objective_gradient_matches_finite_differences() {
    for case in cases() {
        let nlp = &case.t.nlp;
        let mut rng = ChaCha8Rng::seed_from_u64(case.seed + 1);
        let x = random_x(nlp, &mut rng);
        check_gradient(nlp, &x, &case.name);
    }
}

#[test]
fn residual_and_its_jacobian_match_automatic_differentiation() {
    // the generic model below is the dry chain; wet cases are checked
    // against finite differences and against the W reference's equations
    for case in cases()
        .into_iter()
        .filter(|c| c.t.nlp.chain.water.is_none())
    {
        let nlp = &case.t.nlp;
        let mut rng = ChaCha8Rng::seed_from_u64(case.seed + 2);
        let mut x = random_x(nlp, &mut rng);
        // torques zero: the generic residual has no applied force
        for p in 0..nlp.num_points() {
            for i in 0..NSEG {
                x[p * NV + TAU + i] = 0.0;
            }
        }
        let mut bad = Vec::new();
        for p in 0..nlp.num_points() {
            let v = nlp.point(&x, p);
            let z = z_of(&v);
            // the value, as a check that the generic model is the same one
            let r = nlp.residual(&v);
            let rg = residual_generic::<f64>(&nlp.chain, &z);
            for j in 0..NSEG {
                if !close(r[j], rg[j], 1e-12, 1e-10) {
                    bad.push(format!(
                        "point {p} r[{j}]: nlp {:.12e}, generic {:.12e}",
                        r[j], rg[j]
                    ));
                }
            }
            let ja = nlp.residual_jacobian(&v);
            let jd = ad_jacobian(&nlp.chain, &z);
            let scale = mat_scale(&jd);
            for j in 0..NSEG {
                for c in 0..12 {
                    if (ja[(j, c)] - jd[(j, c)]).abs() > AD_TOL * scale {
                        bad.push(format!(
                            "point {p} dr[{j}]/dz[{c}]: analytic {:.12e}, AD {:.12e}",
                            ja[(j, c)],
                            jd[(j, c)]
                        ));
                    }
                }
            }
        }
        report("residual Jacobian vs AD", &case.name, &bad);
    }
}

#[test]
fn residual_hessian_matches_automatic_and_numerical_differentiation() {
    for case in cases() {
        let nlp = &case.t.nlp;
        let mut rng = ChaCha8Rng::seed_from_u64(case.seed + 3);
        let x = random_x(nlp, &mut rng);
        let mut bad = Vec::new();
        for p in 0..nlp.num_points() {
            let lambda = SVector::<f64, NSEG>::from_fn(|_, _| uniform(&mut rng, -50.0, 50.0));
            let v = nlp.point(&x, p);
            let z = z_of(&v);
            let ha = nlp.residual_hessian(&v, &lambda);
            let wet = nlp.chain.water.is_some();
            let (hd, gd) = if wet {
                // no dry generic model: compare with finite differences only
                (ha, nlp.residual_jacobian(&v).transpose() * lambda)
            } else {
                ad_hessian(&nlp.chain, &z, &lambda)
            };
            let scale = mat_scale(&hd);
            // symmetric
            for r in 0..12 {
                for c in 0..12 {
                    if ha[(r, c)] != ha[(c, r)] {
                        bad.push(format!(
                            "point {p} H[{r},{c}] = {} != H[{c},{r}] = {}",
                            ha[(r, c)],
                            ha[(c, r)]
                        ));
                    }
                }
            }
            // against hyper-dual second derivatives
            for r in 0..12 {
                for c in 0..12 {
                    if (ha[(r, c)] - hd[(r, c)]).abs() > AD_TOL * scale {
                        bad.push(format!(
                            "point {p} d2(l.r)/dz[{r}]dz[{c}]: analytic {:.12e}, AD {:.12e}",
                            ha[(r, c)],
                            hd[(r, c)]
                        ));
                    }
                }
            }
            // the hyper-dual gradient is J^T lambda (consistency of the AD)
            let jtl = nlp.residual_jacobian(&v).transpose() * lambda;
            for c in 0..12 {
                if (jtl[c] - gd[c]).abs() > AD_TOL * mat_scale(&gd) {
                    bad.push(format!(
                        "point {p} (J^T l)[{c}]: analytic {:.12e}, AD {:.12e}",
                        jtl[c], gd[c]
                    ));
                }
            }
            // against finite differences of the analytic residual Jacobian
            let mut buf = v.0.to_vec();
            for c in 0..12 {
                buf[c] = v.0[c] + STEP;
                let jp = nlp.residual_jacobian(&PointVars(&buf)).transpose() * lambda;
                buf[c] = v.0[c] - STEP;
                let jm = nlp.residual_jacobian(&PointVars(&buf)).transpose() * lambda;
                buf[c] = v.0[c];
                for r in 0..12 {
                    let num = (jp[r] - jm[r]) / (2.0 * STEP);
                    if !close(ha[(r, c)], num, RTOL, ATOL * scale) {
                        bad.push(format!(
                            "point {p} H[{r},{c}]: analytic {:.10e}, fd of Jacobian {:.10e}",
                            ha[(r, c)],
                            num
                        ));
                    }
                }
            }
        }
        report("residual Hessian", &case.name, &bad);
    }
}

/// Every Hessian entry outside a model's support (what the SQP puts in
/// the QP) is zero under that model, and the support holds every diagonal.
#[test]
fn hessian_support_holds_every_nonzero_of_its_model() {
    for case in cases() {
        let nlp = &case.t.nlp;
        let pat = nlp.hessian_pattern();
        let (x, lambda) = random_point_and_multipliers(nlp, case.seed + 7);
        for model in [
            HessianModel::GaussNewton,
            HessianModel::Exact,
            HessianModel::ExactConvexified,
        ] {
            let support = nlp.hessian_support(model);
            let mut inside = vec![false; pat.len()];
            for &k in &support {
                inside[k] = true;
            }
            for i in 0..nlp.num_vars() {
                assert!(
                    pat.iter().zip(&inside).any(|(&e, &s)| s && e == (i, i)),
                    "[{}] {model:?} support lacks diagonal ({i}, {i})",
                    case.name
                );
            }
            let mut vals = vec![f64::NAN; pat.len()];
            nlp.hessian_values(&x, &lambda, model, &mut vals);
            for (k, &v) in vals.iter().enumerate() {
                assert!(
                    inside[k] || v == 0.0,
                    "[{}] {model:?} entry {:?} = {v:e} outside its support",
                    case.name,
                    pat[k]
                );
            }
        }
    }
}

#[test]
fn gauss_newton_hessian_is_the_objective_hessian() {
    // Gauss-Newton keeps the least-squares (quadratic) objective terms only,
    // so the check applies where the objective has no thrust or power term
    let quadratic =
        |c: &Case| c.t.nlp.cycle.thrust_weight == 0.0 && c.t.nlp.cycle.power_weight == 0.0;
    for case in cases().into_iter().filter(quadratic) {
        let nlp = &case.t.nlp;
        check_hessian_pattern(nlp, &case.name);
        let (x, lambda) = random_point_and_multipliers(nlp, case.seed + 4);
        let (h, mask) = dense_hessian(nlp, &x, &lambda, HessianModel::GaussNewton);
        let fd = fd_columns(&x, |x| gradient(nlp, x));
        let mut bad = Vec::new();
        for (c, col) in fd.iter().enumerate() {
            for (r, &num) in col.iter().enumerate() {
                if !close(h[r][c], num, RTOL, ATOL) {
                    bad.push(format!(
                        "H[{r},{c}]: analytic {:.10e}, fd of gradient {:.10e}",
                        h[r][c], num
                    ));
                }
                if num.abs() > 1e-7 && !mask[r][c] {
                    bad.push(format!("H[{r},{c}] = {num:.3e} (fd) outside the pattern"));
                }
            }
        }
        report("Gauss-Newton Hessian", &case.name, &bad);
    }
}

#[test]
fn exact_hessian_is_the_convexified_lagrangian_hessian() {
    // finite differences of grad f + J^T lambda, per point block, convexified;
    // the mean power's (w, tau) curvature lies outside the blocks and the
    // convexified model leaves it out (exact_hessian_holds_the_mean_powers_curvature)
    for case in cases() {
        let nlp = &case.t.nlp;
        let (x, lambda) = random_point_and_multipliers(nlp, case.seed + 5);
        let fd = fd_columns(&x, |x| lagrangian_gradient(nlp, x, &lambda));
        let (h, mask) = dense_hessian(nlp, &x, &lambda, HessianModel::ExactConvexified);
        let mut bad = Vec::new();
        // nothing couples different points
        for (c, col) in fd.iter().enumerate() {
            for (r, &num) in col.iter().enumerate() {
                if num.abs() > 1e-6 * (1.0 + num.abs()) && !mask[r][c] {
                    bad.push(format!(
                        "Lagrangian H[{r},{c}] = {num:.3e} (fd) outside the pattern"
                    ));
                }
            }
        }
        for p in 0..nlp.num_points() {
            let blk = SMatrix::<f64, 12, 12>::from_fn(|r, c| {
                0.5 * (fd[p * NV + c][p * NV + r] + fd[p * NV + r][p * NV + c])
            });
            let want = convexify(&blk);
            let scale = mat_scale(&blk);
            for r in 0..12 {
                for c in 0..12 {
                    let an = h[p * NV + r][p * NV + c];
                    if !close(an, want[(r, c)], RTOL, ATOL * scale) {
                        bad.push(format!(
                            "point {p} block H[{r},{c}]: analytic {an:.10e}, convexified fd {:.10e}",
                            want[(r, c)]
                        ));
                    }
                }
            }
            // the convexified block is positive semidefinite
            let got = SMatrix::<f64, 12, 12>::from_fn(|r, c| h[p * NV + r][p * NV + c]);
            let min_eig = got.symmetric_eigen().eigenvalues.min();
            if min_eig < -1e-9 * scale {
                bad.push(format!("point {p} block has eigenvalue {min_eig:.3e}"));
            }
            // torque diagonal: the effort Hessian (no constraint curvature)
            for i in 0..NSEG {
                let k = p * NV + TAU + i;
                if !close(h[k][k], fd[k][k], RTOL, ATOL) {
                    bad.push(format!(
                        "point {p} tau[{i}] diagonal: analytic {:.10e}, fd {:.10e}",
                        h[k][k], fd[k][k]
                    ));
                }
            }
        }
        report("exact (convexified) Hessian", &case.name, &bad);
    }
}

/// The exact model holds the whole Lagrangian Hessian off the point blocks:
/// the mean power's (w, tau) cross terms (its objective term and its row)
/// against finite differences of grad f + J^T lambda; without them the
/// Newton steps of a problem with an active power cap converge only
/// linearly (issue 12's meniscus case: 800 iterations, 142 with them).
#[test]
fn exact_hessian_holds_the_mean_powers_curvature() {
    let with_power = |c: &Case| c.t.nlp.cycle.has_power();
    let cases: Vec<Case> = cases().into_iter().filter(with_power).collect();
    assert!(!cases.is_empty(), "no case with a power term or row");
    for case in cases {
        let nlp = &case.t.nlp;
        let (x, lambda) = random_point_and_multipliers(nlp, case.seed + 9);
        let fd = fd_columns(&x, |x| lagrangian_gradient(nlp, x, &lambda));
        let (h, mask) = dense_hessian(nlp, &x, &lambda, HessianModel::Exact);
        let mut bad = Vec::new();
        let mut nonzero = 0;
        for p in 0..nlp.num_points() {
            for j in 0..NSEG {
                for i in 0..NSEG {
                    let (r, c) = (p * NV + W + j, p * NV + TAU + i);
                    let num = 0.5 * (fd[c][r] + fd[r][c]);
                    if num.abs() > 1e-9 {
                        nonzero += 1;
                        if !mask[r][c] {
                            bad.push(format!(
                                "point {p} H[w{j}, tau{i}] = {num:.3e} outside the pattern"
                            ));
                        }
                    }
                    if !close(h[r][c], num, RTOL, ATOL) {
                        bad.push(format!(
                            "point {p} H[w{j}, tau{i}]: analytic {:.10e}, fd {num:.10e}",
                            h[r][c]
                        ));
                    }
                }
            }
        }
        assert!(nonzero > 0, "[{}] no power curvature to compare", case.name);
        report("exact Hessian's power terms", &case.name, &bad);
    }
}

// ---------------------------------------------------------------------------
// 2. Defects are exact on polynomials
// ---------------------------------------------------------------------------

/// Fill `x` with `phi_i(t) = sum_d coef[i][d] t^d`, `w = phi'`, `a = phi''`
/// at the nlp's point times (torques random: they do not enter the defects).
fn polynomial_x(times: &[f64], coef: &[Vec<f64>; NSEG], rng: &mut ChaCha8Rng) -> Vec<f64> {
    let mut x = vec![0.0; times.len() * NV];
    for (p, &t) in times.iter().enumerate() {
        for i in 0..NSEG {
            let (mut f, mut df, mut ddf) = (0.0, 0.0, 0.0);
            for (d, &c) in coef[i].iter().enumerate() {
                let d = d as i32;
                f += c * t.powi(d);
                if d >= 1 {
                    df += c * d as f64 * t.powi(d - 1);
                }
                if d >= 2 {
                    ddf += c * (d * (d - 1)) as f64 * t.powi(d - 2);
                }
            }
            x[p * NV + PHI + i] = f;
            x[p * NV + W + i] = df;
            x[p * NV + ACC + i] = ddf;
            x[p * NV + TAU + i] = uniform(rng, -30.0, 30.0);
        }
    }
    x
}

fn random_coef(rng: &mut ChaCha8Rng, degree: usize) -> [Vec<f64>; NSEG] {
    std::array::from_fn(|_| (0..=degree).map(|_| uniform(rng, -1.0, 1.0)).collect())
}

/// Largest defect residual `|sum coef x - rhs|` over the scheme's defect rows.
fn max_defect(scheme: &dyn Scheme, t_end: f64, n: usize, x: &[f64]) -> f64 {
    scheme
        .defects(t_end, n, NSEG)
        .iter()
        .map(|row| (row.terms.iter().map(|&(j, a)| a * x[j]).sum::<f64>() - row.rhs).abs())
        .fold(0.0, f64::max)
}

#[test]
fn defects_are_exact_on_polynomials() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (t_end, n) = (2.0, 3);
    // (scheme, highest exact degree of phi)
    let schemes: [(&dyn Scheme, usize); 2] = [(&Trapezoidal, 2), (&HermiteSimpson, 3)];
    for (scheme, exact_degree) in schemes {
        let times = scheme.point_times(t_end, n);
        for _ in 0..5 {
            let coef = random_coef(&mut rng, exact_degree);
            let x = polynomial_x(&times, &coef, &mut rng);
            let d = max_defect(scheme, t_end, n, &x);
            assert!(
                d < 1e-12,
                "{}: degree-{exact_degree} defect {d:.3e}",
                scheme.name()
            );
        }
        // one degree more is not integrated exactly (the check can fail)
        let mut coef = random_coef(&mut rng, exact_degree + 1);
        for c in coef.iter_mut() {
            c[exact_degree + 1] = 1.0;
        }
        let x = polynomial_x(&times, &coef, &mut rng);
        let d = max_defect(scheme, t_end, n, &x);
        assert!(
            d > 1e-3,
            "{}: degree-{} defect only {d:.3e}",
            scheme.name(),
            exact_degree + 1
        );
    }
}

#[test]
fn nlp_defect_rows_vanish_on_polynomials() {
    // the same through the NLP's constraint rows (after the 4 per point
    // residual rows), with their bounds equal to zero
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    for (kind, exact_degree) in [
        (SchemeKind::Trapezoidal, 2),
        (SchemeKind::HermiteSimpson, 3),
    ] {
        for problem in ["bench_b1.json", "bench_b2.json"] {
            let (mut spec, chain, path) = common::optimize(problem);
            spec.transcription = kind;
            spec.intervals = 4;
            let t = transcribe(&spec, &path, chain).expect("transcribes");
            let nlp = &t.nlp;
            let n_dyn = NSEG * nlp.num_points();
            let n_def = t.scheme.defects(spec.duration, spec.intervals, NSEG).len();
            let (lo, hi) = nlp.constraint_bounds();
            for r in n_dyn..n_dyn + n_def {
                assert_eq!(
                    (lo[r], hi[r]),
                    (0.0, 0.0),
                    "{problem} {}: defect row {r} bounds",
                    kind.name()
                );
                assert!(nlp.is_linear_row(r));
            }
            let coef = random_coef(&mut rng, exact_degree);
            let x = polynomial_x(&nlp.times, &coef, &mut rng);
            let c = constraints(nlp, &x);
            let d = c[n_dyn..n_dyn + n_def]
                .iter()
                .fold(0.0_f64, |m, v| m.max(v.abs()));
            assert!(d < 1e-12, "{problem} {}: defect rows {d:.3e}", kind.name());
            let mut coef = random_coef(&mut rng, exact_degree + 1);
            for cf in coef.iter_mut() {
                cf[exact_degree + 1] = 1.0;
            }
            let x = polynomial_x(&nlp.times, &coef, &mut rng);
            let c = constraints(nlp, &x);
            let d = c[n_dyn..n_dyn + n_def]
                .iter()
                .fold(0.0_f64, |m, v| m.max(v.abs()));
            assert!(
                d > 1e-4,
                "{problem} {}: degree-{} defect only {d:.3e}",
                kind.name(),
                exact_degree + 1
            );
        }
    }
}

// ---------------------------------------------------------------------------
// 3. Quadrature weights
// ---------------------------------------------------------------------------

#[test]
fn quadrature_weights_integrate_polynomials_exactly() {
    let schemes: [(&dyn Scheme, usize); 2] = [(&Trapezoidal, 1), (&HermiteSimpson, 3)];
    for (scheme, exact_degree) in schemes {
        for (t_end, n) in [(2.0, 3), (1.0, 4), (0.7, 1)] {
            let times = scheme.point_times(t_end, n);
            let weights = scheme.quadrature_weights(t_end, n);
            assert_eq!(times.len(), weights.len());
            assert!((times[0]).abs() < 1e-15 && (times[times.len() - 1] - t_end).abs() < 1e-14);
            for d in 0..=exact_degree + 1 {
                let quad: f64 = times
                    .iter()
                    .zip(&weights)
                    .map(|(t, w)| w * t.powi(d as i32))
                    .sum();
                let exact = t_end.powi(d as i32 + 1) / (d + 1) as f64;
                let err = (quad - exact).abs();
                if d <= exact_degree {
                    assert!(
                        err < 1e-13,
                        "{} n={n}: int t^{d} = {quad}, exact {exact}",
                        scheme.name()
                    );
                } else {
                    assert!(
                        err > 1e-6,
                        "{} n={n}: int t^{d} exact beyond the expected degree?",
                        scheme.name()
                    );
                }
            }
        }
    }
}
