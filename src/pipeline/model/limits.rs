//! The memory a run may take, estimated before the work from the record's size and its
//! problem's (`docs/experiment.md`, "Limits").

use ltvid_estimator::{Feedback, ProblemSize};

use crate::pipeline::PipelineError;
use crate::pipeline::config::ExperimentConfig;
use crate::pipeline::model::estimator::estimator;

/// The most memory a run may take, estimated before the work ([`estimated_peak_bytes`]).
pub const MAX_PEAK_MEMORY_BYTES: f64 = 4.0 * (1u64 << 30) as f64;

/// The peak resident memory of a run of `samples` samples whose problem has `size`:
/// `100 MB + 200 B x samples + 80 B x bins x unknowns`, the pendulum's measured peaks
/// (GNU `time -v`: 158 MB, 292 MB and 780 MB at 2e5, 10^6 and 10^6 samples with 8 000 x 47,
/// 4 000 x 32 and 40 000 x 175 bins x unknowns; docs/benchmarks.md) rounded up.
pub fn estimated_peak_bytes(samples: usize, size: ProblemSize) -> f64 {
    100e6 + 200.0 * samples as f64 + 80.0 * size.bins as f64 * size.unknowns as f64
}

/// Refuse a record of `samples` samples whose problem has `size` when its estimated peak
/// memory is above [`MAX_PEAK_MEMORY_BYTES`], naming the numbers.
pub(crate) fn check_peak_memory(samples: usize, size: ProblemSize) -> Result<(), PipelineError> {
    check_parallel_peak_memory(samples, size, 1)
}

/// [`check_peak_memory`] for `parallel` fits of problems up to `size` at once (a structure
/// search): the problem's part of the estimate counts `parallel` times.
pub(crate) fn check_parallel_peak_memory(
    samples: usize,
    size: ProblemSize,
    parallel: usize,
) -> Result<(), PipelineError> {
    let single = estimated_peak_bytes(samples, size);
    let problem = single - estimated_peak_bytes(samples, ProblemSize { bins: 0, ..size });
    let peak = single + problem * (parallel.max(1) - 1) as f64;
    if peak > MAX_PEAK_MEMORY_BYTES {
        return Err(PipelineError::Config(format!(
            "the record ({samples} samples, {} bins in the band, up to {} unknowns{}) would take about {:.1} GiB of memory, above the limit {:.0} GiB: shorten the record, narrow the band, or lengthen length_scale_s (fewer basis functions)",
            size.bins,
            size.unknowns,
            if parallel > 1 {
                format!(", {parallel} candidate structures fitted at once")
            } else {
                String::new()
            },
            peak / (1u64 << 30) as f64,
            MAX_PEAK_MEMORY_BYTES / (1u64 << 30) as f64
        )));
    }
    Ok(())
}

/// Refuse, before the work, a record whose estimated peak memory is above the limit.
pub(crate) fn check_memory(
    config: &ExperimentConfig,
    samples: usize,
    ts: f64,
) -> Result<(), PipelineError> {
    let size = estimator(config, Feedback::Open)?
        .problem_size(samples, ts)
        .map_err(|e| PipelineError::Config(format!("[estimator] band_hz: {e}")))?;
    check_peak_memory(samples, size)
}

/// A simulated record's size checked against the memory limit before it is simulated, when
/// the simulator will accept it (its own checks name a bad rate or band); a measured record
/// is checked once read.
pub(crate) fn check_simulated_memory(config: &ExperimentConfig) -> Result<(), PipelineError> {
    let Some(experiment) = &config.simulate else {
        return Ok(());
    };
    let (samples, ts) = experiment.record_size();
    if samples >= 2
        && ts.is_finite()
        && ts > 0.0
        && ltvid_signals::check_band(config.estimator.band_hz, ts).is_ok()
        && ltvid_signals::check_band(experiment.multisine().band_hz, ts).is_ok()
    {
        check_memory(config, samples, ts)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parallel_fits_count_the_problem_once_each() {
        // 10^6 samples and 25 000 bins x 1 000 unknowns: 0.3 GB + 2 GB for one fit, 4.3 GB
        // for two at once.
        let size = ProblemSize {
            bins: 25_000,
            unknowns: 1_000,
        };
        assert!(check_peak_memory(1_000_000, size).is_ok());
        let err = check_parallel_peak_memory(1_000_000, size, 2).unwrap_err();
        assert!(
            err.to_string()
                .contains("2 candidate structures fitted at once) would take about 4.0 GiB"),
            "{err}"
        );
    }
}
