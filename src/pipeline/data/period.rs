//! The excitation's period, read from the record against the declared one (the simulated
//! multisine's, or `[data] period_s`): a record whose time runs off the generator's
//! (dropped samples with the time column rebuilt, another logger clock) fits a time-scaled
//! model exactly, so only the period shows it (`ltvid_signals::period`,
//! `docs/method.md`, "The excitation's period").

use ltvid_estimator::Feedback;
use ltvid_signals::{PeriodReading, SignalsError, read_period};

use crate::pipeline::PipelineError;
use crate::pipeline::config::ExperimentConfig;
use crate::pipeline::warning::{Warning, WarningCode};

/// `excitation_not_periodic` when the best correlation within the searched lags is below
/// this (a periodic excitation under 20 dB of noise keeps 0.99).
pub const PERIOD_MIN_CORRELATION: f64 = 0.5;

/// What the period check read.
#[derive(Debug, Clone, PartialEq)]
pub struct PeriodCheck {
    /// The signal read: `"reference"` or `"input"` (an open loop without a reference).
    pub signal: &'static str,
    /// The declared period in seconds.
    pub period_s: f64,
    /// The reading, or why there is none.
    pub reading: Result<PeriodReading, String>,
}

/// The declared period: the simulated multisine's, else `[data] period_s`.
pub(crate) fn declared_period(config: &ExperimentConfig) -> Option<f64> {
    match (&config.simulate, &config.data) {
        (Some(experiment), _) => Some(experiment.multisine().period_s),
        (None, Some(data)) => data.period_s,
        (None, None) => None,
    }
}

/// Read the period of the reference (or, for a loop taken as open, of the input) when one
/// is declared; `None` when none is, or when neither signal is the excitation (a closed
/// loop recorded without its reference). A declared period that is not positive is an
/// error of the experiment file; a record too short to read it from gives a reading of
/// `Err` (reported, not fatal).
pub(crate) fn period_check(
    config: &ExperimentConfig,
    (reference, u): (Option<&[f64]>, &[f64]),
    feedback: &Feedback,
    ts: f64,
) -> Result<Option<PeriodCheck>, PipelineError> {
    let Some(period_s) = declared_period(config) else {
        return Ok(None);
    };
    let (signal, x) = match (reference, feedback) {
        (Some(r), _) => ("reference", r),
        (None, Feedback::Open) => ("input", u),
        (None, _) => return Ok(None),
    };
    let reading = match read_period(x, ts, period_s, config.estimator.band_hz) {
        Ok(reading) => Ok(reading),
        Err(e @ SignalsError::NotPositive { .. }) => {
            return Err(PipelineError::Config(format!("[data] period_s: {e}")));
        }
        Err(e) => Err(e.to_string()),
    };
    Ok(Some(PeriodCheck {
        signal,
        period_s,
        reading,
    }))
}

/// `excitation_period_mismatch`, `excitation_not_periodic`, `period_not_checked`.
pub(crate) fn on_period(check: &PeriodCheck, ts: f64) -> Option<Warning> {
    let (signal, period_s) = (check.signal, check.period_s);
    let reading = match &check.reading {
        Ok(reading) => reading,
        Err(why) => {
            return Some(Warning {
                code: WarningCode::PeriodNotChecked,
                message: format!("the {signal}'s period of {period_s} s was not checked: {why}"),
            });
        }
    };
    if reading.correlation < PERIOD_MIN_CORRELATION {
        return Some(Warning {
            code: WarningCode::ExcitationNotPeriodic,
            message: format!(
                "the {signal} does not repeat with the declared period of {period_s} s: its best correlation within ±{:.0} % of it is {:.2}, below {PERIOD_MIN_CORRELATION}; check the period (`[data] period_s`) and that the {signal} column is the excitation",
                100.0 * ltvid_signals::period::PERIOD_SEARCH_FRACTION,
                reading.correlation
            ),
        });
    }
    reading.differs().then(|| {
        let scale = reading.measured_samples / reading.declared_samples;
        Warning {
            code: WarningCode::ExcitationPeriodMismatch,
            message: format!(
                "the {signal} repeats every {:.1} samples, not every {:.1}: one period of {period_s} s lasts {:.4} s of the record's time ({:+.3} %), as when samples were dropped and the time column rebuilt, or when the logger's clock differs from the generator's; the coefficient of every n-th derivative is then scaled by {scale:.5}^n; check the logger, or resample the record to the generator's clock",
                reading.measured_samples,
                reading.declared_samples,
                reading.measured_samples * ts,
                100.0 * (scale - 1.0)
            ),
        }
    })
}
