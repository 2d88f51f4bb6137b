//! One error type for bad input: it names the file, the field and the fix.

use std::fmt;
use std::path::{Path, PathBuf};

/// A problem with an input file, printed as one line:
/// `FILE: field `a.b`: what is wrong; what to change`.
#[derive(Debug, Clone, PartialEq)]
pub struct InputError {
    /// The file at fault.
    pub file: PathBuf,
    /// Dotted path of the field (empty when the whole file is at fault).
    pub field: String,
    /// Line and column in the file, where known.
    pub position: Option<(usize, usize)>,
    /// What is wrong.
    pub message: String,
    /// What to change.
    pub hint: String,
}

impl InputError {
    /// An error about `field` of `file`.
    pub fn new(
        file: &Path,
        field: impl Into<String>,
        message: impl Into<String>,
        hint: impl Into<String>,
    ) -> Self {
        Self {
            file: file.to_path_buf(),
            field: field.into(),
            position: None,
            message: message.into(),
            hint: hint.into(),
        }
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some((l, c)) = self.position {
            write!(f, ":{l}:{c}")?;
        }
        if !self.field.is_empty() {
            write!(f, ": field `{}`", self.field)?;
        }
        write!(f, ": {}", self.message)?;
        if !self.hint.is_empty() {
            write!(f, "; {}", self.hint)?;
        }
        Ok(())
    }
}

impl std::error::Error for InputError {}

/// Check that a number is finite, else an error naming the field.
pub fn finite(file: &Path, field: &str, v: f64) -> Result<f64, InputError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(InputError::new(
            file,
            field,
            format!("must be a finite number, got {v}"),
            "give a finite value",
        ))
    }
}

/// Check that a number is finite and > 0.
pub fn positive(file: &Path, field: &str, v: f64) -> Result<f64, InputError> {
    finite(file, field, v)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(InputError::new(
            file,
            field,
            format!("must be > 0, got {v}"),
            "give a positive value",
        ))
    }
}

/// Check that a number is finite and >= 0.
pub fn non_negative(file: &Path, field: &str, v: f64) -> Result<f64, InputError> {
    finite(file, field, v)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(InputError::new(
            file,
            field,
            format!("must be >= 0, got {v}"),
            "give a non-negative value",
        ))
    }
}
