//! The experiment file: every key is in `docs/experiment.md`.

pub(crate) mod analysis;
pub mod data;
pub mod detrend;
mod estimator;
pub(crate) mod locate;
pub(crate) mod names;
mod records;
pub mod structure;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Deserializer};

use ltvid_sim::Experiment;

use crate::pipeline::PipelineError;
pub use crate::pipeline::config::analysis::{
    AnalysisConfig, BaselineConfig, ImpedanceSign, MAX_LPV_HARMONICS, SchedulingKind,
};
pub use crate::pipeline::config::data::{ControllerConfig, DataConfig, SchedulingColumns};
pub use crate::pipeline::config::detrend::{
    DetrendConfig, DetrendMode, SCHEDULING_CUTOFF_SHARE, SMOOTH_CUTOFF_SHARE, SlowPartMethod,
};
pub use crate::pipeline::config::estimator::EstimatorConfig;
use crate::pipeline::config::locate::{describe, key_line, simulate_error};
pub use crate::pipeline::config::names::MAX_NAME_BYTES;
use crate::pipeline::config::names::check_name;
use crate::pipeline::config::structure::{InputOrders, VaryingSets};
pub use crate::pipeline::config::structure::{
    IntersampleSetting, ModelCandidates, StaticMapSource, Structure,
};

/// A number or the word `"auto"`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AutoOr<T> {
    /// Chosen by a criterion.
    Auto,
    /// This value.
    Value(T),
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for AutoOr<T> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Raw<T> {
            Word(String),
            Value(T),
        }
        match Raw::<T>::deserialize(deserializer)? {
            Raw::Value(v) => Ok(AutoOr::Value(v)),
            Raw::Word(w) if w == "auto" => Ok(AutoOr::Auto),
            Raw::Word(w) => Err(serde::de::Error::custom(format!(
                "expected a number or \"auto\", got \"{w}\""
            ))),
        }
    }
}

/// `[model]`: the structure, or candidates to choose from (`crate::pipeline::config::structure`).
#[derive(Debug, Clone, Deserialize)]
#[serde(try_from = "ModelCandidates")]
pub struct ModelConfig {
    /// Output order (default 2).
    pub na: usize,
    /// Input order (default 0).
    pub nb: usize,
    /// Time-varying coefficients (default none).
    pub varying: Vec<String>,
    /// The coefficient fixed to 1 (default `b0` for `nb = 0`, the leading `a<na>` for
    /// `nb >= 1`; report.md names the one used).
    pub fixed: Option<String>,
    /// The keys as written: one value each, or the candidates of a structure search (the
    /// fields above then hold the first candidate until one is chosen).
    pub candidates: ModelCandidates,
}

impl TryFrom<ModelCandidates> for ModelConfig {
    type Error = String;
    fn try_from(candidates: ModelCandidates) -> Result<Self, String> {
        let (na, nb, fixed, varying) = candidates.first();
        Ok(Self {
            na,
            nb,
            varying,
            fixed,
            candidates,
        })
    }
}

/// `[output]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputConfig {
    /// Output directory, relative to the experiment file.
    pub dir: PathBuf,
}

/// One experiment file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentConfig {
    /// Used in output names.
    pub name: String,
    /// A simulated experiment (exactly one of `simulate` and `data`).
    pub simulate: Option<Experiment>,
    /// Measured data.
    pub data: Option<DataConfig>,
    /// Detrending.
    #[serde(default)]
    pub detrend: DetrendConfig,
    /// Model structure.
    pub model: ModelConfig,
    /// Estimator settings.
    pub estimator: EstimatorConfig,
    /// Analysis settings.
    #[serde(default)]
    pub analysis: AnalysisConfig,
    /// Baselines.
    #[serde(default)]
    pub baseline: BaselineConfig,
    /// Output directory.
    pub output: Option<OutputConfig>,
    /// Directory of the experiment file (for relative paths); not a key.
    #[serde(skip)]
    pub base_dir: PathBuf,
    /// The experiment file itself when read from one; not a key.
    #[serde(skip)]
    pub source: Option<PathBuf>,
}

