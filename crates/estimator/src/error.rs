//! The error type of this crate.

use ltvid_signals::SignalsError;
use thiserror::Error;

/// Everything that can go wrong in `ltvid-estimator`. Messages name the offending value.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum EstimatorError {
    /// `u` and `y` differ in length.
    #[error("input and output lengths differ: u has {u} samples, y has {y}")]
    LengthMismatch {
        /// Samples in `u`.
        u: usize,
        /// Samples in `y`.
        y: usize,
    },
    /// Two lists that must be as long as each other are not.
    #[error("{what}: lengths differ ({left} vs {right})")]
    LengthsDiffer {
        /// Which two.
        what: &'static str,
        /// The first's length.
        left: usize,
        /// The second's.
        right: usize,
    },
    /// A sample is NaN or infinite.
    #[error("{signal} holds a non-finite value ({value}) at sample {index}")]
    NonFinite {
        /// `"u"` or `"y"`.
        signal: &'static str,
        /// First offending sample.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// Too few samples for the model.
    #[error("{samples} samples are too few: need at least {needed}")]
    TooFewSamples {
        /// Samples given.
        samples: usize,
        /// Samples needed.
        needed: usize,
    },
    /// A parameter that must be positive is not.
    #[error("{what} must be positive and finite, got {value}")]
    NotPositive {
        /// Which parameter.
        what: &'static str,
        /// The value.
        value: f64,
    },
    /// A parameter that must be finite is not.
    #[error("{what} must be finite, got {value}")]
    NonFiniteParameter {
        /// Which parameter.
        what: &'static str,
        /// The value.
        value: f64,
    },
    /// A count above its documented limit (it would only cost time or memory).
    #[error("{what} = {value} is above the limit {limit}")]
    TooLarge {
        /// Which setting.
        what: &'static str,
        /// The value given.
        value: usize,
        /// The largest value accepted.
        limit: usize,
    },
    /// A fixed hyperparameter whose square (or inverse square) is not a normal number.
    #[error("{what} = {value:e} is outside [{min:e}, {max:e}]")]
    OutOfRange {
        /// Which setting.
        what: &'static str,
        /// The value given.
        value: f64,
        /// Smallest value accepted.
        min: f64,
        /// Largest value accepted.
        max: f64,
    },
    /// A coefficient listed twice among the time-varying ones.
    #[error("coefficient `{0}` is listed twice among the time-varying coefficients")]
    DuplicateVarying(String),
    /// No band was given to the builder.
    #[error("no band given: call band_hz(f_min, f_max)")]
    MissingBand,
    /// The band is invalid for this record.
    #[error("band: {0}")]
    Band(#[from] SignalsError),
    /// The band holds too few equations for the unknowns.
    #[error(
        "the band holds {equations} real equations ({bins} bins) for {unknowns} unknowns: widen the band or lengthen the record"
    )]
    TooFewEquations {
        /// DFT bins in the band.
        bins: usize,
        /// Real equations (twice the bins).
        equations: usize,
        /// Unknowns of the model.
        unknowns: usize,
    },
    /// The coefficient basis of the length scale makes more unknowns than the band has
    /// equations (refused before the columns are built).
    #[error(
        "the length scale {length_scale_s} s needs {basis_count} basis functions per time-varying term: {unknowns} unknowns for {equations} real equations; lengthen the length scale, widen the band or lengthen the record"
    )]
    BasisTooLarge {
        /// The length scale tried.
        length_scale_s: f64,
        /// Basis functions per time-varying term.
        basis_count: usize,
        /// Real equations (twice the bins).
        equations: usize,
        /// Unknowns of the model.
        unknowns: usize,
    },
    /// A name that is not `a<n>` or `b<m>`.
    #[error(
        "`{0}` is not a coefficient name: write a<n> for the output's (a0, a1, ...) or b<m> for the input's (b0, ...)"
    )]
    BadCoefficientName(String),
    /// A coefficient name that the model does not have.
    #[error("unknown coefficient `{name}`: the model (na = {na}, nb = {nb}) has {valid}")]
    UnknownCoefficient {
        /// The name given.
        name: String,
        /// Output order.
        na: usize,
        /// Input order.
        nb: usize,
        /// The valid names.
        valid: String,
    },
    /// The fixed coefficient was also declared time-varying.
    #[error("coefficient `{0}` is fixed to 1 and cannot also be time-varying")]
    FixedAndVarying(String),
    /// A value given for the fixed coefficient of a prescribed model.
    #[error("coefficient `{0}` is fixed to 1: a prescribed model takes no value for it")]
    FixedGiven(String),
    /// A free coefficient of a prescribed model without a value.
    #[error("coefficient `{0}` has no value: a prescribed model needs every free coefficient")]
    MissingValue(String),
    /// The linear system is singular or numerically rank deficient.
    #[error(
        "the least-squares problem is singular or numerically rank deficient (condition number {condition:.3e}): {hint}"
    )]
    Singular {
        /// Condition number of the column-scaled normal matrix (infinite when singular).
        condition: f64,
        /// What usually causes it.
        hint: &'static str,
    },
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, EstimatorError>;

/// `Err(NonFinite)` naming the first NaN or infinite sample of `signal`. An empty signal
/// passes here: every caller checks the record's length next and names it there
/// (`TooFewSamples`).
pub(crate) fn check_finite(signal: &'static str, x: &[f64]) -> Result<()> {
    match ltvid_signals::first_non_finite(x) {
        Some((index, value)) => Err(EstimatorError::NonFinite {
            signal,
            index,
            value,
        }),
        None => Ok(()),
    }
}

/// `Err(NotPositive)` unless the sample time is positive and finite.
pub(crate) fn check_sample_time(ts: f64) -> Result<()> {
    if ltvid_signals::is_positive_finite(ts) {
        Ok(())
    } else {
        Err(EstimatorError::NotPositive {
            what: "sample time",
            value: ts,
        })
    }
}
