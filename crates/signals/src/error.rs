//! The error type of this crate.

use thiserror::Error;

/// Everything that can go wrong in `ltvid-signals`. Messages name the offending value.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum SignalsError {
    /// A size above a documented limit, refused before anything is allocated.
    #[error("{what} would be {count:.3e}, above the limit {limit:.0e}")]
    TooLarge {
        /// What would be too large.
        what: &'static str,
        /// Its size.
        count: f64,
        /// The limit.
        limit: f64,
    },
    /// An input slice was empty.
    #[error("{what} is empty")]
    Empty {
        /// Which input.
        what: &'static str,
    },
    /// An input holds NaN or an infinity.
    #[error("{what} holds a non-finite value ({value}) at index {index}")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// First offending index.
        index: usize,
        /// The value found there.
        value: f64,
    },
    /// Two inputs that must have equal lengths do not.
    #[error("{what}: lengths differ ({left} vs {right})")]
    LengthMismatch {
        /// Which inputs.
        what: &'static str,
        /// First length.
        left: usize,
        /// Second length.
        right: usize,
    },
    /// A frequency band that is inverted, empty, not positive or beyond Nyquist.
    #[error("band [{f_min}, {f_max}] Hz is invalid: {reason}")]
    InvalidBand {
        /// Lower edge in Hz.
        f_min: f64,
        /// Upper edge in Hz.
        f_max: f64,
        /// What is wrong with it.
        reason: String,
    },
    /// No DFT bin or multisine grid line falls inside the band.
    #[error(
        "no {grid} line falls in the band [{f_min}, {f_max}] Hz (grid spacing {spacing_hz} Hz)"
    )]
    NoLineInBand {
        /// Which grid ("DFT bin", "multisine grid", "odd grid").
        grid: &'static str,
        /// Lower edge in Hz.
        f_min: f64,
        /// Upper edge in Hz.
        f_max: f64,
        /// Spacing of the grid in Hz.
        spacing_hz: f64,
    },
    /// Too few DFT bins in a band to read a noise level from.
    #[error(
        "the band [{f_min}, {f_max}] Hz gives {differences} second differences of DFT bins; a noise floor needs {needed}"
    )]
    TooFewNoiseBins {
        /// Lower edge in Hz.
        f_min: f64,
        /// Upper edge in Hz.
        f_max: f64,
        /// Second differences available.
        differences: usize,
        /// Second differences needed.
        needed: usize,
    },
    /// More lines were requested than the band holds.
    #[error("{requested} lines requested but the band holds only {available} grid lines")]
    TooManyLines {
        /// Requested count.
        requested: usize,
        /// Lines available in the band.
        available: usize,
    },
    /// A quantity that must be strictly positive (and finite) is not.
    #[error("{what} must be positive and finite, got {value}")]
    NotPositive {
        /// Which quantity.
        what: &'static str,
        /// The value given.
        value: f64,
    },
    /// User amplitudes do not match the number of selected lines.
    #[error("{given} amplitudes given for {lines} lines")]
    AmplitudeCount {
        /// Number of amplitudes given.
        given: usize,
        /// Number of lines selected.
        lines: usize,
    },
    /// Too many detrending functions for the record or the excitation.
    #[error("detrending with {terms} (co)sine functions is too many: {reason}")]
    TooManyTrendTerms {
        /// Requested number of (co)sine functions.
        terms: usize,
        /// Why.
        reason: String,
    },
    /// The least-squares problem of the detrending is numerically rank deficient.
    #[error("detrending least squares is rank deficient (rank {rank} of {columns})")]
    RankDeficient {
        /// Numerical rank found.
        rank: usize,
        /// Number of columns.
        columns: usize,
    },
    /// A record too short to read the excitation's period from.
    #[error(
        "the record ({samples} samples) is too short to check the period of {period_s} s: it needs {needed} samples (two periods and the search range)"
    )]
    TooShortForPeriod {
        /// Samples in the record.
        samples: usize,
        /// Samples needed.
        needed: usize,
        /// The declared period in seconds.
        period_s: f64,
    },
    /// A record that holds no whole number of excitation periods, where the excitation's
    /// lines must fall on DFT bins.
    #[error(
        "the record of {record_s} s holds no whole number of excitation periods of {period_s} s"
    )]
    PeriodNotDividingRecord {
        /// The record's length in seconds.
        record_s: f64,
        /// The excitation's period in seconds.
        period_s: f64,
    },
    /// A signal without power in the band where it was to be read.
    #[error("the signal has no power in the band [{f_min}, {f_max}] Hz")]
    NoPowerInBand {
        /// Lower edge in Hz.
        f_min: f64,
        /// Upper edge in Hz.
        f_max: f64,
    },
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, SignalsError>;

/// The first NaN or infinite sample of `x`, `(index, value)`: the one home of the finite
/// check that every crate's `check_finite` reports in its own error type.
pub fn first_non_finite(x: &[f64]) -> Option<(usize, f64)> {
    x.iter()
        .position(|v| !v.is_finite())
        .map(|index| (index, x[index]))
}

/// `value` is finite and strictly positive: the one home of the positive check that every
/// crate's `check_positive` reports in its own error type.
pub fn is_positive_finite(value: f64) -> bool {
    value.is_finite() && value > 0.0
}

/// Check that `x` is non-empty and finite.
pub fn check_finite(what: &'static str, x: &[f64]) -> Result<()> {
    if x.is_empty() {
        return Err(SignalsError::Empty { what });
    }
    match first_non_finite(x) {
        Some((index, value)) => Err(SignalsError::NonFinite { what, index, value }),
        None => Ok(()),
    }
}

/// Check that `value` is strictly positive and finite.
pub fn check_positive(what: &'static str, value: f64) -> Result<()> {
    if is_positive_finite(value) {
        Ok(())
    } else {
        Err(SignalsError::NotPositive { what, value })
    }
}
