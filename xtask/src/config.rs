//! The experiment file (`shared/design/experiment.md`, keys in `docs/experiment.md`).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use ltvid_sim::Experiment;
use serde::Deserialize;

/// `[output]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSection {
    /// Output directory, relative to the experiment file.
    pub dir: PathBuf,
}

/// One experiment file. Sections read by the later stages (`[data]`, `[detrend]`,
/// `[model]`, `[estimator]`) are accepted here as tables and validated by `run`.
#[derive(Debug, Clone, Deserialize)]
#[allow(dead_code)] // data/detrend/model/estimator are read once the pipeline lands
#[serde(deny_unknown_fields)]
pub struct ExperimentFile {
    /// Used in output names.
    pub name: String,
    /// The simulated experiment.
    pub simulate: Option<Experiment>,
    /// Measured data instead of a simulation.
    pub data: Option<toml::Table>,
    /// Detrending settings.
    pub detrend: Option<toml::Table>,
    /// Model structure.
    pub model: Option<toml::Table>,
    /// Estimator settings.
    pub estimator: Option<toml::Table>,
    /// Where outputs go.
    pub output: Option<OutputSection>,
}

impl ExperimentFile {
    /// Read and parse `path`; errors name the file and the offending key.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read experiment file {}", path.display()))?;
        let file: Self = toml::from_str(&text)
            .map_err(|e| anyhow::anyhow!("{}: {}", path.display(), e.to_string().trim_end()))?;
        Ok(file)
    }

    /// The output directory: `[output] dir` relative to the file, or `out/<name>`.
    pub fn output_dir(&self, config_path: &Path) -> PathBuf {
        let base = config_path.parent().unwrap_or(Path::new("."));
        match &self.output {
            Some(o) if o.dir.is_absolute() => o.dir.clone(),
            Some(o) => base.join(&o.dir),
            None => PathBuf::from("out").join(&self.name),
        }
    }
}
