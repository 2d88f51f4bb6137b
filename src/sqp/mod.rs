//! A line-search SQP on Clarabel, with a Newton phase on the working set.
//!
//! Each iteration takes one of three steps ([`StepKind`]):
//!
//! - **Newton** ([`eqp`]): once a QP has named the active inequality rows,
//!   the equality-constrained QP on that working set with the exact
//!   Lagrangian Hessian and IPOPT's inertia correction, one sparse LDL^T
//!   factorisation. It is kept only if it solves the full QP (inactive rows
//!   satisfied, active multipliers of the right sign) and the line search
//!   takes it whole (or with a second-order correction); this is what
//!   converges fast near a solution.
//! - **QP**: otherwise a convex QP (the problem's Hessian model, by default
//!   Gauss-Newton; linearised constraints) on Clarabel, whose pattern is
//!   fixed and whose data are updated in place; its multipliers give the
//!   next working set.
//! - **Elastic** ([`restoration`]): when the QP is infeasible (or Clarabel
//!   cannot finish it), the elastic QP; stalled elastic steps end as
//!   infeasible.
//!
//! Globalisation ([`linesearch`]): the l1 merit function with a
//! non-monotone Armijo test and one second-order correction against the
//! Maratos effect. Termination ([`termination`]): IPOPT's scaled KKT test.
//! Every tuning constant is a field of [`SqpSettings`] or a named constant.
//! Measurements: docs/tuning.md.
//!
//! The numerical base: imports nothing else of the crate (the problem is an
//! [`nlp::Nlp`]).

pub mod augmented;
pub mod eqp;
pub mod linesearch;
pub mod nlp;
pub mod qp;
pub mod realtime;
pub mod restoration;
pub mod stage;
pub mod termination;

use augmented::AugmentedHessian;
use eqp::{
    changed_rows, linearised, Bound, EqpSolver, InertiaSettings, PointValues, QpCheck,
    Regularization,
};
use linesearch::{LineSearchSettings, Merit, MeritModel, Trial};
use nlp::{HessianModel, Nlp};
use qp::{QpOutcome, QpSubproblem};
use restoration::{InfeasibilityMonitor, RestorationSettings};
use serde::{Deserialize, Serialize};
use stage::{QpComparison, QpValues, StageSubproblem};
use std::time::Instant;
pub use termination::{inf_norm, violation};
use termination::{KktResiduals, TerminationSettings};

/// Largest constraint violation (max norm) at which the QPs are solved to
/// [`qp::GAP_TOL_DEFAULT`]; above it, to [`qp::GAP_TOL_FAR`] (the default
/// of [`SqpSettings::far_violation`]).
pub const FAR_VIOLATION: f64 = 1e-4;

/// Tolerance of the Newton step's QP-solution test per unit of violation
/// (at least [`SqpSettings::tol_primal`]).
pub const NEWTON_TOL_PER_VIOLATION: f64 = 1e-3;

/// Smallest last-step length the Newton step's length limit is measured from.
pub const MIN_REFERENCE_STEP: f64 = 1e-3;

/// Factor on the proximal term after a full step (down to its floor).
pub const REGULARIZATION_SHRINK: f64 = 0.1;

/// Factor on the proximal term after a short step (up to its maximum).
pub const REGULARIZATION_GROW: f64 = 10.0;

/// SQP settings: tolerances, the Hessian model, and every tuning constant.
/// Measurements behind the defaults: docs/tuning.md.
#[derive(Debug, Clone, Copy)]
pub struct SqpSettings {
    /// Iteration limit. Default 200.
    pub max_iterations: usize,
    /// Largest constraint violation accepted at a solution. Default 1e-8.
    pub tol_primal: f64,
    /// Largest scaled Lagrangian-gradient entry accepted at a solution. Default 1e-6.
    pub tol_dual: f64,
    /// Largest scaled complementarity residual accepted at a solution. Default 1e-8.
    pub tol_complementarity: f64,
    /// IPOPT's `s_max` of the dual and complementarity scaling. Default 100.
    pub kkt_scaling: f64,
    /// Hessian model of the (interior-point) QP step. Default Gauss-Newton.
    pub hessian: HessianModel,
    /// Newton steps on the working set with the exact Hessian ([`eqp`]). Default on.
    pub newton: bool,
    /// Newton steps are tried while the violation is below this. Default 10.
    pub newton_max_violation: f64,
    /// Working-set updates a Newton step may make before it is taken or the QP decides.
    /// Default 4.
    pub newton_passes: usize,
    /// Largest fraction of the working rows a Newton step's first update may change
    /// above [`Self::newton_inexact_violation`]. Default 0.03.
    pub newton_first_update_limit: f64,
    /// Violation below which a Newton step short of the QP's solution may be taken.
    /// Default 1 (0: never).
    pub newton_inexact_violation: f64,
    /// Shortest Newton step length the line search may backtrack to. Default 0.1.
    pub newton_min_step: f64,
    /// Longest Newton step as a multiple of the last accepted step's length. Default 10.
    pub newton_max_growth: f64,
    /// Widening of that multiple for each consecutive Newton step refused as too long.
    /// Default 2.
    pub newton_growth_widening: f64,
    /// Newton iterations without a new best KKT error before a QP step is forced.
    /// Default 8.
    pub newton_stall: usize,
    /// Multiplier threshold of the QP's working set, relative to `max(1, ||lambda||_inf)`.
    /// Default 1e-6.
    pub active_threshold: f64,
    /// Inertia correction of the Newton step. Default [`InertiaSettings::default`].
    pub inertia: InertiaSettings,
    /// Proximal regularisation added to the QP Hessian diagonal (its floor). Default 1e-8.
    pub regularization: f64,
    /// Largest adaptive proximal term while steps are cut short. Default 1e4.
    pub regularization_max: f64,
    /// The proximal term jumps to at least this after a short step. Default 1e-4.
    pub regularization_short: f64,
    /// A step shorter than this fraction counts as short. Default 0.25.
    pub short_step: f64,
    /// Violation above which QPs are solved loosely. Default [`FAR_VIOLATION`] (1e-4).
    pub far_violation: f64,
    /// QP duality-gap tolerances: far from feasibility, near it, after a failed line search.
    /// Default `[1e-4, 1e-8, 1e-10]` ([`qp::GAP_TOL_FAR`], [`qp::GAP_TOL_DEFAULT`],
    /// [`qp::GAP_TOL_TIGHT`]).
    pub gap_tol: [f64; 3],
    /// Line search constants. Default [`LineSearchSettings::default`].
    pub line_search: LineSearchSettings,
    /// Elastic mode and infeasibility test constants. Default [`RestorationSettings::default`].
    pub restoration: RestorationSettings,
    /// Solver of the plain QPs where the NLP has a stage structure
    /// ([`Nlp::stage_structure`]); Clarabel solves the rest, the elastic
    /// QPs and any structured QP that fails. Default [`QpSolver::Clarabel`].
    pub qp_solver: QpSolver,
    /// Take every step whole, without the line search: the real-time
    /// iteration's full steps ([`realtime`]), which start at a solution of
    /// a nearby problem, where the full step is the one that converges.
    /// Default off.
    pub full_steps: bool,
    /// Solve every structured QP by Clarabel too and record the largest
    /// differences ([`SqpResult::qp`]); for tests. Default off.
    pub check_structured_qps: bool,
}

