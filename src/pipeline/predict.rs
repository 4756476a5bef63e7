//! The LPV model applied along another experiment's slow trajectory (`ltvid predict
//! lpv.json EXPERIMENT.toml`; `docs/method.md`, "The LPV model"): `p(t)` of the new record
//! by the model's own definition of the scheduling variable, the coefficients
//! `a_n(t) = g_n(p(t))` with their std, refused where `p(t)` leaves the identified range
//! (unless extrapolation is allowed, then marked), and on a simulation their errors against
//! the truth, measured as the LTV estimate's (`truth.rs`).

use super::PipelineError;
use super::config::{DetrendMode, ExperimentConfig};
use super::detrend::detrend_pair;
use super::lpv_model::LpvModel;
use super::run::load;

/// The coefficients predicted along a record.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// Times of the output grid, s.
    pub t: Vec<f64>,
    /// The scheduling variable there.
    pub p: Vec<f64>,
    /// `(name, values, stds)` on the grid.
    pub coefficients: Vec<(String, Vec<f64>, Vec<f64>)>,
    /// Share of the grid where `p` is outside the identified range (only with
    /// extrapolation allowed; else 0).
    pub extrapolated: f64,
    /// Simulations: `(name, error)` against the truth for `a0`..`a2`: a varying
    /// coefficient's RMS over the middle 80 % relative to `max |truth|`, a constant's
    /// relative error (unsigned).
    pub errors: Vec<(String, f64)>,
}

/// The scheduling signal of `config`'s record by `model`'s definition.
fn scheduling_signal(
    model: &LpvModel,
    config: &ExperimentConfig,
    loaded: &super::run::Loaded,
) -> Result<Vec<f64>, PipelineError> {
    match model.scheduling.as_str() {
        "output_trend" => {
            if config.detrend.mode != DetrendMode::SmallSignal {
                return Err(PipelineError::Config(
                    "the LPV model is scheduled on the output's slow trend: the experiment needs [detrend] mode = \"small_signal\"".into(),
                ));
            }
            let (_, _, trends, _) = detrend_pair(config, &loaded.u, &loaded.y, loaded.ts)?;
            trends.map(|(_, y)| y).ok_or_else(|| {
                PipelineError::Config("the experiment's detrending gave no trend".into())
            })
        }
        "output" => Ok(loaded.y.clone()),
        column => {
            let name = column.strip_prefix("column ").unwrap_or(column);
            let given = config.data.as_ref().and_then(|d| d.scheduling.as_deref());
            if given != Some(name) {
                return Err(PipelineError::Config(format!(
                    "the LPV model is scheduled on the CSV column {name:?}: give it as [data] scheduling"
                )));
            }
            Ok(loaded.scheduling.clone())
        }
    }
}

/// Predict `model`'s coefficients along `config`'s record. Errors: a record or detrending
/// the run itself would refuse, a scheduling variable the experiment does not provide, and
/// (without `allow_extrapolation`) a `p(t)` outside the identified range, naming it.
pub fn predict(
    model: &LpvModel,
    config: &ExperimentConfig,
    allow_extrapolation: bool,
) -> Result<Prediction, PipelineError> {
    let loaded = load(config)?;
    let signal = scheduling_signal(model, config, &loaded)?;
    let n = signal.len();
    let points = config.analysis.output_points.clamp(2, n.max(2));
    let grid: Vec<usize> = (0..points).map(|i| i * (n - 1) / (points - 1)).collect();
    let mut coefficients: Vec<(String, Vec<f64>, Vec<f64>)> = Vec::new();
    let mut outside = 0usize;
    let [lo, hi] = model.range;
    for &i in &grid {
        let p = signal[i];
        if !(lo..=hi).contains(&p) {
            outside += 1;
        }
        let values = model.coefficients_at(p, allow_extrapolation)?;
        if coefficients.is_empty() {
            coefficients = values
                .iter()
                .map(|(name, _, _)| (name.clone(), Vec::new(), Vec::new()))
                .collect();
        }
        for ((_, v, s), (_, value, std)) in coefficients.iter_mut().zip(values) {
            v.push(value);
            s.push(std);
        }
    }
    let errors = match &loaded.truth {
        Some(truth) => errors_against(&coefficients, &grid, &truth.truth, model),
        None => Vec::new(),
    };
    Ok(Prediction {
        t: grid.iter().map(|i| *i as f64 * loaded.ts).collect(),
        p: grid.iter().map(|i| signal[*i]).collect(),
        coefficients,
        extrapolated: outside as f64 / grid.len() as f64,
        errors,
    })
}

/// The predicted coefficients' errors against the truth on the grid
/// ([`super::truth::errors_at`]).
fn errors_against(
    coefficients: &[(String, Vec<f64>, Vec<f64>)],
    grid: &[usize],
    truth: &ltvid_sim::Truth,
    model: &LpvModel,
) -> Vec<(String, f64)> {
    let points: Vec<(String, Vec<(usize, f64)>)> = coefficients
        .iter()
        .map(|(name, values, _)| {
            (
                name.clone(),
                grid.iter().copied().zip(values.iter().copied()).collect(),
            )
        })
        .collect();
    super::truth::errors_at(&points, truth, &|name| {
        model.varying.iter().any(|v| v.name == name)
    })
}

/// `prediction.csv`: `t`, `p`, every coefficient, then `<name>_std`.
pub fn prediction_csv(prediction: &Prediction) -> Result<Vec<u8>, PipelineError> {
    let mut header = vec!["t".to_string(), "p".to_string()];
    header.extend(prediction.coefficients.iter().map(|c| c.0.clone()));
    header.extend(
        prediction
            .coefficients
            .iter()
            .map(|c| format!("{}_std", c.0)),
    );
    let rows = (0..prediction.t.len()).map(|k| {
        let mut row = vec![prediction.t[k], prediction.p[k]];
        row.extend(prediction.coefficients.iter().map(|c| c.1[k]));
        row.extend(prediction.coefficients.iter().map(|c| c.2[k]));
        row
    });
    super::outputs::csv(&header, rows)
}
