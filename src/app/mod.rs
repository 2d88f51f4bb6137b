//! Task runners behind the command line: each loads what it needs, runs the
//! library and writes the result files.  They return an outcome; the binary
//! maps it to text and an exit code.
//!
//! On top: may import every module; nothing imports app.

pub mod amputee_task;
pub mod bench;
pub mod cohort_task;
pub mod fit_progress;
pub mod fit_strides;
pub mod fit_task;
pub mod full3d_task;
pub mod kick_grid;
pub mod leg3d_task;
pub mod optimize_task;
pub mod programme_task;
pub mod progress;
pub mod rehab_task;
pub mod replan_task;
pub mod simulate_task;
pub mod solution;

use crate::io::InputError;
use std::path::PathBuf;
use thiserror::Error;

/// Why a task could not run.
#[derive(Debug, Error)]
pub enum AppError {
    /// Bad input: names file, field and fix.
    #[error("{0}")]
    Input(#[from] InputError),
    /// A result could not be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The computation itself failed (integration blew up, ...).
    #[error("{0}")]
    Failed(String),
    /// A rehab run could not finish.
    #[error("{0}")]
    Rehab(#[from] crate::rehab::RehabError),
    /// A report could not be written.
    #[error("{0}")]
    Report(#[from] crate::report::ReportError),
    /// A cohort batch or its aggregate could not run (boxed: it holds a
    /// whole input error and would make every `AppError` larger).
    #[error("{0}")]
    Cohort(Box<crate::cohort::CohortError>),
}

impl From<crate::cohort::CohortError> for AppError {
    fn from(e: crate::cohort::CohortError) -> Self {
        AppError::Cohort(Box::new(e))
    }
}

impl From<crate::io::WriteError> for AppError {
    fn from(crate::io::WriteError { path, source }: crate::io::WriteError) -> Self {
        AppError::Write { path, source }
    }
}

/// Wrap an io error with the path.
pub fn write_err(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> AppError + '_ {
    move |source| AppError::Write {
        path: path.to_path_buf(),
        source,
    }
}

/// Wrap a plotting error with the path.
pub fn plot_err(path: &std::path::Path) -> impl FnOnce(crate::plot::PlotError) -> AppError + '_ {
    move |e| AppError::Write {
        path: path.to_path_buf(),
        source: std::io::Error::other(e.to_string()),
    }
}
