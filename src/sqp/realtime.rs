//! The real-time iteration (Diehl, Bock and Schloeder 2005): a few full
//! SQP steps warm-started from a previous solution (its point and
//! multipliers) of a changed problem, for re-planning (a changed target,
//! limit or frequency, a shifted cycle). Each iteration solves one QP, by
//! the working-set Newton step on the exact Hessian when the previous
//! multipliers' working set solves it, else by Clarabel
//! ([`super::solve_from`]); the step is taken whole
//! ([`SqpSettings::full_steps`]): from a solution of a nearby problem the
//! line search's cuts only slow the Newton steps down (measured in
//! docs/optimiser.md). The status stays honest: `converged` only when the
//! KKT test passes within the QPs given, else `max_iterations` with the
//! message "not converged after k QPs".

use super::nlp::Nlp;
use super::{solve_from, SqpResult, SqpSettings, SqpStatus};

/// At most `max_qps` full SQP steps on `nlp` from `x0` and the multipliers
/// `lambda0` (none: the first QP finds them). `s` gives the tolerances and
/// every other setting; its iteration limit becomes `max_qps` and its steps
/// full ones.
pub fn real_time_iteration(
    nlp: &dyn Nlp,
    x0: Vec<f64>,
    lambda0: Option<Vec<f64>>,
    s: &SqpSettings,
    max_qps: usize,
) -> SqpResult {
    let settings = SqpSettings {
        max_iterations: max_qps,
        full_steps: true,
        ..*s
    };
    let mut r = solve_from(nlp, x0, lambda0, &settings);
    if r.status == SqpStatus::MaxIterations {
        r.message = format!(
            "not converged after {} QPs (violation {:.1e}, dual residual {:.1e})",
            r.iterations, r.violation, r.dual_residual
        );
    }
    r
}
