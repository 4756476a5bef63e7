//! Measured data from a CSV file: columns by name, uniform time checked.

use std::path::Path;

use crate::pipeline::PipelineError;
use crate::pipeline::config::DataConfig;

/// Signals read from a CSV file.
#[derive(Debug, Clone, PartialEq)]
pub struct Measured {
    /// Sample time, s.
    pub ts: f64,
    /// Times relative to the first time stamp.
    pub t: Vec<f64>,
    /// The first time stamp of the file (s).
    pub time_origin_s: f64,
    /// Input.
    pub u: Vec<f64>,
    /// Output.
    pub y: Vec<f64>,
    /// Scheduling signal (the output unless configured).
    pub scheduling: Vec<f64>,
    /// The second scheduling signal (`[data] scheduling = [first, second]`).
    pub scheduling_second: Option<Vec<f64>>,
    /// The recorded reference (`[data] reference`).
    pub reference: Option<Vec<f64>>,
}

/// The separators a misread header may hold, named in the message.
const OTHER_DELIMITERS: [(char, &str); 3] = [(';', ";"), ('\t', "\\t"), ('|', "|")];

/// [`PipelineError::Csv`] of the reader's error, at `context` (the file and where in it).
fn csv_error(context: String) -> impl FnOnce(csv::Error) -> PipelineError {
    move |source| PipelineError::Csv { context, source }
}

