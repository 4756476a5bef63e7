//! The error type of this crate.

use ltvid_signals::SignalsError;
use thiserror::Error;

/// Everything that can go wrong in `ltvid-sim`.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SimError {
    /// A duration, rate, mass, length, gain, ... that must be positive is not.
    #[error("{what} must be positive and finite, got {value}")]
    NotPositive {
        /// Which parameter (with its config key).
        what: &'static str,
        /// The value given.
        value: f64,
    },
    /// A parameter that must be finite (and possibly non-negative) is not.
    #[error("{what} is invalid: {value} ({reason})")]
    Invalid {
        /// Which parameter.
        what: &'static str,
        /// The value given.
        value: f64,
        /// Why it is refused.
        reason: &'static str,
    },
    /// The sample rate cannot carry the multisine band.
    #[error(
        "sample rate {rate_hz} Hz is below twice the multisine band's upper edge {f_max_hz} Hz"
    )]
    SampleRateTooLow {
        /// The recorded sample rate.
        rate_hz: f64,
        /// Upper edge of the multisine band.
        f_max_hz: f64,
    },
    /// Zero integration steps per sample.
    #[error("steps per sample must be at least 1, got 0")]
    ZeroSteps,
    /// The multisine period does not fit the step grid.
    #[error(
        "the multisine period {period_s} s is not a whole number of integration half-steps ({half_step_s} s)"
    )]
    PeriodOffGrid {
        /// The multisine period.
        period_s: f64,
        /// The integration half-step.
        half_step_s: f64,
    },
    /// The state became non-finite (an unstable loop or a diverging integration).
    #[error(
        "the simulation diverged at t = {t_s:.4} s (non-finite or exploding state): the loop is unstable or the step too large"
    )]
    Diverged {
        /// Time of the first non-finite or exploding state.
        t_s: f64,
    },
    /// Designing the multisine failed.
    #[error("multisine: {0}")]
    Multisine(#[from] SignalsError),
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, SimError>;

/// Check that `value` is strictly positive and finite.
pub fn check_positive(what: &'static str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(SimError::NotPositive { what, value })
    }
}

/// Check that `value` is finite and non-negative.
pub fn check_non_negative(what: &'static str, value: f64) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(SimError::Invalid {
            what,
            value,
            reason: "must be finite and non-negative",
        })
    }
}