/// Solver of the SQP's plain QPs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QpSolver {
    /// Clarabel (sparse interior point) for every QP; the default.
    #[default]
    Clarabel,
    /// The stage-structured interior point ([`stage`], a Riccati
    /// recursion) where the NLP has a stage structure.
    Structured,
}

/// Which QP solvers an SQP run used.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct QpUse {
    /// The plain QPs' solver: `structured` where the NLP has a stage
    /// structure and the setting asks for it, else `clarabel`.
    pub solver: QpSolver,
    /// Plain QPs (and corrections) the structured QP solved.
    pub structured_qps: usize,
    /// QPs Clarabel solved (plain, elastic, and fallbacks).
    pub clarabel_qps: usize,
    /// Structured QPs that failed and went to Clarabel.
    pub fallbacks: usize,
    /// The comparison against Clarabel, when asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub check: Option<QpComparison>,
}

impl Default for SqpSettings {
    fn default() -> Self {
        Self {
            max_iterations: 200,
            tol_primal: 1e-8,
            tol_dual: 1e-6,
            tol_complementarity: 1e-8,
            kkt_scaling: 100.0,
            hessian: HessianModel::GaussNewton,
            newton: true,
            newton_max_violation: 10.0,
            newton_passes: 4,
            newton_first_update_limit: 0.03,
            newton_inexact_violation: 1.0,
            newton_min_step: 0.1,
            newton_max_growth: 10.0,
            newton_growth_widening: 2.0,
            newton_stall: 8,
            active_threshold: 1e-6,
            inertia: InertiaSettings::default(),
            regularization: 1e-8,
            regularization_max: 1e4,
            regularization_short: 1e-4,
            short_step: 0.25,
            far_violation: FAR_VIOLATION,
            gap_tol: [qp::GAP_TOL_FAR, qp::GAP_TOL_DEFAULT, qp::GAP_TOL_TIGHT],
            line_search: LineSearchSettings::default(),
            restoration: RestorationSettings::default(),
            qp_solver: QpSolver::default(),
            full_steps: false,
            check_structured_qps: false,
        }
    }
}

impl SqpSettings {
    /// The KKT test these settings define.
    pub fn termination(&self) -> TerminationSettings {
        TerminationSettings {
            tol_primal: self.tol_primal,
            tol_dual: self.tol_dual,
            tol_complementarity: self.tol_complementarity,
            s_max: self.kkt_scaling,
        }
    }
}

/// How the SQP ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SqpStatus {
    /// KKT residuals below tolerance.
    Converged,
    /// Iteration limit reached first.
    MaxIterations,
    /// The constraints could not be satisfied (locally).
    Infeasible,
    /// Line search or QP failure.
    Failed,
}

impl SqpStatus {
    /// The contract's status string.
    pub fn as_str(self) -> &'static str {
        match self {
            SqpStatus::Converged => "converged",
            SqpStatus::MaxIterations => "max_iterations",
            SqpStatus::Infeasible => "infeasible",
            SqpStatus::Failed => "failed",
        }
    }
}

impl std::fmt::Display for SqpStatus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.as_str())
    }
}

/// Which subproblem gave a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StepKind {
    /// Working-set Newton step (exact Hessian, one factorisation).
    Newton,
    /// Interior-point QP (Clarabel) with the Hessian model.
    Qp,
    /// Elastic QP (restoration).
    Elastic,
}

/// What became of an iteration's working-set Newton step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum NewtonOutcome {
    /// Not tried: Newton steps off, no working set yet, the violation above
    /// [`SqpSettings::newton_max_violation`], or the watchdog's QP step.
    NotTried,
    /// Taken: it solves the QP on the exact Hessian.
    Solution,
    /// Taken short of the QP's solution (the working-set updates ran out).
    Inexact,
    /// The working-set solve failed: no Hessian shift up to its limit gave
    /// the KKT matrix the right inertia (or the matrix's pattern could not
    /// be factorised).
    Inertia,
    /// The step misses its own working rows (dependent, inconsistent rows).
    Inconsistent,
    /// The working set did not settle where only the QP's solution may be
    /// taken (violation above [`SqpSettings::newton_inexact_violation`]).
    Unsettled,
    /// A step short of the QP's solution, longer than
    /// [`SqpSettings::newton_max_growth`] (widened by
    /// [`SqpSettings::newton_growth_widening`]) allows.
    TooLong,
    /// The line search refused it.
    LineSearch,
}

/// What an iteration's record needs from before its step: what became of
/// the Newton step, and the working-set factorisation count at its start.
#[derive(Debug, Clone, Copy)]
struct IterationWork {
    newton: NewtonOutcome,
    factorizations_at_start: u64,
}

