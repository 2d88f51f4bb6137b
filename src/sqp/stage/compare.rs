//! Two solutions of one QP compared (the structured QP against Clarabel,
//! [`super::super::SqpSettings::check_structured_qps`]).

use super::super::nlp::Nlp;
use super::form::QpValues;
use serde::Serialize;

/// The largest differences between two solvers' solutions over the QPs
/// compared (both solved at the tight gap tolerance), each relative to
/// `max(1, |reference|)` (the reference is Clarabel's); and the time of
/// each solver at the SQP's own tolerance.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct QpComparison {
    /// QPs compared.
    pub qps: usize,
    /// QPs one of the comparison's solves failed on (not compared).
    pub failures: usize,
    /// Step, max norm.
    pub step: f64,
    /// QPs whose steps agree to [`STEP_AGREEMENT`].
    pub steps_agreeing: usize,
    /// Objective `1/2 d'Hd + g'd`.
    pub objective: f64,
    /// Multipliers, max norm.
    pub multipliers: f64,
    /// `J' lambda` (the multipliers' force on the variables, unique where
    /// dependent rows leave the multipliers themselves free), max norm.
    pub jt_lambda: f64,
    /// Wall time of the structured solves of these QPs (s).
    pub structured_seconds: f64,
    /// Wall time of Clarabel's solves of the same QPs (s).
    pub clarabel_seconds: f64,
}

/// The relative step difference two solutions agree to in
/// [`QpComparison::steps_agreeing`] (issue 34's criterion).
pub const STEP_AGREEMENT: f64 = 1e-8;

fn inf(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

fn rel_diff(a: &[f64], b: &[f64]) -> f64 {
    let d = a
        .iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    d / inf(b).max(1.0)
}

/// The QP objective at `d` (Hessian values `v.hess` in `pattern`).
pub fn objective(pattern: &[(usize, usize)], v: &QpValues, d: &[f64]) -> f64 {
    let mut f: f64 = d
        .iter()
        .zip(v.g)
        .map(|(di, gi)| gi * di + 0.5 * v.reg * di * di)
        .sum();
    for (e, &(i, j)) in pattern.iter().enumerate() {
        f += if i == j {
            0.5 * v.hess[e] * d[i] * d[i]
        } else {
            v.hess[e] * d[i] * d[j]
        };
    }
    f
}

/// `J' lambda`.
fn jt(nlp: &dyn Nlp, jac: &[f64], lambda: &[f64]) -> Vec<f64> {
    let mut r = vec![0.0; nlp.num_vars()];
    for (k, &(row, col)) in nlp.jacobian_pattern().iter().enumerate() {
        r[col] += jac[k] * lambda[row];
    }
    r
}

impl QpComparison {
    /// Mean time per QP `(structured, Clarabel)` (s).
    pub fn seconds_per_qp(&self) -> (f64, f64) {
        let n = self.qps.max(1) as f64;
        (self.structured_seconds / n, self.clarabel_seconds / n)
    }

    /// Add the comparison of `ours` against `reference` (each `(d, lambda)`).
    pub fn add(
        &mut self,
        nlp: &dyn Nlp,
        pattern: &[(usize, usize)],
        v: &QpValues,
        ours: (&[f64], &[f64]),
        reference: (&[f64], &[f64]),
    ) {
        let (fo, fr) = (
            objective(pattern, v, ours.0),
            objective(pattern, v, reference.0),
        );
        let jo = jt(nlp, v.jac, ours.1);
        let jr = jt(nlp, v.jac, reference.1);
        self.qps += 1;
        let step = rel_diff(ours.0, reference.0);
        self.step = self.step.max(step);
        self.steps_agreeing += usize::from(step <= STEP_AGREEMENT);
        self.objective = self.objective.max((fo - fr).abs() / fr.abs().max(1.0));
        self.multipliers = self.multipliers.max(rel_diff(ours.1, reference.1));
        self.jt_lambda = self.jt_lambda.max(rel_diff(&jo, &jr));
    }
}
