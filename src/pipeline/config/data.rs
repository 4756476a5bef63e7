//! `[data]` of an experiment file: the CSV, its columns, and the loop's controller (see
//! `docs/experiment.md`).

use std::path::{Path, PathBuf};

use serde::{Deserialize, Deserializer};

use ltvid_estimator::Controller;

use crate::pipeline::config::AutoOr;

fn no_delay() -> AutoOr<f64> {
    AutoOr::Value(0.0)
}

/// `[data] csv`: one CSV path or a non-empty list of them (the first is the record a run
/// of one record reads).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CsvFiles(Vec<PathBuf>);

impl CsvFiles {
    /// The first file (the only one of a run of one record).
    pub fn first(&self) -> &Path {
        &self.0[0]
    }

    /// Every file, in the order given.
    pub fn all(&self) -> &[PathBuf] {
        &self.0
    }
}

impl From<PathBuf> for CsvFiles {
    fn from(path: PathBuf) -> Self {
        Self(vec![path])
    }
}

impl<'de> Deserialize<'de> for CsvFiles {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum OneOrMany {
            One(PathBuf),
            Many(Vec<PathBuf>),
        }
        match OneOrMany::deserialize(deserializer)
            .map_err(|_| serde::de::Error::custom("expected a file name or a list of file names"))?
        {
            OneOrMany::One(path) => Ok(Self(vec![path])),
            OneOrMany::Many(paths) if paths.is_empty() => Err(serde::de::Error::custom(
                "the list of CSV files is empty: give at least one",
            )),
            OneOrMany::Many(paths) => Ok(Self(paths)),
        }
    }
}

/// `[data] scheduling`: one column, or a list of two (`["soc", "temp_c"]`: the LPV maps
/// `g_n(p, q)` of both, `docs/method.md` "A second scheduling variable"); the first is the
/// variable of the ranges, the static map and the figures.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SchedulingColumns {
    first: String,
    second: Option<String>,
}

impl SchedulingColumns {
    /// The first (or only) column.
    pub fn first(&self) -> &str {
        &self.first
    }

    /// The second column, when two are given.
    pub fn second(&self) -> Option<&str> {
        self.second.as_deref()
    }
}

impl From<&str> for SchedulingColumns {
    fn from(name: &str) -> Self {
        Self {
            first: name.to_string(),
            second: None,
        }
    }
}

impl<'de> Deserialize<'de> for SchedulingColumns {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum OneOrMany {
            One(String),
            Many(Vec<String>),
        }
        let names = match OneOrMany::deserialize(deserializer).map_err(|_| {
            serde::de::Error::custom("expected a column name or a list of two column names")
        })? {
            OneOrMany::One(name) => vec![name],
            OneOrMany::Many(names) => names,
        };
        match names.as_slice() {
            [first] => Ok(Self::from(first.as_str())),
            [first, second] if first == second => Err(serde::de::Error::custom(format!(
                "the two scheduling columns are both {first:?}: give two different columns"
            ))),
            [first, second] => Ok(Self {
                first: first.clone(),
                second: Some(second.clone()),
            }),
            [] => Err(serde::de::Error::custom(
                "the list of scheduling columns is empty: give one or two",
            )),
            more => Err(serde::de::Error::custom(format!(
                "{} scheduling columns: this version schedules on one or two",
                more.len()
            ))),
        }
    }
}

/// One number or a list of one or two (`[data] scheduling_std`).
#[derive(Debug, Clone, PartialEq)]
pub struct OneOrTwo(pub Vec<f64>);

impl<'de> Deserialize<'de> for OneOrTwo {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Given {
            One(f64),
            Many(Vec<f64>),
        }
        let values = match Given::deserialize(deserializer)
            .map_err(|_| serde::de::Error::custom("expected a number or a list of two numbers"))?
        {
            Given::One(value) => vec![value],
            Given::Many(values) => values,
        };
        if !(1..=2).contains(&values.len()) {
            return Err(serde::de::Error::custom(format!(
                "{} numbers: give one per scheduling column (one or two)",
                values.len()
            )));
        }
        if let Some(bad) = values.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
            return Err(serde::de::Error::custom(format!(
                "{bad} must be a finite std, zero or more"
            )));
        }
        Ok(Self(values))
    }
}

