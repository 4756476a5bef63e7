//! A measured record from memory instead of `[data] csv` (the Python package's
//! `ltvid.run_record`; `docs/experiment.md`, "A record from memory"): the experiment's
//! `[data]` table still says what the columns are (its `csv` is not read: the record's
//! `reference` and `scheduling` stand for the columns it names), and everything after the
//! reading is the run's own.

use crate::pipeline::PipelineError;
use crate::pipeline::config::ExperimentConfig;
use crate::pipeline::data::load::Loaded;
use crate::pipeline::run::{RunOutput, run_loaded};

/// A record held in memory: equal-length signals sampled every `ts` seconds from `t = 0`.
#[derive(Debug, Clone, PartialEq)]
pub struct MemoryRecord {
    /// Sample time, s.
    pub ts: f64,
    /// The input.
    pub u: Vec<f64>,
    /// The measured output.
    pub y: Vec<f64>,
    /// The loop's reference, for `[data] reference` (a closed loop's noise path).
    pub reference: Option<Vec<f64>>,
    /// The scheduling variable, for `[data] scheduling` (default: the output).
    pub scheduling: Option<Vec<f64>>,
    /// The second scheduling variable, for `[data] scheduling = [first, second]`.
    pub scheduling_second: Option<Vec<f64>>,
}

/// Run `config` on `record` as on a CSV with these columns. Errors: unequal lengths, a
/// non-positive sample time, an experiment with `[simulate]`, a reference or scheduling
/// signal the `[data]` table does not name (or names without one given), and every error
/// of a run.
pub fn run_record(
    config: &ExperimentConfig,
    record: MemoryRecord,
    stage: &mut dyn FnMut(&'static str),
) -> Result<RunOutput, PipelineError> {
    let Some(data) = &config.data else {
        return Err(PipelineError::Config(
            "a record from memory needs the experiment's [data] table (its csv is not read), not [simulate]".into(),
        ));
    };
    let n = record.u.len();
    let lengths = [
        ("y", Some(record.y.len())),
        ("reference", record.reference.as_ref().map(Vec::len)),
        ("scheduling", record.scheduling.as_ref().map(Vec::len)),
        (
            "the second scheduling signal",
            record.scheduling_second.as_ref().map(Vec::len),
        ),
    ];
    for (name, length) in lengths {
        if let Some(length) = length.filter(|l| *l != n) {
            return Err(PipelineError::Data(format!(
                "{name} has {length} samples, u has {n}"
            )));
        }
    }
    if !(record.ts.is_finite() && record.ts > 0.0) {
        return Err(PipelineError::Data(format!(
            "the sample time must be positive and finite, got {}",
            record.ts
        )));
    }
    for (key, named, given) in [
        (
            "reference",
            data.reference.is_some(),
            record.reference.is_some(),
        ),
        (
            "scheduling",
            data.scheduling.is_some(),
            record.scheduling.is_some(),
        ),
        (
            "scheduling's second column",
            config.second_scheduling_column().is_some(),
            record.scheduling_second.is_some(),
        ),
    ] {
        if named != given {
            return Err(PipelineError::Config(format!(
                "[data] {key}: {}",
                if named {
                    "named in the experiment, but the record has none"
                } else {
                    "the record has one, but the experiment's [data] does not name it"
                }
            )));
        }
    }
    let loaded = Loaded {
        ts: record.ts,
        t: (0..n).map(|k| k as f64 * record.ts).collect(),
        time_origin_s: 0.0,
        scheduling: record.scheduling.unwrap_or_else(|| record.y.clone()),
        scheduling_second: record.scheduling_second,
        u: record.u,
        y: record.y,
        truth: None,
        reference: record.reference,
        battery: None,
    };
    run_loaded(
        config,
        loaded,
        (Vec::new(), std::time::Instant::now()),
        stage,
    )
}
