//! The structured QP's interior point alone on the first and the last QP
//! of an SQP run, beside Clarabel on the same QPs, best of `repeats`:
//! `cargo run --release --example stage_qp_bench -- B1 hs 100 [repeats]`
//! (`B1`/`B2`/a problem file, `trapezoidal`/`hs`). For profiling
//! (`perf record`): the QPs are built once and solved `repeats` times.
//! `EXPORT=file.json` writes the last QP in stage form, its stage
//! equalities eliminated, with our solution (for
//! `scripts/hpipm_stage_qp.py`). `TOL=t` sets both solvers' gap tolerance
//! and ours' feasibility tolerance, `REF=t` runs Clarabel with its
//! reference settings ([`QpSubproblem::set_reference_accuracy`]),
//! `REF2=t` a second Clarabel at reference tolerance `t` beside it (how
//! far Clarabel's own step moves with its tolerance).

use std::path::Path;
use std::time::Instant;
use swimleg::ocp::Scheme;
use swimleg::spec::ocp::transcribe;
use swimleg::spec::problem::parse;
use swimleg::sqp::nlp::Nlp;
use swimleg::sqp::qp::{QpOutcome, QpSubproblem};
use swimleg::sqp::stage::riccati::StageQp;
use swimleg::sqp::stage::{ipm, reduce, QpValues, StageSubproblem};
use swimleg::sqp::{self, QpSolver};

/// The values of the SQP's QP at `x`, `lambda`: gradient, constraints,
/// Jacobian and the Hessian model's values on its support, and the support's pattern.
struct Values {
    g: Vec<f64>,
    c: Vec<f64>,
    jac: Vec<f64>,
    h: Vec<f64>,
    pattern: Vec<(usize, usize)>,
}

fn values(nlp: &dyn Nlp, model: sqp::nlp::HessianModel, x: &[f64], lam: &[f64]) -> Values {
    let mut g = vec![0.0; x.len()];
    let mut c = vec![0.0; lam.len()];
    let mut jac = vec![0.0; nlp.jacobian_pattern().len()];
    let mut hess = vec![0.0; nlp.hessian_pattern().len()];
    nlp.gradient(x, &mut g);
    nlp.constraints(x, &mut c);
    nlp.jacobian_values(x, &mut jac);
    nlp.hessian_values(x, lam, model, &mut hess);
    let support = nlp.hessian_support(model);
    Values {
        g,
        c,
        jac,
        h: support.iter().map(|&k| hess[k]).collect(),
        pattern: support.iter().map(|&k| nlp.hessian_pattern()[k]).collect(),
    }
}

/// The best time of `repeats` calls of `f` (s) and its last result.
fn best_of<T>(repeats: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut out = None;
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        let r = f();
        best = best.min(t.elapsed().as_secs_f64());
        out = Some(r);
    }
    (best, out.expect("one call"))
}

/// `(stationarity, violation, complementarity)` of a QP solution `(d,
/// lambda)`, max norms: `|g + (H + reg I) d + J' lambda|`, the rows'
/// violation of their bounds and `|lambda| *` the distance to the bound its sign names.
fn kkt(nlp: &dyn Nlp, v: &Values, reg: f64, d: &[f64], l: &[f64]) -> (f64, f64, f64) {
    let mut r: Vec<f64> = v.g.iter().zip(d).map(|(g, di)| g + reg * di).collect();
    for (e, &(i, j)) in v.pattern.iter().enumerate() {
        r[i] += v.h[e] * d[j];
        if i != j {
            r[j] += v.h[e] * d[i];
        }
    }
    let mut val = v.c.clone();
    for (k, &(row, col)) in nlp.jacobian_pattern().iter().enumerate() {
        r[col] += v.jac[k] * l[row];
        val[row] += v.jac[k] * d[col];
    }
    let (lo, hi) = nlp.constraint_bounds();
    let (mut viol, mut comp) = (0.0f64, 0.0f64);
    for i in 0..val.len() {
        viol = viol.max(lo[i] - val[i]).max(val[i] - hi[i]);
        if lo[i] != hi[i] {
            let gap = if l[i] > 0.0 {
                hi[i] - val[i]
            } else {
                val[i] - lo[i]
            };
            comp = comp.max(l[i].abs() * gap.abs());
        }
    }
    (r.iter().fold(0.0f64, |a, x| a.max(x.abs())), viol, comp)
}