/// One iteration of the history.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct IterationRecord {
    /// Iteration number (1-based).
    pub iteration: usize,
    /// Objective after the step.
    pub objective: f64,
    /// Largest constraint violation after the step.
    pub violation: f64,
    /// Scaled dual residual after the step.
    pub dual_residual: f64,
    /// Accepted step length alpha.
    pub step: f64,
    /// Infinity norm of the step.
    pub step_norm: f64,
    /// Clarabel iterations of the iteration's QP and of its second-order
    /// correction (0 for a Newton step).
    pub qp_iterations: u32,
    /// Whether the elastic QP was used.
    pub elastic: bool,
    /// Which subproblem gave the step.
    pub kind: StepKind,
    /// What became of the Newton step (taken, or why not).
    pub newton: NewtonOutcome,
    /// Working-set KKT factorisations of the iteration (Newton attempts and
    /// their second-order corrections, taken or not); with `qp_iterations`
    /// (one factorisation each) the iteration's linear-algebra work.
    pub newton_factorizations: u64,
}

/// KKT factorisations of a history: the QPs' interior-point iterations
/// and the working-set factorisations (the unit of work an interior-point
/// NLP solver spends one of per iteration). Not counted: the iterations of
/// a plain QP that failed before its elastic one, and of iterations whose
/// line search failed (they leave no record).
pub fn factorizations(history: &[IterationRecord]) -> u64 {
    history
        .iter()
        .map(|h| u64::from(h.qp_iterations) + h.newton_factorizations)
        .sum()
}

/// What the SQP returns.
#[derive(Debug, Clone)]
pub struct SqpResult {
    /// Final iterate.
    pub x: Vec<f64>,
    /// Final multipliers.
    pub lambda: Vec<f64>,
    /// Status.
    pub status: SqpStatus,
    /// Explanation when not converged.
    pub message: String,
    /// SQP iterations done.
    pub iterations: usize,
    /// Objective at `x`.
    pub objective: f64,
    /// Largest constraint violation at `x`.
    pub violation: f64,
    /// Scaled dual residual at `x`.
    pub dual_residual: f64,
    /// Per-iteration history.
    pub history: Vec<IterationRecord>,
    /// Wall time (s).
    pub seconds: f64,
    /// Where the wall time went: the QP and working-set solves.
    pub phase_seconds: PhaseSeconds,
    /// Which QP solvers were used.
    pub qp: QpUse,
}

/// Wall time (s) of the solves inside an SQP run: the rest of
/// [`SqpResult::seconds`] is evaluation, line search and bookkeeping.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PhaseSeconds {
    /// Clarabel's QP solves (steps, elastic steps, second-order
    /// corrections), with their set-up.
    pub qp: f64,
    /// The working-set KKT solves (Newton steps and their corrections).
    pub working_set: f64,
}

/// Run `f`, adding its wall time to `total`.
fn timed<T>(total: &mut f64, f: impl FnOnce() -> T) -> T {
    let start = Instant::now();
    let out = f();
    *total += start.elapsed().as_secs_f64();
    out
}

/// Evaluations at one point.
struct Eval {
    f: f64,
    g: Vec<f64>,
    c: Vec<f64>,
    jac: Vec<f64>,
}

/// Objective and constraint values at `x` (what a line-search trial needs);
/// gradient and Jacobian stay empty until [`complete`].
fn evaluate_values(nlp: &dyn Nlp, x: &[f64], m: usize) -> Eval {
    let mut e = Eval {
        f: nlp.objective(x),
        g: Vec::new(),
        c: vec![0.0; m],
        jac: Vec::new(),
    };
    nlp.constraints(x, &mut e.c);
    e
}

/// Add the gradient and Jacobian at `x` (once, for an accepted point).
fn complete(nlp: &dyn Nlp, x: &[f64], e: &mut Eval) {
    e.g = vec![0.0; x.len()];
    e.jac = vec![0.0; nlp.jacobian_pattern().len()];
    nlp.gradient(x, &mut e.g);
    nlp.jacobian_values(x, &mut e.jac);
}

/// A step proposed by one of the subproblems.
struct Step {
    d: Vec<f64>,
    lambda: Vec<f64>,
    kind: StepKind,
    qp_iterations: u32,
    /// Elastic slack left in the linearisation (0 unless elastic).
    slack: f64,
    /// Whether the step solves its QP (false for a Newton step taken
    /// before the working-set updates found the QP's solution).
    solves_qp: bool,
}

/// Where a Newton step's working-set passes ended.
struct Passes {
    /// The last working-set step.
    step: eqp::EqpStep,
    /// Its working set.
    rows: Vec<(usize, Bound)>,
    /// Whether it solves the QP.
    solution: bool,
}

/// A point the line search accepted.
struct Accepted {
    x: Vec<f64>,
    e: Eval,
    alpha: f64,
    step_norm: f64,
}

/// How an iteration ended.
enum Flow {
    Continue,
    Stop(SqpStatus, String, usize),
}

/// The SQP's state between iterations.
struct Solver<'a> {
    nlp: &'a dyn Nlp,
    s: SqpSettings,
    l: Vec<f64>,
    u: Vec<f64>,
    x: Vec<f64>,
    lambda: Vec<f64>,
    e: Eval,
    /// Hessian values in the NLP pattern under the QP's model.
    hess: Vec<f64>,
    /// Exact Hessian values (Newton steps).
    hess_exact: Vec<f64>,
    qp_hess: Vec<f64>,
    support: Vec<usize>,
    qp_pattern: Vec<(usize, usize)>,
    augmented: Option<AugmentedHessian>,
    qp: QpSubproblem,
    /// The structured QP, where the NLP has a stage structure (and the
    /// settings ask for it).
    stage_qp: Option<StageSubproblem>,
    qp_use: QpUse,
    /// Clarabel at [`qp::REFERENCE_TOL`], the reference of
    /// [`SqpSettings::check_structured_qps`].
    reference_qp: Option<QpSubproblem>,
    /// The plain QPs' current duality-gap tolerance.
    gap_tol: f64,
    elastic_qp: Option<QpSubproblem>,
    eqp: EqpSolver,
    working: Option<Vec<(usize, Bound)>>,
    merit: Merit,
    monitor: InfeasibilityMonitor,
    /// Adaptive proximal term (Levenberg-Marquardt-like).
    reg: f64,
    tight_qps: bool,
    /// The smallest KKT error of the iterates so far, and the Newton
    /// iterations since it last fell ([`SqpSettings::newton_stall`]).
    best_kkt: f64,
    newton_stalled: usize,
    /// Clarabel iterations of the current iteration's second-order correction.
    correction_qp_iterations: u32,
    history: Vec<IterationRecord>,
    start: Instant,
    /// Wall time of the Clarabel QP solves so far (s).
    qp_seconds: f64,
}