/// The coefficient a `[model]` name (`"a0"`, `"b1"`) stands for; an error naming it.
pub(crate) fn coefficient_named(name: &str) -> Result<ltvid_estimator::Coefficient, PipelineError> {
    ltvid_estimator::Coefficient::try_from(name)
        .map_err(|e| PipelineError::Config(format!("[model]: {e}")))
}

/// [`coefficient_named`] of every name.
pub(crate) fn coefficients_named(
    names: &[String],
) -> Result<Vec<ltvid_estimator::Coefficient>, PipelineError> {
    names.iter().map(|n| coefficient_named(n)).collect()
}

impl ExperimentConfig {
    /// The CSV column of `[data] scheduling` when it is not the output (`None`: the
    /// scheduling variable is the output, or its slow part).
    pub fn scheduling_column(&self) -> Option<&str> {
        let data = self.data.as_ref()?;
        data.scheduling
            .as_ref()
            .map(SchedulingColumns::first)
            .filter(|s| *s != data.output)
    }

    /// The second scheduling column of `[data] scheduling = [first, second]`, when given.
    pub fn second_scheduling_column(&self) -> Option<&str> {
        self.data.as_ref()?.scheduling.as_ref()?.second()
    }

    /// True when `[model]` or `input_intersample = "auto"` give candidates to choose from.
    pub fn searches_structure(&self) -> bool {
        !self.model.candidates.is_single()
            || self.estimator.input_intersample == IntersampleSetting::Auto
    }

    /// This experiment with `structure` as its only one.
    pub fn with_structure(&self, structure: &Structure) -> Self {
        let mut config = self.clone();
        let model = &mut config.model;
        model.na = structure.na;
        model.nb = structure.nb;
        model.fixed = structure.fixed.clone();
        model.varying = structure.varying.clone();
        model.candidates = ModelCandidates {
            na: vec![structure.na],
            nb: InputOrders::Given(vec![structure.nb]),
            fixed: vec![structure.fixed.clone()],
            varying: VaryingSets::Given(vec![structure.varying.clone()]),
            expect: self.model.candidates.expect.clone(),
            static_map: self.model.candidates.static_map.clone(),
        };
        config.estimator.input_intersample = IntersampleSetting::Given(structure.intersample);
        config
    }
}

impl ExperimentConfig {
    /// Parse TOML text; `origin` names the file in messages.
    pub fn from_toml(text: &str, origin: &str, base_dir: &Path) -> Result<Self, PipelineError> {
        let mut config: Self = toml::from_str(text).map_err(|e| {
            // `[simulate]` is read through its `system` tag, which loses the key's
            // position: read it again untagged to point at the offending key.
            let source = simulate_error(text).unwrap_or(e);
            PipelineError::Toml {
                message: describe(&source, text, origin),
                source,
            }
        })?;
        match (&config.simulate, &config.data) {
            (Some(_), Some(_)) => {
                return Err(PipelineError::Config(format!(
                    "{origin}: give exactly one of [simulate] and [data], not both"
                )));
            }
            (None, None) => {
                return Err(PipelineError::Config(format!(
                    "{origin}: give one of [simulate] and [data]"
                )));
            }
            _ => {}
        }
        config.base_dir = base_dir.to_path_buf();
        config.validate().map_err(|(table, key, message)| {
            let line = key_line(text, table, key)
                .map(|l| format!("line {l}: "))
                .unwrap_or_default();
            let table = if table.is_empty() {
                String::new()
            } else {
                format!("[{table}] ")
            };
            PipelineError::Config(format!("{origin}: {line}{table}{key}: {message}"))
        })?;
        Ok(config)
    }

    /// The checks of [`ExperimentConfig::from_toml`] that need no data, on a config built
    /// or changed in code: the run and `predict` make them first, so a config that no file
    /// could give is refused by name before any work.
    pub fn check(&self) -> Result<(), PipelineError> {
        self.validate().map_err(|(table, key, message)| {
            let table = match table {
                "" => String::new(),
                table => format!("[{table}] "),
            };
            PipelineError::Config(format!("{}: {table}{key}: {message}", self.name))
        })
    }

