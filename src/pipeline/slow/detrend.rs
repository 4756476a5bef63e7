//! The detrending stage: linear plus K (co)sines removed from the input and the output in
//! small-signal mode (the paper's Proposition 1), nothing in large-signal mode.

use ltvid_signals::{TrendTerms, detrend};

use crate::pipeline::PipelineError;
use crate::pipeline::config::{AutoOr, DetrendMode, ExperimentConfig};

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