fn lambda(o: &QpOutcome) -> &[f64] {
    match o {
        QpOutcome::Solved { lambda, .. } => lambda,
        _ => &[],
    }
}

fn step(o: &QpOutcome) -> Option<(&[f64], u32)> {
    match o {
        QpOutcome::Solved { d, iterations, .. } => Some((d, *iterations)),
        _ => None,
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let bench = args.get(1).map(String::as_str).unwrap_or("B1");
    let scheme = match args.get(2).map(String::as_str).unwrap_or("hs") {
        "trapezoidal" | "trap" => Scheme::Trapezoidal,
        _ => Scheme::HermiteSimpson,
    };
    let n: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(100);
    let repeats: usize = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(20);
    let file = match bench {
        "B1" => "problems/bench_b1.json".to_string(),
        "B2" => "problems/bench_b2.json".to_string(),
        path => path.to_string(),
    };
    let text = std::fs::read_to_string(&file).expect("a problem file");
    let file = Path::new(&file);
    let p = parse(file, &text).expect("problem parses");
    let mut spec = p.optimize.clone().expect("an optimize problem");
    spec.intervals = n;
    spec.transcription = scheme;
    let t = transcribe(&spec, file, p.chain(file).expect("chain")).expect("transcribes");
    let nlp = &t.nlp;
    let mut s = t.settings;
    s.qp_solver = QpSolver::Clarabel;
    let r = sqp::solve(nlp, t.x0.clone(), &s);
    let m = nlp.constraint_bounds().0.len();
    let st = nlp.stage_structure().expect("a stage structure");
    let reg = s.regularization;
    for (label, x, lam) in [
        ("first", &t.x0, vec![0.0; m]),
        ("last", &r.x, r.lambda.clone()),
    ] {
        let v = values(nlp, s.hessian, x, &lam);
        let mut cl = QpSubproblem::new(nlp, &v.pattern, false, 0.0).expect("Clarabel QP");
        let mut sq = StageSubproblem::new(nlp, &st, &v.pattern).expect("stage QP");
        // REF=t: Clarabel with the reference settings at tolerance t
        if let Some(tol) = std::env::var("REF")
            .ok()
            .and_then(|t| t.parse::<f64>().ok())
        {
            cl.set_reference_accuracy(tol);
        }
        // TOL=t: both solvers' gap tolerance, and ours' feasibility tolerance
        if let Some(tol) = std::env::var("TOL")
            .ok()
            .and_then(|t| t.parse::<f64>().ok())
        {
            cl.set_gap_tolerance(tol);
            sq.settings_mut().tol_gap = tol;
            sq.settings_mut().tol_feas = tol;
        }
        let (tc, oc) = best_of(repeats, || cl.solve(nlp, &v.g, &v.c, &v.jac, &v.h, reg));
        let (ts, os) = best_of(repeats, || sq.solve(nlp, &v.g, &v.c, &v.jac, &v.h, reg));
        let qv = QpValues {
            g: &v.g,
            c: &v.c,
            jac: &v.jac,
            hess: &v.h,
            reg,
        };
        let qp = sq.stage_qp(nlp, &qv).expect("stage QP builds");
        let (reduced, _) = reduce::reduce(&qp).expect("reduces");
        let (ti, oi) = best_of(repeats, || ipm::solve(&qp, sq.settings()));
        let (dc, ic) = step(&oc).expect("Clarabel solves");
        let (ds, is) = step(&os).unwrap_or_else(|| panic!("the structured QP: {os:?}"));
        let dd = dc
            .iter()
            .zip(ds)
            .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
        let sc = dc.iter().fold(1.0f64, |a, x| a.max(x.abs()));
        // REF2=t: a second Clarabel at reference tolerance t beside the first
        if let Some(t) = std::env::var("REF2")
            .ok()
            .and_then(|t| t.parse::<f64>().ok())
        {
            let mut c2 = QpSubproblem::new(nlp, &v.pattern, false, 0.0).expect("Clarabel QP");
            c2.set_reference_accuracy(t);
            let o2 = c2.solve(nlp, &v.g, &v.c, &v.jac, &v.h, reg);
            let (d2, _) = step(&o2).expect("Clarabel solves");
            let dd = dc
                .iter()
                .zip(d2)
                .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
            println!(
                "  Clarabel at reference tolerance {t:e}: its step {dd:.1e} from the first's; KKT {:?}",
                kkt(nlp, &v, reg, d2, lambda(&o2))
            );
        }
        let ri = oi.as_ref().map(|o| o.iterations).unwrap_or(0);
        println!(
            "{bench} {} N={n} {label} QP ({} vars, {} stages, ns {} nu {} (reduced), {} global rows): structured {:.3} ms ({is} its; interior point alone {:.3} ms, {:.3} ms per iteration), Clarabel {:.3} ms ({ic} its); |dd|/max(1,|d|) {:.1e}",
            scheme.name(),
            x.len(),
            reduced.stages.len(),
            reduced.stages[1].ns,
            reduced.stages[1].nu,
            reduced.global.len(),
            ts * 1e3,
            ti * 1e3,
            ti * 1e3 / f64::from(ri.max(1)),
            tc * 1e3,
            dd / sc
        );
        println!(
            "  KKT (stationarity, violation, complementarity): Clarabel {:?}, structured {:?}",
            kkt(nlp, &v, reg, dc, lambda(&oc)),
            kkt(nlp, &v, reg, ds, lambda(&os))
        );
        if label == "last" {
            if let Ok(path) = std::env::var("EXPORT") {
                let (tr, sol) = best_of(repeats, || ipm::solve_reduced(&reduced, sq.settings()));
                let sol = sol.expect("the interior point solves the reduced QP");
                export(&reduced, &path, tr, &sol);
            }
        }
    }
}

/// Write the reduced QP `qp` as JSON to `path`, with our time (s),
/// iterations and solution.
fn export(qp: &StageQp, path: &str, seconds: f64, sol: &ipm::IpmSolution) {
    let mat = |m: &nalgebra::DMatrix<f64>| -> Vec<Vec<f64>> {
        (0..m.nrows())
            .map(|i| m.row(i).iter().copied().collect())
            .collect()
    };
    let vec = |v: &nalgebra::DVector<f64>| -> Vec<f64> { v.iter().copied().collect() };
    let stages: Vec<serde_json::Value> = qp
        .stages
        .iter()
        .map(|s| {
            serde_json::json!({
                "ns": s.ns, "nu": s.nu, "H": mat(&s.h), "q": vec(&s.q),
                "AB": mat(&s.dynamics), "c": vec(&s.dynamics_c),
                "D": mat(&s.ineq), "lo": vec(&s.lo), "hi": vec(&s.hi),
            })
        })
        .collect();
    let global: Vec<serde_json::Value> = qp
        .global
        .iter()
        .map(|g| {
            let terms: Vec<serde_json::Value> = g
                .terms
                .iter()
                .map(|(k, a)| serde_json::json!({"stage": k, "a": vec(a)}))
                .collect();
            serde_json::json!({"terms": terms, "lo": g.lo, "hi": g.hi})
        })
        .collect();
    let doc = serde_json::json!({
        "stages": stages, "global": global,
        "ours_ms": seconds * 1e3, "ours_iterations": sol.iterations,
        "ours_z": sol.z.iter().flat_map(|z| z.iter().copied()).collect::<Vec<f64>>(),
    });
    std::fs::write(path, doc.to_string()).expect("export written");
    println!("exported {path}");
}
