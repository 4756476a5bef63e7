//! The experiment pipeline behind `cargo xtask run` and `reproduce`: read an experiment
//! file, simulate or load the data, detrend, estimate, analyse, and write the outputs of
//! `docs/experiment.md` atomically.

pub mod config;
pub mod data;
pub mod figures;
pub mod noise;
pub mod outputs;
pub mod report;
pub mod run;
pub mod staging;
pub mod warnings;

pub use config::ExperimentConfig;
pub use outputs::write_outputs;
pub use run::{RunOutput, run_experiment};

/// What can go wrong in the pipeline; every message is one line naming the problem.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The experiment file (syntax, unknown key, wrong type, inconsistent settings).
    #[error("{0}")]
    Config(String),
    /// Reading measured data.
    #[error("{0}")]
    Data(String),
    /// The simulator.
    #[error("{0}")]
    Simulation(String),
    /// The estimator.
    #[error("estimation failed: {0}")]
    Estimation(String),
    /// The analysis.
    #[error("analysis failed: {0}")]
    Analysis(String),
    /// Files.
    #[error("{0}")]
    Io(String),
}
