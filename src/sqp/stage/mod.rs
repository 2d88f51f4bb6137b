//! A structure-exploiting interior-point QP for stage-structured problems
//! (direct collocation): Mehrotra's predictor-corrector ([`ipm`]) whose
//! Newton systems are solved by a backward Riccati recursion on small dense
//! blocks ([`riccati`]), the method of HPIPM (Frison and Diehl 2020).
//!
//! - [`riccati`]: the stage QP (`StageQp`: per stage a Hessian, dynamics,
//!   equality and inequality rows; global rows) and the Riccati
//!   factorisation and solve of its KKT system.
//! - [`bounds`]: the inequality rows' slacks and duals.
//! - [`chol`]: a Cholesky factorisation with floored pivots.
//! - [`dense`]: the small dense kernels of the recursion.
//! - [`reduce`]: the stage equalities eliminated once per QP.
//! - [`ipm`]: the interior point; global rows (periodicity, a final state,
//!   a mean over the cycle) by a Schur complement of the Riccati solves.
//! - [`form`]: the SQP's QP in stage form from an NLP's
//!   [`super::nlp::StageStructure`], and its solution mapped back to the
//!   step and one multiplier per NLP row.

pub mod bounds;
pub mod chol;
pub mod compare;
pub mod dense;
pub mod form;
pub mod ipm;
pub mod reduce;
pub mod riccati;

pub use compare::QpComparison;
pub use form::{QpValues, StageSubproblem};
