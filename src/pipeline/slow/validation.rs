//! The validation record of a simulated experiment, detrended as the estimation record.

use crate::pipeline::config::{DetrendMode, ExperimentConfig};
use crate::pipeline::slow::detrend::detrend_pair;
use crate::pipeline::{PipelineError, Record};

/// The detrended validation record `(u, y)` of a simulated experiment in small-signal mode
/// with `[analysis] validation` (another multisine realisation, seed + 1000), else `None`.
pub(crate) fn validation_record(
    config: &ExperimentConfig,
) -> Result<Option<Record>, PipelineError> {
    let small_signal = config.detrend.mode == DetrendMode::SmallSignal;
    let Some(experiment) = config
        .simulate
        .as_ref()
        .filter(|_| config.analysis.validation && small_signal)
    else {
        return Ok(None);
    };
    let mut other = experiment.clone();
    let spec = other.multisine_mut();
    spec.seed = spec.seed.wrapping_add(1000);
    let record = other
        .simulate()
        .map_err(|source| PipelineError::Simulation {
            context: "validation record",
            source,
        })?;
    let (uv, yv, _, _) = detrend_pair(config, record.input(), record.output(), record.ts())?;
    Ok(Some((uv, yv)))
}
