//! **Stage 1, the record.** Takes the checked experiment (`config`); gives the record a
//! run starts from, simulated by `[simulate]` or read from `[data]`'s CSV (`load`), with a
//! simulation's truth beside it (`truth`) and the excitation's period read against the
//! declared one (`period`).

pub mod csv;
pub(crate) mod load;
pub mod period;
pub mod truth;

pub use csv::read_csv;

use crate::pipeline::PipelineError;
use crate::pipeline::config::ExperimentConfig;

/// The band fits the sampling, and the record resolves its lower edge (a bin spacing of
/// `1/T` at most `f_min`).
pub(crate) fn check_record_length(
    config: &ExperimentConfig,
    samples: usize,
    ts: f64,
) -> Result<(), PipelineError> {
    ltvid_signals::check_band(config.estimator.band_hz, ts)
        .map_err(|e| PipelineError::Config(format!("[estimator] band_hz: {e}")))?;
    let duration = samples as f64 * ts;
    let f_min = config.estimator.band_hz[0];
    if duration * f_min < 1.0 {
        return Err(PipelineError::Config(format!(
            "the record ({duration} s, {samples} samples) is too short for the band starting at {f_min} Hz: it needs at least {} s",
            1.0 / f_min
        )));
    }
    Ok(())
}
