//! The finite-difference harness over `&dyn Nlp`: every NLP implementation
//! (the collocation NLP, the multi-scenario NLP, any new one) runs
//! [`check_all`] at points of its own choosing.  It checks the objective
//! gradient and the constraint Jacobian against central differences, the
//! Jacobian pattern (in range, no repeats, no missing nonzero), the rows
//! flagged linear, and the Hessian pattern's shape.

use swimleg::sqp::nlp::Nlp;

/// Finite-difference step.
pub const STEP: f64 = 1e-6;
/// Relative and absolute tolerances of finite-difference comparisons.
pub const RTOL: f64 = 1e-6;
/// Absolute tolerance of finite-difference comparisons.
pub const ATOL: f64 = 1e-6;

/// Number of constraint rows.
pub fn num_constraints(nlp: &dyn Nlp) -> usize {
    nlp.constraint_bounds().0.len()
}

/// `|an - num| <= atol + rtol max(|an|, |num|)`.
pub fn close(an: f64, num: f64, rtol: f64, atol: f64) -> bool {
    (an - num).abs() <= atol + rtol * an.abs().max(num.abs())
}

/// Fails with the first few mismatches, if any.
pub fn report(what: &str, case: &str, bad: &[String]) {
    assert!(
        bad.is_empty(),
        "{what} [{case}]: {} mismatches, first:\n  {}",
        bad.len(),
        bad.iter()
            .take(12)
            .cloned()
            .collect::<Vec<_>>()
            .join("\n  ")
    );
}

/// Constraint values.
pub fn constraints(nlp: &dyn Nlp, x: &[f64]) -> Vec<f64> {
    let mut c = vec![0.0; num_constraints(nlp)];
    nlp.constraints(x, &mut c);
    c
}

/// Objective gradient.
pub fn gradient(nlp: &dyn Nlp, x: &[f64]) -> Vec<f64> {
    let mut g = vec![0.0; nlp.num_vars()];
    nlp.gradient(x, &mut g);
    g
}

/// Central differences of a vector function: `out[col][row]`.
pub fn fd_columns(x: &[f64], f: impl Fn(&[f64]) -> Vec<f64>) -> Vec<Vec<f64>> {
    let mut xp = x.to_vec();
    (0..x.len())
        .map(|c| {
            xp[c] = x[c] + STEP;
            let fp = f(&xp);
            xp[c] = x[c] - STEP;
            let fm = f(&xp);
            xp[c] = x[c];
            fp.iter()
                .zip(&fm)
                .map(|(a, b)| (a - b) / (2.0 * STEP))
                .collect()
        })
        .collect()
}

/// The analytic constraint Jacobian, dense (`[row][col]`), from its pattern;
/// every value must be written.
pub fn dense_jacobian(nlp: &dyn Nlp, x: &[f64]) -> Vec<Vec<f64>> {
    let pat = nlp.jacobian_pattern();
    let mut vals = vec![f64::NAN; pat.len()];
    nlp.jacobian_values(x, &mut vals);
    let mut j = vec![vec![0.0; nlp.num_vars()]; num_constraints(nlp)];
    for (k, &(r, c)) in pat.iter().enumerate() {
        assert!(
            vals[k].is_finite(),
            "jacobian value {k} at ({r}, {c}) not written"
        );
        j[r][c] = vals[k];
    }
    j
}

/// `grad f + J^T lambda` from the gradient and the dense Jacobian.
pub fn lagrangian_gradient(nlp: &dyn Nlp, x: &[f64], lambda: &[f64]) -> Vec<f64> {
    let mut g = gradient(nlp, x);
    for (r, row) in dense_jacobian(nlp, x).iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            g[c] += lambda[r] * v;
        }
    }
    g
}