/// `[data]`: measured data from a CSV file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataConfig {
    /// CSV path, relative to the experiment file; or several (`csv = ["a.csv", "b.csv"]`:
    /// records of one system, one model from all, docs/method.md "Several records").
    pub csv: CsvFiles,
    /// Time column (default `t`).
    #[serde(default = "default_time")]
    pub time: String,
    /// Input column (default `u`).
    #[serde(default = "default_input")]
    pub input: String,
    /// Output column (default `y`).
    #[serde(default = "default_output")]
    pub output: String,
    /// Column to scatter the coefficients against (default: the output), or two
    /// ([`SchedulingColumns`]).
    #[serde(default)]
    pub scheduling: Option<SchedulingColumns>,
    /// The std of each scheduling column's own error, in its units: one number for the
    /// first column, or a list with one per column (default none: taken as exact). The
    /// bands of a prediction on this record, or of the model identified on it, widen by it
    /// (docs/method.md, "The scheduling variable's own error").
    #[serde(default)]
    pub scheduling_std: Option<OneOrTwo>,
    /// A cell's capacity in Ah, the first scheduling column its state of charge and the
    /// input its current (discharge positive): checked against the record's own
    /// (`crate::pipeline::checks::capacity`; default none: not checked).
    #[serde(default)]
    pub capacity_ah: Option<f64>,
    /// Relative tolerance on the uniformity of the time column (default 1e-6).
    #[serde(default = "default_time_tolerance")]
    pub time_tolerance: f64,
    /// The field delimiter, one ASCII character (default `,`; `;` or a tab for files
    /// written with a decimal comma or by spreadsheets).
    #[serde(default = "default_delimiter")]
    pub delimiter: char,
    /// The delay of the output behind the input, s: a number (default 0), or `"auto"`,
    /// estimated with its std (`crate::pipeline::model::delay`).
    #[serde(default = "no_delay")]
    pub delay_s: AutoOr<f64>,
    /// Column of the recorded reference of a closed loop `u = C (r - y)` (default none:
    /// the loop is taken as open for the noise model).
    #[serde(default)]
    pub reference: Option<String>,
    /// The controller of a closed loop: `"estimate"` (fitted from the reference, input
    /// and output; the default when `reference` is given) or a table
    /// `{ kind = "digital_pid" | "continuous_pid", p, i, d, derivative_filter_hz, ... }`.
    #[serde(default)]
    pub controller: Option<ControllerConfig>,
    /// The excitation's period in seconds, when it is periodic (default none: not
    /// checked). The reference (or an open loop's input) is checked to repeat with it.
    #[serde(default)]
    pub period_s: Option<f64>,
}

/// `[data] controller`: the word `"estimate"` or a controller table.
#[derive(Debug, Clone, PartialEq)]
pub enum ControllerConfig {
    /// `"estimate"`.
    Word(String),
    /// A given controller.
    Given(Controller),
}

impl<'de> Deserialize<'de> for ControllerConfig {
    /// A string is the word; a table is read as a [`Controller`], so that its own error
    /// (a missing or unknown field, an unknown `kind`) reaches the user.
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        match toml::Value::deserialize(deserializer)? {
            toml::Value::String(word) => Ok(Self::Word(word)),
            table @ toml::Value::Table(_) => Controller::deserialize(table)
                .map(Self::Given)
                .map_err(|e| D::Error::custom(format!("controller: {}", e.message()))),
            other => Err(D::Error::custom(format!(
                "controller: expected \"estimate\" or a table {{ kind = \"digital_pid\" | \"continuous_pid\", p, i, d, ... }}, got `{other}`"
            ))),
        }
    }
}

fn default_time() -> String {
    "t".into()
}
fn default_input() -> String {
    "u".into()
}
fn default_output() -> String {
    "y".into()
}
fn default_time_tolerance() -> f64 {
    1e-6
}
fn default_delimiter() -> char {
    ','
}

impl DataConfig {
    /// `scheduling_std` as `[p, q]`, the second 0 when one is given (`None`: none).
    pub fn scheduling_stds(&self) -> Option<[f64; 2]> {
        let std = &self.scheduling_std.as_ref()?.0;
        Some([std[0], std.get(1).copied().unwrap_or(0.0)])
    }

    /// The checks of `[data]` that need no data: `Err((table, key, message))`.
    pub(crate) fn validate(&self) -> Result<(), (&'static str, &'static str, String)> {
        let data = self;
        if !(data.delimiter.is_ascii()
            && !data.delimiter.is_ascii_alphanumeric()
            && !matches!(data.delimiter, '.' | '-' | '+' | '"'))
        {
            return Err((
                "data",
                "delimiter",
                format!(
                    "{:?} must be one ASCII character that is not a letter or digit, such as ',' ';' or '\\t'",
                    data.delimiter
                ),
            ));
        }
        if let AutoOr::Value(delay) = data.delay_s
            && !(delay.is_finite() && delay.abs() <= 1e6)
        {
            return Err((
                "data",
                "delay_s",
                format!("{delay} must be a finite number of seconds or \"auto\""),
            ));
        }
        if !(data.time_tolerance > 0.0 && data.time_tolerance <= 0.5) {
            return Err((
                "data",
                "time_tolerance",
                format!(
                    "{} must lie in (0, 0.5] (a relative tolerance on the time step)",
                    data.time_tolerance
                ),
            ));
        }
        if let Some(capacity) = data.capacity_ah
            && !(capacity.is_finite() && capacity > 0.0)
        {
            return Err((
                "data",
                "capacity_ah",
                format!("{capacity} must be a positive finite number of ampere-hours"),
            ));
        }
        let columns = data
            .scheduling
            .as_ref()
            .map_or(1, |s| 1 + usize::from(s.second().is_some()));
        if let Some(std) = &data.scheduling_std
            && std.0.len() > columns
        {
            return Err((
                "data",
                "scheduling_std",
                format!(
                    "{} numbers for {columns} scheduling column: give one per column",
                    std.0.len()
                ),
            ));
        }
        Ok(())
    }
}