/// Solve the NLP from `x0`.
pub fn solve(nlp: &dyn Nlp, x0: Vec<f64>, s: &SqpSettings) -> SqpResult {
    solve_from(nlp, x0, None, s)
}

/// Solve the NLP from `x0` and, when given, the multipliers `lambda0`
/// (one per constraint row, as [`SqpResult::lambda`] returns them): a warm
/// start. The multipliers name the first working set, so that a start
/// near a solution begins with a Newton step; a start that already passes
/// the KKT test returns at once, converged after 0 iterations.
pub fn solve_from(
    nlp: &dyn Nlp,
    x0: Vec<f64>,
    lambda0: Option<Vec<f64>>,
    s: &SqpSettings,
) -> SqpResult {
    let mut sv = match Solver::new(nlp, x0, *s) {
        Ok(sv) => sv,
        Err(r) => return *r,
    };
    if let Some(lambda) = lambda0 {
        let m = sv.l.len();
        if lambda.len() != m {
            let msg = format!(
                "{} warm-start multipliers for {m} constraint rows",
                lambda.len()
            );
            return sv.finish(SqpStatus::Failed, msg, 0);
        }
        if sv.warm_start(lambda) {
            return sv.finish(SqpStatus::Converged, String::new(), 0);
        }
    }
    for it in 1..=s.max_iterations {
        if let Flow::Stop(status, msg, done) = sv.iterate(it) {
            return sv.finish(status, msg, done);
        }
    }
    let it = s.max_iterations;
    sv.finish(
        SqpStatus::MaxIterations,
        format!("iteration limit {it} reached"),
        it,
    )
}

impl QpUse {
    /// Clarabel for every QP, none solved yet.
    fn clarabel() -> Self {
        Self {
            solver: QpSolver::Clarabel,
            structured_qps: 0,
            clarabel_qps: 0,
            fallbacks: 0,
            check: None,
        }
    }
}

/// The structured QP of an NLP with a stage structure, when the settings
/// ask for it and the QP's Hessian pattern keeps to the stages (not the
/// augmented exact Hessian's).
fn stage_subproblem(
    nlp: &dyn Nlp,
    s: &SqpSettings,
    augmented: bool,
    pattern: &[(usize, usize)],
) -> Option<StageSubproblem> {
    if s.qp_solver != QpSolver::Structured || augmented {
        return None;
    }
    let st = nlp.stage_structure()?;
    StageSubproblem::new(nlp, &st, pattern).ok()
}

impl<'a> Solver<'a> {
    fn new(nlp: &'a dyn Nlp, x0: Vec<f64>, s: SqpSettings) -> Result<Self, Box<SqpResult>> {
        let start = Instant::now();
        let (l, u) = nlp.constraint_bounds();
        let (l, u) = (l.to_vec(), u.to_vec());
        let m = l.len();
        let mut e = evaluate_values(nlp, &x0, m);
        complete(nlp, &x0, &mut e);
        let augmented = (s.hessian == HessianModel::Exact).then(|| AugmentedHessian::new(nlp));
        // the entries the model can fill (all, for the augmented Hessian)
        let support = nlp.hessian_support(s.hessian);
        let qp_pattern: Vec<(usize, usize)> = match &augmented {
            Some(a) => a.pattern.clone(),
            None => support.iter().map(|&k| nlp.hessian_pattern()[k]).collect(),
        };
        // rows far from their bounds at x0 stay out of the QP until a step
        // reaches them (the QP's solution is the same)
        let qp = match QpSubproblem::relaxed(nlp, &qp_pattern, &e.c) {
            Ok(q) => q,
            Err(msg) => {
                return Err(Box::new(SqpResult {
                    x: x0,
                    lambda: vec![0.0; m],
                    status: SqpStatus::Failed,
                    message: msg,
                    iterations: 0,
                    objective: e.f,
                    violation: violation(&e.c, &l, &u).1,
                    dual_residual: f64::INFINITY,
                    history: Vec::new(),
                    seconds: start.elapsed().as_secs_f64(),
                    phase_seconds: PhaseSeconds::default(),
                    qp: QpUse::clarabel(),
                }))
            }
        };
        let stage_qp = stage_subproblem(nlp, &s, augmented.is_some(), &qp_pattern);
        let mut qp_use = QpUse::clarabel();
        let mut reference_qp = None;
        if stage_qp.is_some() {
            qp_use.solver = QpSolver::Structured;
            qp_use.check = s.check_structured_qps.then(QpComparison::default);
            if s.check_structured_qps {
                let mut r = QpSubproblem::relaxed(nlp, &qp_pattern, &e.c)
                    .expect("built as the plain QP just was");
                r.set_reference_accuracy(qp::REFERENCE_TOL);
                reference_qp = Some(r);
            }
        }
        let nh = nlp.hessian_pattern().len();
        Ok(Self {
            nlp,
            s,
            l,
            u,
            x: x0,
            lambda: vec![0.0; m],
            e,
            hess: vec![0.0; nh],
            hess_exact: vec![0.0; nh],
            qp_hess: vec![0.0; qp_pattern.len()],
            support,
            qp_pattern,
            augmented,
            qp,
            stage_qp,
            qp_use,
            reference_qp,
            gap_tol: qp::GAP_TOL_TIGHT,
            elastic_qp: None,
            eqp: EqpSolver::new(nlp, s.inertia),
            working: None,
            merit: Merit::new(s.line_search),
            monitor: InfeasibilityMonitor::new(s.restoration),
            reg: s.regularization,
            tight_qps: false,
            best_kkt: f64::INFINITY,
            newton_stalled: 0,
            correction_qp_iterations: 0,
            history: Vec::new(),
            start,
            qp_seconds: 0.0,
        })
    }

