//! The static map's part of the slow stage (`[model] static_map`; `docs/method.md`, "The
//! full-output model"). With a scheduling column that the input itself moves (a state of
//! charge counts the current), the output's static map `h(p(t))` carries fast variations
//! too, `h'(p) p~(t)`: an integrator of the input that no small-signal model of the
//! excitation should have to fit. So with a map given as a table, the small signal is
//! taken from `y - h(p)`. To be estimated, `h` is fitted after the estimate to `y - y_d`
//! (`analyse::full_output`) with nothing taken from `y` before: the map's slope is then
//! part of what the model fits (`docs/method.md` measures the bias; backfitting passes,
//! the small signal of each from `y` less the last map, lowered it on a cell of known
//! circuit but raised the measured cell's held-out error, and are not done).

use std::borrow::Cow;
use std::path::Path;

use ltvid_analysis::full_output::static_map::StaticMap;

use crate::pipeline::PipelineError;
use crate::pipeline::config::{ExperimentConfig, StaticMapSource};

/// Knots of an estimated static map over the identified range.
pub const STATIC_MAP_KNOTS: usize = 40;

/// The scheduling column of `[data] scheduling`, which a static map needs.
pub fn scheduling_column(config: &ExperimentConfig) -> Result<String, PipelineError> {
    config
        .scheduling_column()
        .map(str::to_string)
        .ok_or_else(|| {
            PipelineError::Config(
                "[model] static_map needs the scheduling variable as a CSV column ([data] scheduling): a model of the whole output cannot take its scheduling from the output it predicts".into(),
            )
        })
}

/// The table of `config`'s `[model] static_map = "table.csv"` and its path (`None`
/// without the key, and for `"estimate"`, whose map is fitted after the estimate with
/// nothing taken from the output before). Errors: no scheduling column, a table that
/// cannot be read or lacks its columns.
pub fn first_static_map(config: &ExperimentConfig) -> Result<FirstMap, PipelineError> {
    let Some(source) = &config.model.candidates.static_map else {
        return Ok(None);
    };
    let column = scheduling_column(config)?;
    match source {
        StaticMapSource::Estimate => Ok(None),
        StaticMapSource::Table(path) => {
            let path = config.base_dir.join(path);
            Ok(Some((
                read_table(&path, &column)?,
                path.display().to_string(),
            )))
        }
    }
}

/// The slow stage's static map with its source (a table: `None` without one).
pub type FirstMap = Option<(StaticMap, String)>;

/// [`first_static_map`], and `y` less it along `p`: the output whose small signal the run
/// estimates (`y` itself, not copied, without a table).
pub fn small_output<'a>(
    config: &ExperimentConfig,
    p: &[f64],
    y: &'a [f64],
) -> Result<(FirstMap, Cow<'a, [f64]>), PipelineError> {
    let first = first_static_map(config)?;
    let y_small = match &first {
        Some((map, _)) => Cow::Owned(less_static_map(y, p, Some(map))),
        None => Cow::Borrowed(y),
    };
    Ok((first, y_small))
}

/// `y - h(p)`, the output whose small signal is estimated (`y` itself without a map).
pub fn less_static_map(y: &[f64], p: &[f64], map: Option<&StaticMap>) -> Vec<f64> {
    match map {
        Some(map) => y.iter().zip(p).map(|(v, p)| v - map.eval(*p)).collect(),
        None => y.to_vec(),
    }
}

/// A static map from a CSV with columns `column` (the scheduling variable) and `y`,
/// sorted by `column`.
pub fn read_table(path: &Path, column: &str) -> Result<StaticMap, PipelineError> {
    let shown = path.display().to_string();
    let bad = |why: String| PipelineError::Data(format!("[model] static_map {shown}: {why}"));
    let mut reader = csv::Reader::from_path(path).map_err(|e| bad(e.to_string()))?;
    let headers = reader.headers().map_err(|e| bad(e.to_string()))?.clone();
    let find = |name: &str| {
        headers
            .iter()
            .position(|h| h.trim() == name)
            .ok_or_else(|| {
                let names: Vec<&str> = headers.iter().collect();
                bad(format!(
                    "no column `{name}`; the header has: {}",
                    names.join(", ")
                ))
            })
    };
    let (p_at, y_at) = (find(column)?, find("y")?);
    let mut rows = Vec::new();
    for (line, record) in reader.records().enumerate() {
        let record = record.map_err(|e| bad(e.to_string()))?;
        let number = |at: usize| {
            let value = record.get(at).and_then(|v| v.trim().parse::<f64>().ok());
            value.filter(|v| v.is_finite()).ok_or_else(|| {
                bad(format!(
                    "row {}: not a finite number in column {}",
                    line + 2,
                    at + 1
                ))
            })
        };
        rows.push((number(p_at)?, number(y_at)?));
    }
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    let p = rows.iter().map(|r| r.0).collect();
    let y = rows.iter().map(|r| r.1).collect();
    StaticMap::new(p, y, vec![0.0; rows.len()]).map_err(|e| bad(e.to_string()))
}
