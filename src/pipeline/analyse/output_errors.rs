//! The errors of a model's whole output against the measured output, over the record, in
//! the identified range and per bin of the scheduling variable, and the table of the whole
//! outputs (`docs/method.md`, "The full-output model").

use serde::Serialize;

use crate::pipeline::PipelineError;

/// Bins of the scheduling variable the errors are given in.
pub const ERROR_BINS: usize = 10;

/// The errors of one model's whole output.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OutputErrors {
    /// `"ltvid"` or `"ecm"`.
    pub model: String,
    /// RMS of `y_measured - y_hat` over the record, in the output's units.
    pub rms: f64,
    /// Its largest magnitude.
    pub max: f64,
    /// Mean of `y_measured - y_hat`.
    pub bias: f64,
    /// RMS over the samples whose scheduling variable lies in the identified range.
    pub rms_in_range: f64,
    /// Share of samples inside `y_hat +- 2 std` (`None` without a band).
    pub coverage_2std: Option<f64>,
    /// `(lo, hi, samples, rms)` per equal bin of the record's scheduling range.
    pub bins: Vec<(f64, f64, usize, f64)>,
}

/// The errors of `y_hat` (with its std when given) against `y` along `p`, whose identified
/// range is given.
pub fn output_errors(
    model: &str,
    (y, y_hat, std): (&[f64], &[f64], Option<&[f64]>),
    (p, [range_lo, range_hi]): (&[f64], [f64; 2]),
) -> OutputErrors {
    let error: Vec<f64> = y.iter().zip(y_hat).map(|(a, b)| a - b).collect();
    let n = error.len().max(1) as f64;
    let rms = |e: &mut dyn Iterator<Item = f64>| {
        let (sum, count) = e.fold((0.0, 0usize), |(s, c), v| (s + v * v, c + 1));
        (sum / count.max(1) as f64).sqrt()
    };
    let lo = p.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = p.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let width = (hi - lo) / ERROR_BINS as f64;
    let bins = (0..ERROR_BINS)
        .map(|b| {
            let (from, to) = (lo + b as f64 * width, lo + (b + 1) as f64 * width);
            let inside = |v: f64| v >= from && (v < to || (b + 1 == ERROR_BINS && v <= to));
            let mut errors = p
                .iter()
                .zip(&error)
                .filter(|(v, _)| inside(**v))
                .map(|(_, e)| *e);
            let samples = p.iter().filter(|v| inside(**v)).count();
            (from, to, samples, rms(&mut errors))
        })
        .collect();
    OutputErrors {
        model: model.into(),
        rms: rms(&mut error.iter().copied()),
        rms_in_range: rms(&mut p
            .iter()
            .zip(&error)
            .filter(|(v, _)| (range_lo..=range_hi).contains(*v))
            .map(|(_, e)| *e)),
        max: error.iter().fold(0.0, |m, e| f64::max(m, e.abs())),
        bias: error.iter().sum::<f64>() / n,
        coverage_2std: std.map(|s| {
            let inside = error
                .iter()
                .zip(s)
                .filter(|(e, s)| e.abs() <= 2.0 * **s)
                .count();
            inside as f64 / n
        }),
        bins,
    }
}

/// The errors of the LTV model's whole output `full` (with its std) and of the circuit's
/// `ecm` against `y` along `p` (whose identified range is given), in that order, for
/// those given.
pub fn whole_errors(
    y: &[f64],
    full: Option<(&[f64], &[f64])>,
    ecm: Option<&[f64]>,
    p: (&[f64], [f64; 2]),
) -> Vec<OutputErrors> {
    let mut errors = Vec::new();
    if let Some((y_hat, std)) = full {
        errors.push(output_errors("ltvid", (y, y_hat, Some(std)), p));
    }
    if let Some(y_hat) = ecm {
        errors.push(output_errors("ecm", (y, y_hat, None), p));
    }
    errors
}

/// The whole-output table (`whole_output.csv` of a run, `predicted_full_output.csv` of a
/// prediction): `t`, `y_measured`, then `y_full`, `y_full_std` and `y_ecm` as given, at
/// every sample.
pub fn whole_output_csv(
    ts: f64,
    measured: &[f64],
    full: Option<(&[f64], &[f64])>,
    ecm: Option<&[f64]>,
) -> Result<Vec<u8>, PipelineError> {
    let mut header = vec!["t".to_string(), "y_measured".to_string()];
    if full.is_some() {
        header.extend(["y_full".to_string(), "y_full_std".to_string()]);
    }
    if ecm.is_some() {
        header.push("y_ecm".into());
    }
    let rows = (0..measured.len()).map(|k| {
        let mut row = vec![k as f64 * ts, measured[k]];
        if let Some((y, s)) = full {
            row.extend([y[k], s[k]]);
        }
        if let Some(y) = ecm {
            row.push(y[k]);
        }
        row
    });
    crate::pipeline::table::csv(&header, rows)
}