/// The objective gradient against central differences.
pub fn check_gradient(nlp: &dyn Nlp, x: &[f64], case: &str) {
    let g = gradient(nlp, x);
    let fd = fd_columns(x, |x| vec![nlp.objective(x)]);
    let mut bad = Vec::new();
    for (c, col) in fd.iter().enumerate() {
        if !close(g[c], col[0], RTOL, ATOL) {
            bad.push(format!(
                "df/dx[{c}]: analytic {:.10e}, fd {:.10e}",
                g[c], col[0]
            ));
        }
    }
    report("objective gradient", case, &bad);
}

/// The Jacobian pattern (in range, no repeats, every nonzero of the
/// differences in it) and its values against central differences.
pub fn check_jacobian(nlp: &dyn Nlp, x: &[f64], case: &str) {
    let m = num_constraints(nlp);
    let mut seen = std::collections::HashSet::new();
    for &(r, c) in nlp.jacobian_pattern() {
        assert!(
            r < m && c < nlp.num_vars(),
            "[{case}] pattern entry ({r}, {c}) out of range"
        );
        assert!(
            seen.insert((r, c)),
            "[{case}] pattern entry ({r}, {c}) repeated"
        );
    }
    let ja = dense_jacobian(nlp, x);
    let fd = fd_columns(x, |x| constraints(nlp, x));
    let (mut bad, mut missing) = (Vec::new(), Vec::new());
    for (c, col) in fd.iter().enumerate() {
        for (r, &num) in col.iter().enumerate() {
            let an = ja[r][c];
            if !close(an, num, RTOL, ATOL) {
                bad.push(format!(
                    "d c[{r}] / d x[{c}]: analytic {an:.10e}, fd {num:.10e}"
                ));
            }
            if num.abs() > 1e-7 && !seen.contains(&(r, c)) {
                missing.push(format!("({r}, {c}) fd {num:.3e} not in the pattern"));
            }
        }
    }
    report("constraint Jacobian", case, &bad);
    report("Jacobian pattern (missing nonzeros)", case, &missing);
}

/// Rows flagged linear: `c(x + d) - c(x) = J d` to round-off.
pub fn check_linear_rows(nlp: &dyn Nlp, x: &[f64], d: &[f64], case: &str) {
    let xd: Vec<f64> = x.iter().zip(d).map(|(a, b)| a + b).collect();
    let (c0, c1) = (constraints(nlp, x), constraints(nlp, &xd));
    let ja = dense_jacobian(nlp, x);
    let mut bad = Vec::new();
    for r in (0..num_constraints(nlp)).filter(|&r| nlp.is_linear_row(r)) {
        let jd: f64 = ja[r].iter().zip(d).map(|(a, b)| a * b).sum();
        if !close(jd, c1[r] - c0[r], 1e-12, 1e-10) {
            bad.push(format!(
                "row {r}: J d = {jd:.12e}, c(x+d) - c(x) = {:.12e}",
                c1[r] - c0[r]
            ));
        }
    }
    report("linear rows", case, &bad);
}

/// The Hessian pattern: upper triangle, in range, no repeats, every diagonal.
pub fn check_hessian_pattern(nlp: &dyn Nlp, case: &str) {
    let n = nlp.num_vars();
    let mut seen = std::collections::HashSet::new();
    for &(r, c) in nlp.hessian_pattern() {
        assert!(
            r <= c && c < n,
            "[{case}] hessian entry ({r}, {c}) not upper / in range"
        );
        assert!(
            seen.insert((r, c)),
            "[{case}] hessian entry ({r}, {c}) repeated"
        );
    }
    for i in 0..n {
        assert!(
            seen.contains(&(i, i)),
            "[{case}] diagonal ({i}, {i}) missing"
        );
    }
}

/// Everything above at `x`, linear rows along the step `d`.
pub fn check_all(nlp: &dyn Nlp, x: &[f64], d: &[f64], case: &str) {
    assert_eq!(x.len(), nlp.num_vars(), "[{case}] point size");
    check_gradient(nlp, x, case);
    check_jacobian(nlp, x, case);
    check_linear_rows(nlp, x, d, case);
    check_hessian_pattern(nlp, case);
}