    /// Take the multipliers `lambda` and the working set they name (at
    /// the current point, as after a QP step of length 0); whether the
    /// point already passes the KKT test.
    fn warm_start(&mut self, lambda: Vec<f64>) -> bool {
        let thr = self.s.active_threshold * inf_norm(&lambda).max(1.0);
        self.working = Some(eqp::working_set(self.nlp, &lambda, &self.e.c, thr));
        self.lambda = lambda;
        self.s.termination().is_kkt_point(&self.kkt())
    }

    fn kkt(&self) -> KktResiduals {
        termination::kkt_residuals(
            self.nlp,
            &self.e.g,
            &self.e.c,
            &self.e.jac,
            &self.lambda,
            self.s.kkt_scaling,
        )
    }

    fn finish(self, status: SqpStatus, message: String, iterations: usize) -> SqpResult {
        let k = self.kkt();
        SqpResult {
            status,
            message,
            iterations,
            objective: self.e.f,
            violation: k.primal,
            dual_residual: k.dual,
            history: self.history,
            seconds: self.start.elapsed().as_secs_f64(),
            phase_seconds: PhaseSeconds {
                qp: self.qp_seconds,
                working_set: self.eqp.seconds,
            },
            qp: self.qp_use,
            x: self.x,
            lambda: self.lambda,
        }
    }

    /// One SQP iteration: a Newton step if one is taken whole, else a
    /// (possibly elastic) QP step with backtracking.
    fn iterate(&mut self, it: usize) -> Flow {
        let (v1, vmax) = violation(&self.e.c, &self.l, &self.u);
        let work = IterationWork {
            newton: NewtonOutcome::NotTried,
            factorizations_at_start: self.eqp.factorizations,
        };
        self.correction_qp_iterations = 0;
        let newton = if self.newton_stalled >= self.s.newton_stall {
            self.newton_stalled = 0;
            Err(NewtonOutcome::NotTried)
        } else {
            self.newton_step(vmax)
        };
        let newton = match newton {
            Ok(step) => {
                if let Some(acc) = self.line_search(&step, v1, vmax, self.s.newton_min_step) {
                    let newton = if step.solves_qp {
                        NewtonOutcome::Solution
                    } else {
                        NewtonOutcome::Inexact
                    };
                    return self.accept(it, step, acc, IterationWork { newton, ..work });
                }
                NewtonOutcome::LineSearch
            }
            Err(why) => why,
        };
        let work = IterationWork { newton, ..work };
        let step = match self.qp_step(vmax) {
            Ok(step) => step,
            Err(stop) => return stop.with_iterations(it - 1),
        };
        match self.line_search(&step, v1, vmax, self.s.line_search.min_step) {
            Some(acc) => self.accept(it, step, acc, work),
            None => self.line_search_failed(it, &step, vmax),
        }
    }

    /// The working-set Newton step, when a working set is known, the point
    /// is near feasibility and the step solves the full QP (or, below
    /// [`SqpSettings::newton_inexact_violation`], is the last of the
    /// working-set updates); otherwise why it is not taken. A QP solution
    /// longer than [`SqpSettings::newton_max_growth`] allows is shortened
    /// to that length; any other step that long is refused.
    fn newton_step(&mut self, vmax: f64) -> Result<Step, NewtonOutcome> {
        if !self.s.newton || vmax > self.s.newton_max_violation {
            return Err(NewtonOutcome::NotTried);
        }
        let max_norm = self.newton_max_norm();
        let rows = self.working.clone().ok_or(NewtonOutcome::NotTried)?;
        let nlp = self.nlp;
        nlp.hessian_values(
            &self.x,
            &self.lambda,
            HessianModel::Exact,
            &mut self.hess_exact,
        );
        let tol = self.s.tol_primal.max(NEWTON_TOL_PER_VIOLATION * vmax);
        // far from feasibility only a step that solves the QP is taken
        let solution_only = vmax >= self.s.newton_inexact_violation;
        let Passes {
            step: mut st,
            rows,
            solution,
        } = self.working_set_passes(rows, tol, solution_only)?;
        self.working = Some(rows);
        let norm = inf_norm(&st.d);
        if norm > max_norm {
            if !solution {
                return Err(NewtonOutcome::TooLong);
            }
            self.shorten(&mut st, max_norm / norm);
        }
        Ok(Step {
            d: st.d,
            lambda: st.lambda,
            kind: StepKind::Newton,
            qp_iterations: 0,
            slack: 0.0,
            solves_qp: solution,
        })
    }