/// Read `[data]` from `base_dir`.
pub fn read_csv(config: &DataConfig, base_dir: &Path) -> Result<Measured, PipelineError> {
    let path = base_dir.join(config.csv.first());
    let shown = path.display().to_string();
    let mut reader = csv::ReaderBuilder::new()
        .delimiter(config.delimiter as u8)
        .from_path(&path)
        .map_err(csv_error(format!("{shown}: cannot open")))?;
    // Bytes, not text: a column ltvid does not read may hold any encoding (a Latin-1
    // comment); the columns it reads are numbers, checked field by field.
    let headers: Vec<String> = reader
        .byte_headers()
        .map_err(csv_error(format!("{shown}: cannot read the header")))?
        .iter()
        .map(|h| String::from_utf8_lossy(h).trim().to_string())
        .collect();
    if let Some(error) = empty_header(&shown, &headers, config) {
        return Err(error);
    }
    let column = |name: &str, key: &str| -> Result<usize, PipelineError> {
        let found: Vec<usize> = (0..headers.len()).filter(|&i| headers[i] == name).collect();
        match found[..] {
            [index] => Ok(index),
            [] => Err(PipelineError::Data(format!(
                "{shown}: no column `{name}` (data.{key}); the header has: {}{}",
                shown_header(&headers),
                delimiter_hint(&headers, config.delimiter)
            ))),
            _ => Err(PipelineError::Data(format!(
                "{shown}: the header names `{name}` (data.{key}) {} times (columns {}): rename the columns so that each name is used once",
                found.len(),
                found
                    .iter()
                    .map(|i| (i + 1).to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ))),
        }
    };
    let wanted = wanted_columns(config);
    let second = config.scheduling.as_ref().and_then(|s| s.second());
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
    let scheduling_second = second.map(|_| next());
    if t.len() < 2 {
        return Err(PipelineError::Data(format!(
            "{shown}: fewer than two data rows"
        )));
    }
    check_uniform_time(&t, config.time_tolerance, &shown)?;
    let ts = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
    let t0 = t[0];
    let t: Vec<f64> = t.iter().map(|v| v - t0).collect();
    Ok(Measured {
        ts,
        t,
        time_origin_s: t0,
        u,
        y,
        scheduling,
        scheduling_second,
        reference,
    })
}

/// `(column name, its [data] key)` of every signal read: time, input, output, scheduling,
/// then the reference and the second scheduling column when given.
fn wanted_columns(config: &DataConfig) -> Vec<(&str, &'static str)> {
    let scheduling = config.scheduling.as_ref();
    let mut wanted: Vec<(&str, &'static str)> = vec![
        (&config.time, "time"),
        (&config.input, "input"),
        (&config.output, "output"),
        (
            scheduling.map_or(&config.output[..], |s| s.first()),
            "scheduling",
        ),
    ];
    wanted.extend(config.reference.as_deref().map(|r| (r, "reference")));
    wanted.extend(
        scheduling
            .and_then(|s| s.second())
            .map(|s| (s, "scheduling")),
    );
    wanted
}

/// When the header is one field holding another separator: say which, and the key.
fn delimiter_hint(headers: &[String], delimiter: char) -> String {
    let [only] = headers else {
        return String::new();
    };
    OTHER_DELIMITERS
        .iter()
        .find(|(c, _)| *c != delimiter && only.contains(*c))
        .map(|(_, shown)| {
            format!(
                " (one field: the file seems separated by `{shown}`, not `{}`; set [data] delimiter = \"{shown}\")",
                delimiter.escape_default()
            )
        })
        .unwrap_or_default()
}

/// Every step of `t` equal to the median step within `tolerance` (relative) plus the time
/// stamps' own rounding, or an error naming the line.
fn check_uniform_time(t: &[f64], tolerance: f64, shown: &str) -> Result<(), PipelineError> {
    // The step is checked against the median step, so that missing rows are reported at
    // the line where they are missing (the mean step of a record with a gap is off
    // everywhere). Time stamps far from zero (epoch seconds) carry a rounding error of a few
    // units in the last place of `t`, which the tolerance allows for; the run then works
    // with times relative to the first stamp.
    let mut steps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    steps.sort_by(f64::total_cmp);
    let median = steps[steps.len() / 2];
    if let Some(i) = t.windows(2).position(|w| w[1] <= w[0]) {
        return Err(PipelineError::Data(format!(
            "{shown}: line {}: the time {} s is not after the previous row's {} s: the rows are out of order or repeated (sort the file by time, without duplicates)",
            i + 3,
            t[i + 1],
            t[i]
        )));
    }
    if median.is_nan() || median <= 0.0 {
        return Err(PipelineError::Data(format!(
            "{shown}: the time column does not increase"
        )));
    }
    let magnitude = t[0].abs().max(t[t.len() - 1].abs());
    let rounding = 4.0 * magnitude * f64::EPSILON;
    for (i, w) in t.windows(2).enumerate() {
        let step = w[1] - w[0];
        if (step - median).abs() > tolerance * median + rounding {
            return Err(PipelineError::Data(format!(
                "{shown}: line {}: non-uniform time (step {step} s after the previous row, expected {median} s within relative {}){}",
                i + 3,
                tolerance,
                if step > 1.5 * median {
                    format!(": about {} rows missing", (step / median).round() - 1.0)
                } else {
                    String::new()
                }
            )));
        }
    }
    Ok(())
}

/// The numbers of the columns at `indices` (named `names` in messages), row by row.
fn read_columns(
    reader: &mut csv::Reader<std::fs::File>,
    indices: &[usize],
    names: &[&str],
    shown: &str,
) -> Result<Vec<Vec<f64>>, PipelineError> {
    let mut columns: Vec<Vec<f64>> = vec![Vec::new(); indices.len()];
    for (row, record) in reader.byte_records().enumerate() {
        let line = row + 2; // 1-based, after the header
        let record = record.map_err(|source| PipelineError::Csv {
            context: format!("{shown}: line {line}"),
            source,
        })?;
        for (k, c) in indices.iter().enumerate() {
            let field = String::from_utf8_lossy(record.get(*c).unwrap_or(b""));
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

/// The header's names for a message, at most 400 characters of them (a file without a
/// newline would otherwise be echoed whole).
fn shown_header(headers: &[String]) -> String {
    let joined = headers.join(", ");
    match joined.char_indices().nth(400) {
        Some((cut, _)) => format!(
            "{}... ({} characters in all)",
            &joined[..cut],
            joined.chars().count()
        ),
        None => joined,
    }
}

/// The error of a file whose first line names no column (an empty file).
fn empty_header(shown: &str, headers: &[String], config: &DataConfig) -> Option<PipelineError> {
    headers.iter().all(|h| h.is_empty()).then(|| {
        PipelineError::Data(format!(
            "{shown}: the file is empty or its first line names no column (a CSV with a header line `{},{},...` is expected)",
            config.time, config.input
        ))
    })
}
