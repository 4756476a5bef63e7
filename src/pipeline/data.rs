//! Measured data from a CSV file: columns by name, uniform time checked.

use std::path::Path;

use super::PipelineError;
use super::config::DataConfig;

/// Signals read from a CSV file.
#[derive(Debug, Clone, PartialEq)]
pub struct Measured {
    /// Sample time, s.
    pub ts: f64,
    /// Times.
    pub t: Vec<f64>,
    /// Input.
    pub u: Vec<f64>,
    /// Output.
    pub y: Vec<f64>,
    /// Scheduling signal (the output unless configured).
    pub scheduling: Vec<f64>,
    /// The recorded reference (`[data] reference`).
    pub reference: Option<Vec<f64>>,
}

/// Read `[data]` from `base_dir`.
pub fn read_csv(config: &DataConfig, base_dir: &Path) -> Result<Measured, PipelineError> {
    let path = base_dir.join(&config.csv);
    let shown = path.display().to_string();
    let mut reader = csv::Reader::from_path(&path)
        .map_err(|e| PipelineError::Data(format!("{shown}: cannot open: {e}")))?;
    let headers = reader
        .headers()
        .map_err(|e| PipelineError::Data(format!("{shown}: cannot read the header: {e}")))?
        .clone();
    let column = |name: &str, key: &str| -> Result<usize, PipelineError> {
        headers
            .iter()
            .position(|h| h.trim() == name)
            .ok_or_else(|| {
                PipelineError::Data(format!(
                    "{shown}: no column `{name}` (data.{key}); the header has: {}",
                    headers.iter().collect::<Vec<_>>().join(", ")
                ))
            })
    };
    // (column name, its [data] key) of every signal read, the reference last when given.
    let mut wanted: Vec<(&str, &str)> = vec![
        (&config.time, "time"),
        (&config.input, "input"),
        (&config.output, "output"),
        (
            config.scheduling.as_deref().unwrap_or(&config.output),
            "scheduling",
        ),
    ];
    if let Some(reference) = &config.reference {
        wanted.push((reference, "reference"));
    }
    let indices = wanted
        .iter()
        .map(|(name, key)| column(name, key))
        .collect::<Result<Vec<_>, _>>()?;
    let names: Vec<&str> = wanted.iter().map(|(name, _)| *name).collect();
    let columns = read_columns(&mut reader, &indices, &names, &shown)?;
    let mut columns = columns.into_iter();
    let mut next = || columns.next().unwrap_or_default();
    let (t, u, y, scheduling) = (next(), next(), next(), next());
    let reference = config.reference.as_ref().map(|_| next());
    if t.len() < 2 {
        return Err(PipelineError::Data(format!(
            "{shown}: fewer than two data rows"
        )));
    }
    let ts = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
    if ts.is_nan() || ts <= 0.0 {
        return Err(PipelineError::Data(format!(
            "{shown}: the time column does not increase"
        )));
    }
    for (i, w) in t.windows(2).enumerate() {
        let step = w[1] - w[0];
        if ((step - ts) / ts).abs() > config.time_tolerance {
            return Err(PipelineError::Data(format!(
                "{shown}: line {}: non-uniform time (step {step} s, expected {ts} s within relative {})",
                i + 3,
                config.time_tolerance
            )));
        }
    }
    Ok(Measured {
        ts,
        t,
        u,
        y,
        scheduling,
        reference,
    })
}

/// The numbers of the columns at `indices` (named `names` in messages), row by row.
fn read_columns(
    reader: &mut csv::Reader<std::fs::File>,
    indices: &[usize],
    names: &[&str],
    shown: &str,
) -> Result<Vec<Vec<f64>>, PipelineError> {
    let mut columns: Vec<Vec<f64>> = vec![Vec::new(); indices.len()];
    for (row, record) in reader.records().enumerate() {
        let line = row + 2; // 1-based, after the header
        let record =
            record.map_err(|e| PipelineError::Data(format!("{shown}: line {line}: {e}")))?;
        for (k, c) in indices.iter().enumerate() {
            let field = record.get(*c).unwrap_or("");
            let value: f64 = field.trim().parse().map_err(|_| {
                PipelineError::Data(format!(
                    "{shown}: line {line}, column `{}`: `{field}` is not a number",
                    names[k]
                ))
            })?;
            if !value.is_finite() {
                return Err(PipelineError::Data(format!(
                    "{shown}: line {line}, column `{}`: non-finite value {value}",
                    names[k]
                )));
            }
            columns[k].push(value);
        }
    }
    Ok(columns)
}