    /// The working-set solves of one Newton step from `rows`, each pass
    /// updating the set, until the step solves the QP (to `tol`), the set
    /// cycles or [`SqpSettings::newton_passes`] run out: the last step, its
    /// working set and whether it solves the QP. With `solution_only`, a
    /// set that does not settle is an error.
    fn working_set_passes(
        &mut self,
        mut rows: Vec<(usize, Bound)>,
        tol: f64,
        solution_only: bool,
    ) -> Result<Passes, NewtonOutcome> {
        let nlp = self.nlp;
        let mut pass = 0;
        let mut solution = false;
        // once per Newton step: a working set whose step misses its rows is
        // solved again with the smaller regularisation of dependent rows
        let mut reg = Regularization::Usual;
        let at = PointValues {
            g: &self.e.g,
            c: &self.e.c,
            jac: &self.e.jac,
            hess: &self.hess_exact,
        };
        // the working sets of this step's passes so far
        let mut visited = vec![rows.clone()];
        let st = loop {
            let st = self
                .eqp
                .solve(nlp, &rows, &at, reg)
                .map_err(|_| NewtonOutcome::Inertia)?;
            match st.check_qp_solution(nlp, &rows, &self.e.c, &self.e.jac, tol) {
                QpCheck::Solution => {
                    solution = true;
                    break st;
                }
                QpCheck::Inconsistent if reg == Regularization::Usual => {
                    reg = Regularization::Dependent;
                    continue;
                }
                QpCheck::Inconsistent => return Err(NewtonOutcome::Inconsistent),
                QpCheck::Update(next) => {
                    if pass == 0
                        && solution_only
                        && changed_rows(&rows, &next) as f64
                            > self.s.newton_first_update_limit * rows.len() as f64
                    {
                        return Err(NewtonOutcome::Unsettled);
                    }
                    // an update back to a set already solved, from a step on
                    // a positive definite reduced Hessian: the updates would
                    // only alternate (a row whose multiplier has the wrong
                    // sign, and which the shifted step without it breaks),
                    // so hold this set and take its step as the last update
                    let cycle = visited.contains(&next);
                    if cycle && st.delta == 0.0 && !solution_only {
                        break st;
                    }
                    visited.push(next.clone());
                    rows = next;
                }
            }
            pass += 1;
            if pass >= self.s.newton_passes {
                if solution_only {
                    return Err(NewtonOutcome::Unsettled);
                }
                break st;
            }
        };
        Ok(Passes {
            step: st,
            rows,
            solution,
        })
    }

    /// The longest Newton step allowed ([`SqpSettings::newton_max_growth`]
    /// times the last step), widened once for each of the last iterations
    /// whose Newton step was refused as too long; the last step counts as
    /// at least [`MIN_REFERENCE_STEP`], so that a stalled iterate (steps at
    /// round-off) may still take a Newton step.
    fn newton_max_norm(&self) -> f64 {
        let refused = self
            .history
            .iter()
            .rev()
            .take_while(|h| h.newton == NewtonOutcome::TooLong)
            .count();
        let growth = self.s.newton_max_growth * self.s.newton_growth_widening.powi(refused as i32);
        self.history.last().map_or(f64::INFINITY, |h| {
            growth * h.step_norm.max(MIN_REFERENCE_STEP)
        })
    }

    /// Shorten a Newton step to the fraction `t` of itself, its multipliers
    /// moved the same fraction from the current ones.
    fn shorten(&self, st: &mut eqp::EqpStep, t: f64) {
        for v in st.d.iter_mut() {
            *v *= t;
        }
        for (lq, &lo) in st.lambda.iter_mut().zip(&self.lambda) {
            *lq = lo + t * (*lq - lo);
        }
    }

    /// QP Hessian values (in [`Self::qp_pattern`]) of the model at the
    /// current point. The augmented exact Hessian ([`augmented`]) falls
    /// back to Gauss-Newton where no `rho` makes it definite.
    fn model_hessian(&mut self) {
        let nlp = self.nlp;
        nlp.hessian_values(&self.x, &self.lambda, self.s.hessian, &mut self.hess);
        match self.augmented.as_mut() {
            Some(a) => {
                if !a.values(&self.hess, &self.e.jac, &mut self.qp_hess) {
                    let gn = HessianModel::GaussNewton;
                    nlp.hessian_values(&self.x, &self.lambda, gn, &mut self.hess);
                    a.unaugmented(&self.hess, &self.e.jac, &mut self.qp_hess);
                }
            }
            None => {
                for (v, &k) in self.qp_hess.iter_mut().zip(&self.support) {
                    *v = self.hess[k];
                }
            }
        }
    }

    fn gap_tolerance(&self, vmax: f64) -> f64 {
        let [far, near, tight] = self.s.gap_tol;
        if self.tight_qps {
            tight
        } else if vmax > self.s.far_violation {
            far
        } else {
            near
        }
    }

    /// The interior-point QP step, or the elastic one if the QP is
    /// infeasible or Clarabel cannot finish it.
    fn qp_step(&mut self, vmax: f64) -> Result<Step, Flow> {
        let fail = |msg: String| Flow::Stop(SqpStatus::Failed, msg, 0);
        self.model_hessian();
        let gap_tol = self.gap_tolerance(vmax);
        self.gap_tol = gap_tol;
        let nlp = self.nlp;
        self.qp.set_gap_tolerance(gap_tol);
        if let Some(sq) = self.stage_qp.as_mut() {
            sq.set_gap_tolerance(gap_tol);
        }
        let c = self.e.c.clone();
        let mut outcome = self.plain_qp(&c);
        let e = &self.e;
        let mut kind = StepKind::Qp;
        if matches!(outcome, QpOutcome::Infeasible | QpOutcome::Failed(_)) {
            self.qp_use.clarabel_qps += 1;
            kind = StepKind::Elastic;
            if self.elastic_qp.is_none() {
                let rho = self.monitor.elastic_rho(self.merit.mu);
                let q = QpSubproblem::new(nlp, &self.qp_pattern, true, rho).map_err(fail)?;
                self.elastic_qp = Some(q);
            }
            let elastic = self.elastic_qp.as_mut().expect("built");
            elastic.set_gap_tolerance(gap_tol);
            let (hess, reg) = (&self.qp_hess, self.reg);
            outcome = timed(&mut self.qp_seconds, || {
                elastic.solve(nlp, &e.g, &e.c, &e.jac, hess, reg)
            });
        }
        match outcome {
            QpOutcome::Solved {
                d,
                mut lambda,
                iterations,
                elastic_slack,
            } => {
                if let (Some(a), StepKind::Qp) = (&self.augmented, kind) {
                    a.true_multipliers(&mut lambda, &e.c, &self.l);
                }
                Ok(Step {
                    d,
                    lambda,
                    kind,
                    qp_iterations: iterations,
                    slack: elastic_slack,
                    solves_qp: true,
                })
            }
            QpOutcome::Infeasible => Err(Flow::Stop(SqpStatus::Infeasible, "the linearised constraints are infeasible, even with elastic slacks (check limits, torque bounds and boundary states)".into(), 0)),
            QpOutcome::Failed(msg) => Err(fail(format!("QP subproblem failed: {msg}"))),
        }
    }

