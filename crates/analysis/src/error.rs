//! The error type of this crate.

use ltvid_estimator::EstimatorError;
use thiserror::Error;

/// Everything that can go wrong in `ltvid-analysis`.
#[derive(Debug, Error)]
#[non_exhaustive]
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
    /// Too few scheduling points for the LPV fit's terms.
    #[error("{points} points are too few for an LPV fit with {terms} terms")]
    LpvTooFewPoints {
        /// Points given.
        points: usize,
        /// Terms of the fit.
        terms: usize,
    },
    /// The LPV normal equations are singular.
    #[error("LPV fit: the scheduling variable does not vary enough")]
    LpvSingular,
    /// No LPV order could be fitted.
    #[error("LPV fit: no order could be fitted")]
    LpvNoOrder,
    /// The companion matrix's eigenvalues did not converge.
    #[error("companion eigenvalues did not converge (degree {degree})")]
    RootsNotConverged {
        /// Degree of the polynomial.
        degree: usize,
    },
    /// The sparse preconditioner of the simulation could not be assembled or factored.
    #[error("frequency-domain simulation: the preconditioner failed ({stage}: {reason})")]
    Preconditioner {
        /// `"assembly"` or `"factorisation"`.
        stage: &'static str,
        /// What faer said.
        reason: String,
    },
    /// GMRES did not converge and the dense fallback would exceed [`crate::MAX_DENSE_BINS`].
    #[error(
        "the frequency-domain simulation did not converge (GMRES: relative residual {residual:.1e} after {iterations} operator products) and its dense fallback of {bins} bins is above the limit {limit} bins ({gib:.1} GiB of memory); the fit is not computed"
    )]
    SimulationTooLarge {
        /// Bins of the band.
        bins: usize,
        /// [`crate::MAX_DENSE_BINS`].
        limit: usize,
        /// GMRES operator products done.
        iterations: usize,
        /// GMRES's final relative residual (NaN when the dense method was asked for).
        residual: f64,
        /// Memory the dense system would take, GiB.
        gib: f64,
    },
    /// The frequency-domain simulation system is singular.
    #[error("the frequency-domain simulation system is singular")]
    SimulationSingular,
    /// The transient least squares of another record is singular.
    #[error("transient least squares is singular")]
    TransientSingular,
    /// The output has no power on the band (the fit is undefined).
    #[error("the output has no power in the band")]
    NoPowerInBand,
    /// A setting outside its valid range.
    #[error("{what} = {value} is out of range")]
    InvalidSetting {
        /// Which setting, with its valid range.
        what: &'static str,
        /// The value given.
        value: f64,
    },
    /// Orders a time-domain simulation does not take.
    #[error("the time-domain simulation takes nb <= na <= 4, not na = {na}, nb = {nb}")]
    UnsupportedOrders {
        /// Output order.
        na: usize,
        /// Input order.
        nb: usize,
    },
    /// A static map or equivalent-circuit fit that could not be made.
    #[error("{what}: {reason}")]
    FitFailed {
        /// Which fit.
        what: &'static str,
        /// Why.
        reason: String,
    },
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

impl AnalysisError {
    /// Why, without the name of the fit: a [`AnalysisError::FitFailed`]'s `reason` alone
    /// (a report that names the fit already says which), any other error's whole message.
    pub fn reason(&self) -> String {
        match self {
            Self::FitFailed { reason, .. } => reason.clone(),
            other => other.to_string(),
        }
    }
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, AnalysisError>;

pub(crate) fn check_finite(what: &'static str, x: &[f64]) -> Result<()> {
    if x.is_empty() {
        return Err(AnalysisError::Empty(what));
    }
    match ltvid_signals::first_non_finite(x) {
        Some((index, value)) => Err(AnalysisError::NonFinite { what, index, value }),
        None => Ok(()),
    }
}

/// `x` is finite and as long as the estimation record (`samples`); `pair` names the two in
/// a length mismatch ("input and estimation record").
pub(crate) fn check_record_signal(
    what: &'static str,
    pair: &'static str,
    x: &[f64],
    samples: usize,
) -> Result<()> {
    check_finite(what, x)?;
    if x.len() != samples {
        return Err(AnalysisError::LengthMismatch {
            what: pair,
            left: x.len(),
            right: samples,
        });
    }
    Ok(())
}
