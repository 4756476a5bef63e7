//! The error type of this crate.

use ltvid_signals::SignalsError;
use thiserror::Error;

/// Everything that can go wrong in `ltvid-sim`.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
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
        "sample rate {rate_hz} Hz must be above twice the multisine band's upper edge {f_max_hz} Hz"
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
        "the multisine period {period_s} s is not a whole number of steps of the simulation grid ({grid_step_s} s): choose the period and the rate so that period x rate is an integer"
    )]
    PeriodOffGrid {
        /// The multisine period.
        period_s: f64,
        /// The grid step (the sample time, or the integration half-step).
        grid_step_s: f64,
    },
    /// The state became non-finite (an unstable loop or a diverging integration).
    #[error(
        "the simulation diverged at t = {t_s:.4} s (non-finite or exploding state): the loop is unstable or the step too large"
    )]
    Diverged {
        /// Time of the first non-finite or exploding state.
        t_s: f64,
    },
    /// A record, table or integration larger than the documented limit
    /// ([`MAX_SAMPLES`], [`MAX_STEPS`]): refused before anything is allocated.
    #[error(
        "{what} would be {count:.3e}, above the limit {limit:.0e}: shorten the record or lower the rate"
    )]
    TooLarge {
        /// What would be too large (with its config keys).
        what: &'static str,
        /// Its size.
        count: f64,
        /// The limit.
        limit: f64,
    },
    /// Designing the multisine failed.
    #[error("multisine: {0}")]
    Multisine(#[from] SignalsError),
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, SimError>;

/// The most samples a simulated record (with its pre-roll) or a reference table may hold:
/// 10^7, i.e. 80 MB per signal.
pub const MAX_SAMPLES: f64 = 1e7;

/// The most integration steps one simulation may take: 10^8.
pub const MAX_STEPS: f64 = 1e8;

/// `Err(TooLarge)` when `count` exceeds `limit` (or is not finite).
pub fn check_size(what: &'static str, count: f64, limit: f64) -> Result<()> {
    if count.is_finite() && count <= limit {
        Ok(())
    } else {
        Err(SimError::TooLarge { what, count, limit })
    }
}

/// The size checks shared by the simulators, before any allocation: the record with its
/// pre-roll, the integration steps, and the reference table at half a step over one
/// multisine period.
pub fn check_record_size(
    duration_s: f64,
    preroll_s: f64,
    sample_rate_hz: f64,
    steps_per_sample: usize,
    period_s: f64,
) -> Result<()> {
    let samples = (duration_s + preroll_s) * sample_rate_hz;
    check_size(
        "the record ((simulate.duration_s + preroll) x simulate.sample_rate_hz samples)",
        samples,
        MAX_SAMPLES,
    )?;
    check_size(
        "the integration (samples x simulate.steps_per_sample steps)",
        samples * steps_per_sample as f64,
        MAX_STEPS,
    )?;
    check_size(
        "the reference table (multisine period_s x sample rate x 2 x steps_per_sample entries)",
        period_s * sample_rate_hz * 2.0 * steps_per_sample as f64,
        MAX_SAMPLES,
    )
}

/// The sampling checks the simulated experiments share: a rate above twice the
/// multisine's upper band edge, the size limits of [`check_record_size`], and at least two
/// samples in the record.
pub fn check_sampling(
    duration_s: f64,
    preroll_s: Option<f64>,
    sample_rate_hz: f64,
    steps_per_sample: usize,
    multisine: &ltvid_signals::MultisineSpec,
) -> Result<()> {
    if sample_rate_hz <= 2.0 * multisine.band_hz[1] {
        return Err(SimError::SampleRateTooLow {
            rate_hz: sample_rate_hz,
            f_max_hz: multisine.band_hz[1],
        });
    }
    check_record_size(
        duration_s,
        preroll_s.unwrap_or(multisine.period_s),
        sample_rate_hz,
        steps_per_sample,
        multisine.period_s,
    )?;
    if (duration_s * sample_rate_hz).round() < 2.0 {
        return Err(SimError::Invalid {
            what: "simulate.duration_s",
            value: duration_s,
            reason: "the record must hold at least two samples",
        });
    }
    Ok(())
}

/// Check that `value` is strictly positive and finite.
pub fn check_positive(what: &'static str, value: f64) -> Result<()> {
    if ltvid_signals::is_positive_finite(value) {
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