    /// The plain QP at constraint values `c`: the structured QP where there
    /// is one (Clarabel if it fails), else Clarabel; with
    /// [`SqpSettings::check_structured_qps`] Clarabel's solution too, and
    /// the two compared.
    fn plain_qp(&mut self, c: &[f64]) -> QpOutcome {
        let nlp = self.nlp;
        let (e, hess, reg) = (&self.e, &self.qp_hess, self.reg);
        if let Some(sq) = self.stage_qp.as_mut() {
            let mut ours = 0.0;
            let out = timed(&mut ours, || sq.solve(nlp, &e.g, c, &e.jac, hess, reg));
            self.qp_seconds += ours;
            if matches!(out, QpOutcome::Solved { .. }) {
                self.qp_use.structured_qps += 1;
                if self.qp_use.check.is_some() {
                    self.check_against_clarabel(c, self.gap_tol, ours);
                }
                return out;
            }
            self.qp_use.fallbacks += 1;
        }
        self.qp_use.clarabel_qps += 1;
        let qp = &mut self.qp;
        timed(&mut self.qp_seconds, || {
            qp.solve(nlp, &e.g, c, &e.jac, hess, reg)
        })
    }

    /// Solve the plain QP at `c` by Clarabel too (outside the QP time) at
    /// the same gap tolerance `gap_tol`, for its time beside ours
    /// (`seconds`); then ours at [`qp::GAP_TOL_TIGHT`] and Clarabel at
    /// its reference accuracy ([`qp::REFERENCE_TOL`]), whose solutions
    /// are compared (at a looser tolerance each solver stops at its own
    /// point inside it, and Clarabel's own step moves by up to 1e-4
    /// between its SQP settings and the reference's).
    fn check_against_clarabel(&mut self, c: &[f64], gap_tol: f64, seconds: f64) {
        let nlp = self.nlp;
        let (e, hess, reg) = (&self.e, &self.qp_hess, self.reg);
        let (qp, sq) = (
            &mut self.qp,
            self.stage_qp.as_mut().expect("a structured QP"),
        );
        let mut theirs = 0.0;
        let timing = timed(&mut theirs, || qp.solve(nlp, &e.g, c, &e.jac, hess, reg));
        let rq = self.reference_qp.as_mut().expect("built with the check");
        let reference = rq.solve(nlp, &e.g, c, &e.jac, hess, reg);
        sq.set_gap_tolerance(qp::GAP_TOL_TIGHT);
        let ours = sq.solve(nlp, &e.g, c, &e.jac, hess, reg);
        sq.set_gap_tolerance(gap_tol);
        let Some(check) = self.qp_use.check.as_mut() else {
            return;
        };
        let (
            QpOutcome::Solved { .. },
            QpOutcome::Solved { d, lambda, .. },
            QpOutcome::Solved {
                d: dr, lambda: lr, ..
            },
        ) = (&timing, &ours, &reference)
        else {
            check.failures += 1;
            return;
        };
        let v = QpValues {
            g: &e.g,
            c,
            jac: &e.jac,
            hess,
            reg,
        };
        check.add(nlp, &self.qp_pattern, &v, (d, lambda), (dr, lr));
        check.structured_seconds += seconds;
        check.clarabel_seconds += theirs;
    }

    fn trial(&self, x: &[f64]) -> (Eval, Trial) {
        let et = evaluate_values(self.nlp, x, self.l.len());
        let (v1, vmax) = violation(&et.c, &self.l, &self.u);
        let t = Trial {
            phi: self.merit.value(et.f, v1),
            f: et.f,
            violation: vmax,
        };
        (et, t)
    }

    fn step_to(&self, d: &[f64], a: f64) -> Vec<f64> {
        self.x.iter().zip(d).map(|(xi, di)| xi + a * di).collect()
    }

    /// Line search on the l1 merit, or near feasibility on the objective
    /// ([`Merit::accepts`]): the full step, a second-order correction, then
    /// halving down to `min_step`.
    fn line_search(&mut self, step: &Step, v1: f64, vmax: f64, min_step: f64) -> Option<Accepted> {
        self.merit.update_penalty(inf_norm(&step.lambda));
        let gd: f64 = self.e.g.iter().zip(&step.d).map(|(a, b)| a * b).sum();
        // predicted decrease of the linearised violation (0 with elastic slack left)
        let lin_decrease = if step.kind == StepKind::Elastic {
            (v1 - step.slack).max(0.0)
        } else {
            v1
        };
        let mut model = self.merit.model(self.e.f, (v1, vmax), gd, lin_decrease);
        // a step short of its QP's solution need not descend on the merit:
        // the filter keeps such steps from cycling
        model.filtered = !step.solves_qp;
        let xt = self.step_to(&step.d, 1.0);
        let (et, t) = self.trial(&xt);
        // full steps (the real-time iteration) take the step as it is;
        // otherwise the near-feasible objective test (as a filter would):
        // both iterates feasible to tolerance and the objective not worse;
        // this keeps the QP's own feasibility error (~1e-10 per row, summed
        // and multiplied by mu) from blocking the last steps
        let full = self.s.full_steps;
        let feasible_ok = vmax <= self.s.tol_primal
            && t.violation <= self.s.tol_primal
            && et.f <= self.e.f + model.noise;
        if full || feasible_ok || self.merit.accepts(&model, 1.0, &t) {
            if !full && !feasible_ok {
                self.merit.record_accepted(&model, 1.0, &t);
            }
            let step_norm = inf_norm(&step.d);
            return Some(Accepted {
                x: xt,
                e: et,
                alpha: 1.0,
                step_norm,
            });
        }
        if step.kind != StepKind::Elastic {
            if let Some(acc) = self.second_order_correction(step, &et, &model) {
                return Some(acc);
            }
        }
        let dn = inf_norm(&step.d);
        let (alpha, (x, e), t) =
            self.merit
                .backtrack(&model, self.s.line_search.backtrack, min_step, |a| {
                    let xt = self.step_to(&step.d, a);
                    let (et, t) = self.trial(&xt);
                    ((xt, et), t)
                })?;
        self.merit.record_accepted(&model, alpha, &t);
        Some(Accepted {
            x,
            e,
            alpha,
            step_norm: alpha * dn,
        })
    }

