//! An experiment of several records (`[data] csv = ["a.csv", "b.csv"]`): one experiment per
//! record, and the error of a stage that reads one.

use crate::pipeline::PipelineError;
use crate::pipeline::config::ExperimentConfig;

impl ExperimentConfig {
    /// One experiment per CSV file of `[data] csv`, each named `<name>_<file stem>` (the
    /// experiment itself when it has one file or is simulated).
    pub fn records(&self) -> Vec<ExperimentConfig> {
        let Some(data) = self.data.as_ref().filter(|d| d.csv.all().len() > 1) else {
            return vec![self.clone()];
        };
        data.csv
            .all()
            .iter()
            .map(|csv| {
                let mut one = self.clone();
                let stem = csv.file_stem().map(|s| s.to_string_lossy().to_string());
                one.name = format!("{}_{}", self.name, stem.unwrap_or_default());
                if let Some(d) = one.data.as_mut() {
                    d.csv = csv.clone().into();
                }
                one
            })
            .collect()
    }

    /// An error when `[data] csv` names several files: a run or a prediction reads one
    /// record (`what` says which); `ltvid run` pools several (`crate::pipeline::pool`).
    pub fn one_record(&self, what: &str) -> Result<(), PipelineError> {
        match self.data.as_ref().map(|d| d.csv.all().len()) {
            Some(count) if count > 1 => Err(PipelineError::Config(format!(
                "[data] csv names {count} records: {what} reads one; `ltvid run` identifies one model from all of them (ltvid::pipeline::pool), or give each record its own experiment (ExperimentConfig::records)"
            ))),
            _ => Ok(()),
        }
    }
}