    /// The checks that need no data: `Err((table, key, message))`.
    fn validate(&self) -> Result<(), (&'static str, &'static str, String)> {
        check_name(&self.name).map_err(|message| ("", "name", message))?;
        self.estimator.validate()?;
        let f_min = self.estimator.band_hz[0];
        if let Some(cutoff) = self.detrend.cutoff_hz
            && !(cutoff.is_finite() && cutoff > 0.0 && cutoff < f_min)
        {
            return Err((
                "detrend",
                "cutoff_hz",
                format!(
                    "{cutoff} must lie in (0, f_min = {f_min}) Hz: the slow part stays below the band"
                ),
            ));
        }
        if let Some(cutoff) = self.detrend.scheduling_cutoff_hz
            && !(cutoff.is_finite() && cutoff >= 0.0 && cutoff < self.estimator.band_hz[1])
        {
            return Err((
                "detrend",
                "scheduling_cutoff_hz",
                format!(
                    "{cutoff} must lie in [0, f_max = {}) Hz (0: the trend alone)",
                    self.estimator.band_hz[1]
                ),
            ));
        }
        if self
            .output
            .as_ref()
            .is_some_and(|o| o.dir.as_os_str().is_empty())
        {
            return Err((
                "output",
                "dir",
                "is empty: give a directory (relative to the experiment file), or leave [output] out for out/<name>".into(),
            ));
        }
        if self.analysis.output_points < 2 {
            return Err((
                "analysis",
                "output_points",
                format!("{} must be at least 2", self.analysis.output_points),
            ));
        }
        if self.analysis.lpv_max_harmonics > MAX_LPV_HARMONICS {
            return Err((
                "analysis",
                "lpv_max_harmonics",
                format!(
                    "{} is above the limit {MAX_LPV_HARMONICS}",
                    self.analysis.lpv_max_harmonics
                ),
            ));
        }
        if let Some(data) = &self.data {
            data.validate()?;
        }
        Ok(())
    }

    /// Read and parse a file.
    pub fn read(path: &Path) -> Result<Self, PipelineError> {
        let text = std::fs::read_to_string(path).map_err(|source| PipelineError::File {
            action: "read experiment file",
            path: path.to_path_buf(),
            source,
        })?;
        let base = path.parent().unwrap_or(Path::new("."));
        let mut config = Self::from_toml(&text, &path.display().to_string(), base)?;
        config.source = Some(path.to_path_buf());
        Ok(config)
    }

    /// The files a run reads: the experiment file and the data file. No output directory
    /// may contain them.
    pub fn inputs(&self) -> Vec<PathBuf> {
        let mut inputs: Vec<PathBuf> = self.source.iter().cloned().collect();
        if let Some(data) = &self.data {
            inputs.extend(data.csv.all().iter().map(|csv| self.base_dir.join(csv)));
        }
        inputs
    }

    /// The scheduling variable's kind: as declared, else `angle` when simulated (the
    /// pendulum's and the joint's angle) and `linear` for measured data.
    pub fn scheduling_kind(&self) -> SchedulingKind {
        match (self.analysis.scheduling_kind, &self.simulate) {
            (Some(kind), _) => kind,
            (None, Some(ltvid_sim::Experiment::Battery(_))) => SchedulingKind::Linear,
            (None, Some(_)) => SchedulingKind::Angle,
            (None, None) => SchedulingKind::Linear,
        }
    }

    /// The output directory: `[output] dir`, else `out/<name>`, both relative to the
    /// experiment file's directory.
    pub fn output_dir(&self) -> PathBuf {
        match &self.output {
            Some(o) if o.dir.is_absolute() => o.dir.clone(),
            Some(o) => self.base_dir.join(&o.dir),
            None => self.base_dir.join("out").join(&self.name),
        }
    }

    /// Where `predict` writes without `--out`: the output directory's sibling
    /// `<dir>-predicted`, so a prediction never replaces a run's results.
    pub fn prediction_dir(&self) -> PathBuf {
        self.sibling_dir("predicted")
    }

    /// Where `simulate` writes without `--out`: the output directory's sibling
    /// `<dir>-simulated`, so a simulation never replaces a run's results.
    pub fn simulation_dir(&self) -> PathBuf {
        self.sibling_dir("simulated")
    }

    /// The output directory's sibling `<dir>-<suffix>`.
    fn sibling_dir(&self, suffix: &str) -> PathBuf {
        let dir = self.output_dir();
        let name = dir
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_else(|| self.name.clone());
        dir.with_file_name(format!("{name}-{suffix}"))
    }
}