    /// Second-order correction: the same subproblem with the constraints
    /// re-linearised around the trial point's values.
    fn second_order_correction(
        &mut self,
        step: &Step,
        et: &Eval,
        model: &MeritModel,
    ) -> Option<Accepted> {
        let nlp = self.nlp;
        let m = self.l.len();
        let mut c_corr = et.c.clone();
        let mut jd = vec![0.0; m];
        for (k, &(r, cc)) in nlp.jacobian_pattern().iter().enumerate() {
            jd[r] += self.e.jac[k] * step.d[cc];
        }
        for i in 0..m {
            c_corr[i] -= jd[i];
        }
        let e = &self.e;
        let dsoc = match step.kind {
            StepKind::Newton => {
                let rows = self.working.clone()?;
                let at = PointValues {
                    g: &e.g,
                    c: &c_corr,
                    jac: &e.jac,
                    hess: &self.hess_exact,
                };
                self.eqp
                    .solve(nlp, &rows, &at, Regularization::Usual)
                    .ok()?
                    .d
            }
            _ => match self.plain_qp(&c_corr) {
                QpOutcome::Solved { d, iterations, .. } => {
                    self.correction_qp_iterations += iterations;
                    d
                }
                _ => return None,
            },
        };
        let xs = self.step_to(&dsoc, 1.0);
        let (es, ts) = self.trial(&xs);
        // the full step's test, without its round-off allowance
        let exact = MeritModel {
            noise: 0.0,
            ..*model
        };
        if self.merit.accepts(&exact, 1.0, &ts) {
            self.merit.record_accepted(&exact, 1.0, &ts);
            let step_norm = inf_norm(&dsoc);
            return Some(Accepted {
                x: xs,
                e: es,
                alpha: 1.0,
                step_norm,
            });
        }
        None
    }

    /// No step length passed: solve the QPs tightly from now on if they were
    /// not, else stop (infeasible after elastic steps, failed otherwise).
    fn line_search_failed(&mut self, it: usize, step: &Step, vmax: f64) -> Flow {
        if self.gap_tolerance(vmax) > self.s.gap_tol[2] {
            // an inexact QP step can fail where an exact one would not
            // (near the solution the merit changes by little more than
            // the QP's error): stay at x and solve tightly from now on
            self.tight_qps = true;
            return Flow::Continue;
        }
        if vmax > self.s.tol_primal && step.kind == StepKind::Elastic {
            Flow::Stop(
                SqpStatus::Infeasible,
                "no step reduces the constraint violation: locally infeasible, the constraints may still be feasible from another start"
                    .into(),
                it - 1,
            )
        } else {
            Flow::Stop(
                SqpStatus::Failed,
                "line search failed: no step decreases the merit function".into(),
                it - 1,
            )
        }
    }

    /// Move to the accepted point, update multipliers, proximal term and
    /// working set, record the iteration and test for termination.
    fn accept(&mut self, it: usize, step: Step, acc: Accepted, work: IterationWork) -> Flow {
        let alpha = acc.alpha;
        for (li, &lq) in self.lambda.iter_mut().zip(&step.lambda) {
            *li += alpha * (lq - *li);
        }
        if alpha >= 1.0 {
            self.reg = (self.reg * REGULARIZATION_SHRINK).max(self.s.regularization);
        } else if alpha < self.s.short_step {
            self.reg = (self.reg * REGULARIZATION_GROW)
                .clamp(self.s.regularization_short, self.s.regularization_max);
        }
        self.working = match step.kind {
            StepKind::Qp => {
                let thr = self.s.active_threshold * inf_norm(&step.lambda).max(1.0);
                let lin = linearised(self.nlp, &self.e.c, &self.e.jac, &step.d);
                Some(eqp::working_set(self.nlp, &step.lambda, &lin, thr))
            }
            StepKind::Newton => self.working.take(),
            StepKind::Elastic => None,
        };
        self.x = acc.x;
        self.e = acc.e;
        complete(self.nlp, &self.x, &mut self.e);
        let k = self.kkt();
        let error = k.primal.max(k.dual);
        if error < self.best_kkt {
            self.best_kkt = error;
            self.newton_stalled = 0;
        } else if step.kind == StepKind::Newton {
            self.newton_stalled += 1;
        }
        self.history.push(IterationRecord {
            iteration: it,
            objective: self.e.f,
            violation: k.primal,
            dual_residual: k.dual,
            step: alpha,
            step_norm: acc.step_norm,
            qp_iterations: step.qp_iterations + self.correction_qp_iterations,
            elastic: step.kind == StepKind::Elastic,
            kind: step.kind,
            newton: work.newton,
            newton_factorizations: self.eqp.factorizations - work.factorizations_at_start,
        });
        let elastic = step.kind == StepKind::Elastic;
        if !elastic && self.s.termination().is_kkt_point(&k) {
            return Flow::Stop(SqpStatus::Converged, String::new(), it);
        }
        match self
            .monitor
            .record(elastic, k.primal, self.s.tol_primal, acc.step_norm)
        {
            Some(msg) => Flow::Stop(SqpStatus::Infeasible, msg, it),
            None => Flow::Continue,
        }
    }
}

impl Flow {
    fn with_iterations(self, done: usize) -> Flow {
        match self {
            Flow::Stop(s, m, _) => Flow::Stop(s, m, done),
            c => c,
        }
    }
}
