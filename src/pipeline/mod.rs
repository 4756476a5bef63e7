//! The experiment pipeline behind `cargo xtask run` and `reproduce`: read an experiment
//! file, simulate or load the data, detrend, estimate, analyse, and write the outputs of
//! `docs/experiment.md` atomically.

// The stages in the order the data takes through them: a folder may use the folders
// above it, never one below (`tests/tidy.rs` checks it); `warning.rs` and this file are
// the vocabulary every stage shares.
pub mod analyse;
pub mod baselines;
pub mod checks;
pub mod config;
pub mod data;
pub mod figures;
pub mod model;
pub mod outputs;
pub mod pool;
pub mod predict;
pub mod run;
pub mod slow;
pub(crate) mod table;
pub mod warning;

pub use config::ExperimentConfig;
pub use outputs::write_outputs;
pub use run::{RunOutput, run_experiment};

/// What can go wrong in the pipeline; every message is one line naming the problem. The
/// failures of the layered crates keep their typed error as the `source`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PipelineError {
    /// The experiment file (syntax, unknown key, wrong type, inconsistent settings).
    #[error("{0}")]
    Config(String),
    /// Reading measured data.
    #[error("{0}")]
    Data(String),
    /// The simulator, on the estimation record or the validation record (`context`).
    #[error("{context}: {source}")]
    Simulation {
        /// `"[simulate]"` or `"validation record"`.
        context: &'static str,
        /// What the simulator said.
        #[source]
        source: ltvid_sim::SimError,
    },
    /// The estimator, led by the warnings that explain the failure when there are any.
    #[error("estimation failed: {}", led_by(.cause, .source))]
    Estimation {
        /// The warnings' messages that explain the failure.
        cause: Option<String>,
        /// What the estimator said.
        #[source]
        source: ltvid_estimator::EstimatorError,
    },
    /// The fit of the controller of a closed loop from the reference, input and output.
    #[error("estimation failed: controller estimate: {0}")]
    Controller(#[source] ltvid_estimator::EstimatorError),
    /// The analysis, led by the warnings that explain the failure when there are any.
    #[error("analysis failed: {}", led_by(.cause, .source))]
    Analysis {
        /// The warnings' messages that explain the failure.
        cause: Option<String>,
        /// What the analysis said.
        #[source]
        source: ltvid_analysis::AnalysisError,
    },
    /// Files: a refusal to write (a directory ltvid does not own, a second run at once),
    /// with what to do.
    #[error("{0}")]
    Io(String),
    /// A file that could not be read, written, moved or removed, with the system's error.
    #[error("cannot {action} {}: {source}", .path.display())]
    File {
        /// What was being done (`"read"`, `"move into place"`, ...).
        action: &'static str,
        /// The file or directory.
        path: std::path::PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// A CSV file that could not be read or written.
    #[error("{context}: {source}")]
    Csv {
        /// The file and where in it (`"data.csv: line 12"`), or the table being written.
        context: String,
        /// What the CSV reader or writer said.
        #[source]
        source: csv::Error,
    },
    /// An experiment file that is not TOML of the documented keys.
    #[error("{message}")]
    Toml {
        /// The message, pointing at the offending key or line of the file.
        message: String,
        /// What the TOML parser said.
        #[source]
        source: toml::de::Error,
    },
    /// A JSON file ltvid wrote (`lpv.json`) that does not read back.
    #[error("{}: {source}", .path.display())]
    Json {
        /// The file.
        path: std::path::PathBuf,
        /// What the JSON parser said.
        #[source]
        source: serde_json::Error,
    },
    /// A figure that could not be drawn or written.
    #[error("figure {}: {source}", .path.display())]
    Figure {
        /// The figure's path without its extension.
        path: std::path::PathBuf,
        /// What the plotting said.
        #[source]
        source: ltvid_analysis::AnalysisError,
    },
}

/// A detrended record `(u, y)`.
pub(crate) type Record = (Vec<f64>, Vec<f64>);

/// An analysis failure, without a cause yet.
pub(crate) fn analysis_err(e: impl Into<ltvid_analysis::AnalysisError>) -> PipelineError {
    PipelineError::Analysis {
        cause: None,
        source: e.into(),
    }
}

/// `cause (source)` when there is a cause, else `source`.
fn led_by(cause: &Option<String>, source: &dyn std::fmt::Display) -> String {
    match cause {
        Some(cause) => format!("{cause} ({source})"),
        None => source.to_string(),
    }
}
