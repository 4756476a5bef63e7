//! The detrending stage: the slow part removed from the input and the output in
//! small-signal mode (the paper's Proposition 1), nothing in large-signal mode. The slow
//! part is a line plus K (co)sines (`[detrend] method = "harmonics"`, the paper's) or a
//! smooth function below a cut-off (`"smooth"`, `ltvid_signals::smooth_trend`).
//!
//! A prediction scheduled on the output's trend reads it with the output's remainder on
//! the DFT bins between the excitation's lines up to `[detrend] scheduling_cutoff_hz`
//! added (`scheduling_trend`, `ltvid_signals::slow_part_between_lines`): a slow
//! trajectory's harmonics inside the band, which the trend cannot take without taking the
//! excitation, and which move the coefficients as the trajectory does. The run's LPV maps
//! are fitted against the trend alone: their points pair `p(t)` with coefficient
//! estimates as smooth as the length scale, and the remainder's faster wiggles in `p`
//! would act there as errors in the regressor and flatten the maps (measured on the
//! shipped pendulum: the `cos` amplitude of `a0` 0.06 % lower, the prediction along
//! the sine 0.38 % against 0.36 %).

use ltvid_signals::{TrendTerms, detrend, slow_part_between_lines, smooth_trend};

use crate::pipeline::PipelineError;
use crate::pipeline::config::{
    AutoOr, DetrendMode, ExperimentConfig, SCHEDULING_CUTOFF_SHARE, SMOOTH_CUTOFF_SHARE,
    SlowPartMethod,
};
use crate::pipeline::data::period::declared_period;
use crate::pipeline::slow::leakage::{SlowPartReading, slow_part_reading};

/// `(u used, y used, trends, terms)`.
pub(crate) type Detrended = (
    Vec<f64>,
    Vec<f64>,
    Option<(Vec<f64>, Vec<f64>)>,
    Option<usize>,
);

pub(crate) fn detrend_pair(
    config: &ExperimentConfig,
    u: &[f64],
    y: &[f64],
    ts: f64,
) -> Result<Detrended, PipelineError> {
    match config.detrend.mode {
        DetrendMode::LargeSignal => Ok((u.to_vec(), y.to_vec(), None, None)),
        DetrendMode::SmallSignal if config.detrend.method == SlowPartMethod::Smooth => {
            let cutoff = config
                .detrend
                .cutoff_hz
                .unwrap_or(SMOOTH_CUTOFF_SHARE * config.estimator.band_hz[0]);
            let du = smooth_trend(u, ts, cutoff)
                .map_err(|e| PipelineError::Config(format!("[detrend] input: {e}")))?;
            let dy = smooth_trend(y, ts, cutoff)
                .map_err(|e| PipelineError::Config(format!("[detrend] output: {e}")))?;
            Ok((du.detrended, dy.detrended, Some((du.trend, dy.trend)), None))
        }
        DetrendMode::SmallSignal => {
            let terms = match config.detrend.terms {
                AutoOr::Value(k) => TrendTerms::Fixed(k),
                AutoOr::Auto => TrendTerms::Auto {
                    max: config.detrend.max_terms,
                },
            };
            let lowest = Some(config.estimator.band_hz[0]);
            let du = detrend(u, ts, terms, lowest)
                .map_err(|e| PipelineError::Config(format!("[detrend] input: {e}")))?;
            let dy = detrend(y, ts, terms, lowest)
                .map_err(|e| PipelineError::Config(format!("[detrend] output: {e}")))?;
            let k = du.terms.max(dy.terms);
            Ok((
                du.detrended,
                dy.detrended,
                Some((du.trend, dy.trend)),
                Some(k),
            ))
        }
    }
}

/// [`detrend_pair`], and how well it separated the slow part
/// ([`crate::pipeline::slow::leakage`]).
pub(crate) fn separate(
    config: &ExperimentConfig,
    u: &[f64],
    y: &[f64],
    ts: f64,
) -> Result<(Detrended, Option<SlowPartReading>), PipelineError> {
    let detrended = detrend_pair(config, u, y, ts)?;
    let output_trend = detrended.2.as_ref().map(|t| t.1.as_slice());
    let reading = slow_part_reading(config, (&detrended.0, &detrended.1, ts), output_trend);
    Ok((detrended, reading))
}

/// The output's `trend` with its remainder between the excitation's lines (module docs)
/// and the cut-off it was read to, or the trend as it is and `None`: without a declared
/// period, with the cut-off 0 or at the band's lower edge and below, or on a record that
/// holds no whole number of periods.
pub(crate) fn scheduling_trend(
    config: &ExperimentConfig,
    y: &[f64],
    trend: Vec<f64>,
    ts: f64,
) -> (Vec<f64>, Option<f64>) {
    let f_min = config.estimator.band_hz[0];
    let cutoff = config
        .detrend
        .scheduling_cutoff_hz
        .unwrap_or(SCHEDULING_CUTOFF_SHARE * f_min)
        .min(config.estimator.band_hz[1]);
    match declared_period(config) {
        Some(period) if cutoff > f_min => {
            match slow_part_between_lines(y, &trend, ts, (period, cutoff)) {
                Ok(read) => (read, Some(cutoff)),
                Err(_) => (trend, None),
            }
        }
        _ => (trend, None),
    }
}
