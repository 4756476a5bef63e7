//! The whole output predicted on a record (`docs/method.md`, "The full-output model"): the
//! LTV model's `h(p) + y_d` with its band and the equivalent circuit's voltage, from the
//! record's input and scheduling column alone, and their errors against the measured
//! output over the whole record and per bin of the scheduling variable.

use serde::Serialize;

use crate::pipeline::analyse::full_output::{full_output, on_full_output};
use crate::pipeline::analyse::lpv_model::LpvModel;
use crate::pipeline::data::load::Loaded;
use crate::pipeline::model::delay::delayed;
use crate::pipeline::{PipelineError, analysis_err};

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
    /// Share of samples inside `y_hat +- 2 std` (`None` without a band).
    pub coverage_2std: Option<f64>,
    /// `(lo, hi, samples, rms)` per equal bin of the record's scheduling range.
    pub bins: Vec<(f64, f64, usize, f64)>,
}

/// The whole output of the models on a record.
#[derive(Debug, Clone, PartialEq)]
pub struct WholePrediction {
    /// The measured output.
    pub y_measured: Vec<f64>,
    /// The LTV model's whole output and its std (`None` without a static map).
    pub y_full: Option<(Vec<f64>, Vec<f64>)>,
    /// The equivalent circuit's (`None` without one in the model).
    pub y_ecm: Option<Vec<f64>>,
    /// Each model's errors, the LTV model's first.
    pub errors: Vec<OutputErrors>,
    /// `whole_output_unstable` when the model's frozen poles are unstable on the record.
    pub warning: Option<crate::pipeline::warning::Warning>,
}

/// The errors of `y_hat` (with its std when given) against `y` along `p`.
pub fn output_errors(
    model: &str,
    (y, y_hat, std): (&[f64], &[f64], Option<&[f64]>),
    p: &[f64],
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

/// The whole output of `model`'s LTV part (with a static map) and circuit (when it has
/// one) on `loaded` (`None` when it has neither).
pub(crate) fn whole_prediction(
    model: &LpvModel,
    loaded: &Loaded,
    allow_extrapolation: bool,
) -> Result<Option<WholePrediction>, PipelineError> {
    if model.static_map.is_none() && model.ecm.is_none() {
        return Ok(None);
    }
    let (u, p, ts) = (&loaded.u[..], &loaded.scheduling[..], loaded.ts);
    let mut warning = None;
    let y_full = match &model.static_map {
        Some(_) => {
            let full = full_output(model, (u, p, ts), allow_extrapolation)?;
            warning = on_full_output(&full, "this record");
            Some((full.y_full, full.y_full_std))
        }
        None => None,
    };
    let y_ecm = match &model.ecm {
        Some(table) => {
            let circuit = table.circuit().map_err(PipelineError::Config)?;
            let input = delayed(u, ts, model.delay_s.unwrap_or(0.0));
            Some(circuit.simulate(&input, p, ts).map_err(analysis_err)?)
        }
        None => None,
    };
    let mut errors = Vec::new();
    if let Some((y_hat, std)) = &y_full {
        errors.push(output_errors("ltvid", (&loaded.y, y_hat, Some(std)), p));
    }
    if let Some(y_hat) = &y_ecm {
        errors.push(output_errors("ecm", (&loaded.y, y_hat, None), p));
    }
    Ok(Some(WholePrediction {
        y_measured: loaded.y.clone(),
        y_full,
        y_ecm,
        errors,
        warning,
    }))
}

/// `predicted_full_output.csv`: `t`, `y_measured`, then `y_full`, `y_full_std` and `y_ecm`
/// as the model has them, at every sample.
pub fn whole_prediction_csv(whole: &WholePrediction, ts: f64) -> Result<Vec<u8>, PipelineError> {
    let mut header = vec!["t".to_string(), "y_measured".to_string()];
    if whole.y_full.is_some() {
        header.extend(["y_full".to_string(), "y_full_std".to_string()]);
    }
    if whole.y_ecm.is_some() {
        header.push("y_ecm".into());
    }
    let rows = (0..whole.y_measured.len()).map(|k| {
        let mut row = vec![k as f64 * ts, whole.y_measured[k]];
        if let Some((y, s)) = &whole.y_full {
            row.extend([y[k], s[k]]);
        }
        if let Some(y) = &whole.y_ecm {
            row.push(y[k]);
        }
        row
    });
    crate::pipeline::table::csv(&header, rows)
}
