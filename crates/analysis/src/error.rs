//! The error type of this crate.

use ltvid_estimator::EstimatorError;
use thiserror::Error;

/// Everything that can go wrong in `ltvid-analysis`.
#[derive(Debug, Error)]
pub enum AnalysisError {
    /// An empty time grid or data set.
    #[error("{0} is empty")]
    Empty(&'static str),
    /// Inputs of different lengths.
    #[error("{what}: lengths differ ({left} vs {right})")]
    LengthMismatch {
        /// Which inputs.
        what: &'static str,
        /// First length.
        left: usize,
        /// Second length.
        right: usize,
    },
    /// A non-finite coefficient or sample.
    #[error("{what} is not finite ({value}) at index {index}")]
    NonFinite {
        /// Which quantity.
        what: &'static str,
        /// Index of the first bad value.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A polynomial whose leading coefficient is zero (no root of the stated degree).
    #[error("the leading coefficient of the frozen polynomial is zero at t = {t_s} s")]
    DegenerateLeading {
        /// Time at which it happened.
        t_s: f64,
    },
    /// A linear system that could not be solved.
    #[error("{0}")]
    Singular(String),
    /// From the estimator.
    #[error("estimator: {0}")]
    Estimator(#[from] EstimatorError),
    /// Writing a figure failed.
    #[error("figure {path}: {reason}")]
    Figure {
        /// The file.
        path: String,
        /// What failed.
        reason: String,
    },
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, AnalysisError>;

pub(crate) fn check_finite(what: &'static str, x: &[f64]) -> Result<()> {
    if x.is_empty() {
        return Err(AnalysisError::Empty(what));
    }
    match x.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(AnalysisError::NonFinite {
            what,
            index,
            value: x[index],
        }),
        None => Ok(()),
    }
}
