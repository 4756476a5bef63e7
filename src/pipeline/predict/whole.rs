//! The whole output predicted on a record (`docs/method.md`, "The full-output model"): the
//! LTV model's `h(p) + y_d` with its band and the equivalent circuit's voltage, from the
//! record's input and scheduling column alone, and their errors against the measured
//! output over the whole record and per bin of the scheduling variable.

use crate::pipeline::PipelineError;
use crate::pipeline::analyse::full_output::{full_output, on_full_output, static_map_warning};
use crate::pipeline::analyse::lpv_model::LpvModel;
pub use crate::pipeline::analyse::output_errors::{
    OutputErrors, output_errors, whole_errors, whole_output_csv,
};
use crate::pipeline::baselines::ecm::ecm_voltage;
use crate::pipeline::config::ExperimentConfig;
use crate::pipeline::data::load::Loaded;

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
    /// `whole_output_unstable` when the model's frozen poles are unstable on the record,
    /// `static_map_mismatch` when its output is off the static map by a gain.
    pub warnings: Vec<crate::pipeline::warning::Warning>,
}

/// The whole output of `model`'s LTV part (with a static map) and circuit (when it has
/// one) on `loaded` (`None` when it has neither), `second` its second scheduling signal
/// ([`second_signal`]), `sigma` the std of each scheduling signal's own error, which widens
/// the LTV model's band (`super::scheduling_error`).
pub(crate) fn whole_prediction(
    model: &LpvModel,
    (loaded, second, sigma): (&Loaded, Option<&[f64]>, [f64; 2]),
    allow_extrapolation: bool,
) -> Result<Option<WholePrediction>, PipelineError> {
    if model.static_map.is_none() && model.ecm.is_none() {
        return Ok(None);
    }
    let (u, p, ts) = (&loaded.u[..], &loaded.scheduling[..], loaded.ts);
    let mut warnings = Vec::new();
    let y_full = match &model.static_map {
        Some(map) => {
            let mut full = full_output(model, (u, (p, second), ts), allow_extrapolation)?;
            warnings.extend(on_full_output(&full, "this record"));
            let place = (&map.source[..], "this record");
            warnings.extend(static_map_warning(&loaded.y, &full, place));
            let band = (&full.y_full[..], &mut full.y_full_std[..]);
            super::scheduling_error::widen_whole(model, (u, (p, second), ts), sigma, band)?;
            Some((full.y_full, full.y_full_std))
        }
        None => None,
    };
    let y_ecm = match &model.ecm {
        Some(table) => Some(ecm_voltage(
            table,
            (u, (p, second), ts),
            model.delay_s.unwrap_or(0.0),
        )?),
        None => None,
    };
    let full = y_full.as_ref().map(|(y, s)| (&y[..], &s[..]));
    let errors = whole_errors(&loaded.y, full, y_ecm.as_deref(), (p, model.range));
    Ok(Some(WholePrediction {
        y_measured: loaded.y.clone(),
        y_full,
        y_ecm,
        errors,
        warnings,
    }))
}

/// The record's second scheduling signal when `model` has one (`None` without).
/// Errors: a model with a second variable on a record whose experiment (`config`) does not
/// give that column as its second `[data] scheduling`.
pub(crate) fn second_signal<'a>(
    model: &LpvModel,
    config: &ExperimentConfig,
    loaded: &'a Loaded,
) -> Result<Option<&'a [f64]>, PipelineError> {
    let Some(second) = &model.second_scheduling else {
        return Ok(None);
    };
    let name = second
        .scheduling
        .strip_prefix("column ")
        .unwrap_or(&second.scheduling);
    let signal = loaded.scheduling_second.as_deref();
    match signal.filter(|_| config.second_scheduling_column() == Some(name)) {
        Some(signal) => Ok(Some(signal)),
        None => Err(PipelineError::Config(format!(
            "the LPV model is scheduled also on the CSV column {name:?}: give it as the second [data] scheduling (scheduling = [first, {name:?}])"
        ))),
    }
}

/// `predicted_full_output.csv` ([`whole_output_csv`] of the prediction).
pub fn whole_prediction_csv(whole: &WholePrediction, ts: f64) -> Result<Vec<u8>, PipelineError> {
    let full = whole.y_full.as_ref().map(|(y, s)| (&y[..], &s[..]));
    whole_output_csv(ts, &whole.y_measured, full, whole.y_ecm.as_deref())
}
