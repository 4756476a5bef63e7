//! The LPV model applied along another experiment's slow trajectory (`ltvid predict
//! lpv.json EXPERIMENT.toml`; `docs/method.md`, "The LPV model"): `p(t)` of the new record
//! by the model's own definition of the scheduling variable, the coefficients
//! `a_n(t) = g_n(p(t))` with their std, refused where `p(t)` leaves the identified range
//! (unless extrapolation is allowed, then marked), and on a simulation their errors against
//! the truth, measured as the LTV estimate's (`truth.rs`).

pub mod checks;
pub mod figure;
pub(crate) mod scheduling_error;
pub mod whole;

use ltvid_analysis::{Boundary, band_pass, fit_on_band};

use crate::pipeline::PipelineError;
use crate::pipeline::analyse::lpv_model::LpvModel;
use crate::pipeline::analyse::scheduling::Scheduling;
use crate::pipeline::analyse::{coefficients_at, output_grid};
use crate::pipeline::analysis_err;
use crate::pipeline::config::{DetrendMode, ExperimentConfig, coefficient_named};
use crate::pipeline::data::load::{Loaded, load};
use crate::pipeline::model::estimator::estimator;
use crate::pipeline::model::noise::noise_path;
use crate::pipeline::model::simulate::LoopSimulator;
use crate::pipeline::slow::detrend::{Detrended, scheduling_trend, separate};
use crate::pipeline::slow::leakage::{SlowPartReading, slow_part_warning};
use crate::pipeline::slow::static_map::less_static_map;
use crate::pipeline::slow::tones::{output_tones, with_tones};
use crate::pipeline::warning::{Warning, WarningCode};
use ltvid_estimator::Coefficient;

/// The coefficients predicted along a record.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// Sample time of the record, s.
    pub ts: f64,
    /// Times of the output grid, s.
    pub t: Vec<f64>,
    /// The scheduling variable there.
    pub p: Vec<f64>,
    /// `(name, values, stds)` on the grid: the stds are the LPV weights' posterior.
    pub coefficients: Vec<(String, Vec<f64>, Vec<f64>)>,
    /// `(name, rms)` of each varying coefficient: how far its trajectory strayed from
    /// `g(p)` on the identification record (`residual_rms` of `lpv.json`), the misfit a
    /// band `sqrt(std^2 + rms^2)` adds to the posterior's.
    pub misfit: Vec<(String, f64)>,
    /// Share of the grid where `p` is outside the identified range (only with
    /// extrapolation allowed; else 0).
    pub extrapolated: f64,
    /// Simulations: `(name, error)` against the truth for `a0`..`a2`: a varying
    /// coefficient's RMS over the middle 80 % relative to `max |truth|`, a constant's
    /// relative error (unsigned).
    pub errors: Vec<(String, f64)>,
    /// Simulations: the true `a0`..`a2` on the grid.
    pub truth: Vec<(String, Vec<f64>)>,
    /// The predicted model's output on the record beside the directly identified model's
    /// (small-signal experiments; `None` in large-signal mode, which has no fit).
    pub output: Option<PredictedOutput>,
    /// The whole output in its units (a model with a static map or an equivalent circuit).
    pub whole: Option<whole::WholePrediction>,
    /// How well the record's slow part was separated (small-signal mode).
    pub slow_part: Option<crate::pipeline::slow::leakage::SlowPartReading>,
    /// The std of each scheduling signal's own error that widened the bands, `[p, q]`
    /// (`scheduling_error`; zero where none is known).
    pub scheduling_std: [f64; 2],
    /// The cut-off up to which the output's trend was read between the excitation's lines
    /// (`[detrend] scheduling_cutoff_hz`; `None`: the trend alone, or a scheduling column).
    pub scheduling_between_lines_hz: Option<f64>,
    /// The narrowband tones between the lines fitted beside the model on this record
    /// (`[estimator] tones_hz`).
    pub tones: Vec<crate::pipeline::slow::tones::OutputTone>,
    /// What the prediction's own checks found (`checks`): a fit far below the direct
    /// identification's, a residual that correlates with the input.
    pub warnings: Vec<crate::pipeline::warning::Warning>,
}

/// The output of the predicted LTV model along the new record, and the model identified
/// directly on that record for comparison (`docs/method.md`, "The LPV model").
#[derive(Debug, Clone, PartialEq)]
pub struct PredictedOutput {
    /// The measured small-signal output, band-passed on the band (what `y_hat` is compared
    /// with), at every sample.
    pub measured: Vec<f64>,
    /// The predicted model's simulated output (transient and smooth terms fitted on the
    /// record with the coefficients frozen), at every sample.
    pub predicted: Vec<f64>,
    /// The directly identified model's simulated output, at every sample.
    pub direct: Vec<f64>,
    /// Fit of the predicted model on the band, `1 - RMS(y - y_hat) / RMS(y)`.
    pub fit: f64,
    /// Fit of the directly identified model on the same record.
    pub direct_fit: f64,
    /// The directly identified model's errors against the truth, measured as
    /// [`Prediction::errors`] (simulations).
    pub direct_errors: Vec<(String, f64)>,
    /// The directly identified model's coefficients on the grid, `(name, values, stds)`.
    pub direct_coefficients: Vec<(String, Vec<f64>, Vec<f64>)>,
    /// How closely the estimate's basis on this record follows the predicted trajectories
    /// ([`ltvid_estimator::PrescribedModel::representation_error`]).
    pub representation_error: f64,
    /// The residual tests of the predicted model on this record (`None` when they cannot
    /// be read: no power in the band).
    pub residual_tests: Option<ltvid_analysis::ResidualTests>,
}

/// The scheduling signal of `config`'s record by `model`'s definition (`trend`: the
/// output's slow trend of small-signal detrending), and the cut-off up to which an output
/// trend was read between the excitation's lines (`None`: the trend alone, or a column).
fn scheduling_signal(
    model: &LpvModel,
    config: &ExperimentConfig,
    loaded: &Loaded,
    trend: Option<&Vec<f64>>,
) -> Result<(Vec<f64>, Option<f64>), PipelineError> {
    match model.scheduling.as_str() {
        "output_trend" => {
            if config.detrend.mode != DetrendMode::SmallSignal {
                return Err(PipelineError::Config(
                    "the LPV model is scheduled on the output's slow trend: the experiment needs [detrend] mode = \"small_signal\"".into(),
                ));
            }
            let trend = trend.cloned().ok_or_else(|| {
                PipelineError::Config("the experiment's detrending gave no trend".into())
            })?;
            Ok(scheduling_trend(config, &loaded.y, trend, loaded.ts))
        }
        "output" => Ok((loaded.y.clone(), None)),
        column => {
            let name = column.strip_prefix("column ").unwrap_or(column);
            let given = config
                .data
                .as_ref()
                .and_then(|d| d.scheduling.as_ref())
                .map(|s| s.first());
            if given != Some(name) {
                return Err(PipelineError::Config(format!(
                    "the LPV model is scheduled on the CSV column {name:?}: give it as [data] scheduling"
                )));
            }
            Ok((loaded.scheduling.clone(), None))
        }
    }
}

/// The record's small signal as the run took it (from `y - h(p)` only for a static map
/// given as a table, then `[detrend]`), and how well its slow part was separated.
fn small_signal(
    model: &LpvModel,
    config: &ExperimentConfig,
    loaded: &Loaded,
) -> Result<(Detrended, Option<SlowPartReading>), PipelineError> {
    let taken = model
        .static_map
        .as_ref()
        .filter(|m| m.taken_from_the_output());
    let map = taken.map(|m| m.map()).transpose();
    let map = map.map_err(PipelineError::Config)?;
    let y_small = less_static_map(&loaded.y, &loaded.scheduling, map.as_ref());
    separate(config, &loaded.u, &y_small, loaded.ts)
}

/// Predict `model`'s coefficients along `config`'s record, and in small-signal mode the
/// output of the LTV model they make, beside a model of the same structure identified
/// directly on the record. Errors: a record or detrending the run itself would refuse, a
/// scheduling variable the experiment does not provide, and (without
/// `allow_extrapolation`) a `p(t)` outside the identified range, naming it.
pub fn predict(
    model: &LpvModel,
    config: &ExperimentConfig,
    allow_extrapolation: bool,
) -> Result<Prediction, PipelineError> {
    config.check()?;
    config.one_record("predict (give each record as its own experiment file)")?;
    model.check().map_err(|why| {
        PipelineError::Config(format!("LPV model of {}: {why}", model.experiment))
    })?;
    let loaded = load(config)?;
    let ((u_used, y_used, trends, _), slow_part) = small_signal(model, config, &loaded)?;
    let tones = output_tones(config, &y_used, loaded.ts);
    let resolved = with_tones(config, &tones);
    let config = resolved.as_ref();
    let (signal, between_lines_hz) =
        scheduling_signal(model, config, &loaded, trends.as_ref().map(|t| &t.1))?;
    let second = whole::second_signal(model, config, &loaded)?;
    let n = signal.len();
    let (mut per_sample, outside) =
        per_sample_coefficients(model, (&signal, second), allow_extrapolation)?;
    let sigma = scheduling_error::scheduling_errors(model, config, slow_part.as_ref());
    if sigma.iter().any(|s| *s > 0.0) {
        scheduling_error::widen_coefficients(model, (&signal, second), sigma, &mut per_sample)?;
    }
    // The run's grid; a clamped request is not a prediction's warning.
    let grid = output_grid(config, n, &mut Vec::new());
    let on_grid = |series: &[f64]| grid.iter().map(|i| series[*i]).collect::<Vec<f64>>();
    let coefficients: Vec<(String, Vec<f64>, Vec<f64>)> = per_sample
        .iter()
        .map(|(name, v, s)| (name.clone(), on_grid(v), on_grid(s)))
        .collect();
    let truth = loaded.truth.as_ref().map(|t| &t.truth);
    let errors = match truth {
        Some(truth) => errors_against(&coefficients, &grid, truth, &|name| varying_in(model, name)),
        None => Vec::new(),
    };
    let truth_on_grid = truth.map_or_else(Vec::new, |truth| {
        truth
            .coefficients
            .iter()
            .take(3)
            .enumerate()
            .map(|(order, series)| (Coefficient::a(order).to_string(), on_grid(series)))
            .collect()
    });
    let whole = whole::whole_prediction(model, (&loaded, second, sigma), allow_extrapolation)?;
    let mut warnings: Vec<Warning> = whole.iter().flat_map(|w| w.warnings.clone()).collect();
    warnings.extend(slow_part_warning(config, slow_part.as_ref()));
    let made = (&loaded, &u_used[..], &y_used[..]);
    let output = comparison(model, config, made, (&per_sample, &grid), &mut warnings)?;
    warnings.extend(output.as_ref().map_or_else(Vec::new, checks::on_prediction));
    Ok(Prediction {
        ts: loaded.ts,
        t: grid.iter().map(|i| *i as f64 * loaded.ts).collect(),
        p: on_grid(&signal),
        coefficients,
        extrapolated: grid.iter().filter(|i| outside[**i]).count() as f64 / grid.len() as f64,
        errors,
        truth: truth_on_grid,
        misfit: model
            .varying
            .iter()
            .map(|v| (v.name.clone(), v.residual_rms))
            .collect(),
        warnings,
        slow_part,
        scheduling_std: sigma,
        scheduling_between_lines_hz: between_lines_hz,
        tones,
        output,
        whole,
    })
}

/// A coefficient's `(name, values, stds)` at each sample.
pub(crate) type Trajectory = (String, Vec<f64>, Vec<f64>);

/// Every coefficient's [`Trajectory`] along `(p, q)`, and where a sample lies outside the
/// identified ranges. Errors: a point outside them without `allow_extrapolation`.
fn per_sample_coefficients(
    model: &LpvModel,
    (signal, second): Scheduling<'_>,
    allow_extrapolation: bool,
) -> Result<(Vec<Trajectory>, Vec<bool>), PipelineError> {
    let n = signal.len();
    let mut per_sample: Vec<Trajectory> = Vec::new();
    let mut outside = vec![false; n];
    for (i, p) in signal.iter().enumerate() {
        let point = (*p, second.map(|q| q[i]));
        outside[i] = !model.covers_point(point.0, point.1);
        let values = model.coefficients_at(point, allow_extrapolation)?;
        if per_sample.is_empty() {
            per_sample = values
                .iter()
                .map(|(name, _, _)| (name.clone(), Vec::with_capacity(n), Vec::with_capacity(n)))
                .collect();
        }
        for ((_, v, s), (_, value, std)) in per_sample.iter_mut().zip(values) {
            v.push(value);
            s.push(std);
        }
    }
    Ok((per_sample, outside))
}

/// The small-signal comparison of [`predicted_output`] (`None` in large-signal mode); when
/// it fails for a model of the whole output, `prediction_comparison_failed` instead.
fn comparison(
    model: &LpvModel,
    config: &ExperimentConfig,
    made: (&Loaded, &[f64], &[f64]),
    (per_sample, grid): (&[Trajectory], &[usize]),
    warnings: &mut Vec<Warning>,
) -> Result<Option<PredictedOutput>, PipelineError> {
    if config.detrend.mode == DetrendMode::LargeSignal {
        return Ok(None);
    }
    match predicted_output(model, config, made, per_sample, grid) {
        Ok(output) => Ok(Some(output)),
        // A model of the whole output predicts without the comparison.
        Err(error) if model.static_map.is_some() || model.ecm.is_some() => {
            warnings.push(Warning::new(
                WarningCode::PredictionComparisonFailed,
                format!("the small-signal comparison on this record failed ({error}); the whole output is predicted all the same"),
            ));
            Ok(None)
        }
        Err(error) => Err(error),
    }
}

/// `config` with `model`'s structure (orders, fixed, varying set).
fn with_model_structure(model: &LpvModel, config: &ExperimentConfig) -> ExperimentConfig {
    let mut config = config.clone();
    config.model.na = model.orders[0];
    config.model.nb = model.orders[1];
    config.model.fixed = Some(model.fixed.clone());
    config.model.varying = model.varying.iter().map(|v| v.name.clone()).collect();
    config
}

/// The predicted model's simulated output on the record (through the loop when its
/// controller is known, as the run's fit) and the directly identified model's.
fn predicted_output(
    model: &LpvModel,
    config: &ExperimentConfig,
    (loaded, u_used, y_used): (&Loaded, &[f64], &[f64]),
    per_sample: &[(String, Vec<f64>, Vec<f64>)],
    grid: &[usize],
) -> Result<PredictedOutput, PipelineError> {
    let ts = loaded.ts;
    let config = with_model_structure(model, config);
    let noise_path = noise_path(
        &config,
        loaded.reference.as_deref(),
        &loaded.u,
        &loaded.y,
        ts,
    )?;
    let estimator = estimator(&config, noise_path.feedback.clone())?;
    let estimation = |source| PipelineError::Estimation {
        cause: None,
        source,
    };
    let values: Vec<(ltvid_estimator::Coefficient, &[f64])> = per_sample
        .iter()
        .filter(|(name, _, _)| *name != model.fixed)
        .map(|(name, v, _)| {
            let value: &[f64] = if varying_in(model, name) { v } else { &v[..1] };
            Ok((coefficient_named(name)?, value))
        })
        .collect::<Result<_, PipelineError>>()?;
    let prescribed = estimator
        .prescribed((u_used, y_used, ts), &values)
        .map_err(estimation)?;
    let direct = estimator.fit(u_used, y_used, ts).map_err(estimation)?;
    let controller = noise_path.loop_controller.as_ref();
    let simulate = |estimate: &ltvid_estimator::LtvEstimate, boundary| {
        let simulation = LoopSimulator::new(estimate, controller)
            .and_then(|s| s.simulate(u_used, y_used, boundary))
            .map_err(analysis_err)?;
        let fit = fit_on_band(estimate, y_used, &simulation).map_err(analysis_err)?;
        Ok::<_, PipelineError>((simulation.output, fit))
    };
    let (predicted, fit) = simulate(&prescribed.estimate, Boundary::FitOn(y_used))?;
    let (direct_output, direct_fit) = simulate(&direct, Boundary::FromEstimate)?;
    let grid_t: Vec<f64> = grid.iter().map(|i| *i as f64 * ts).collect();
    let direct_coefficients = coefficients_at(&direct, &grid_t)?;
    let direct_errors = match &loaded.truth {
        Some(truth) => errors_against(&direct_coefficients, grid, &truth.truth, &|name| {
            varying_in(model, name)
        }),
        None => Vec::new(),
    };
    Ok(PredictedOutput {
        measured: band_pass(&prescribed.estimate, y_used).map_err(analysis_err)?,
        predicted,
        direct: direct_output,
        fit,
        direct_fit,
        direct_errors,
        direct_coefficients,
        representation_error: prescribed.representation_error,
        residual_tests: ltvid_analysis::residual_tests(&prescribed.estimate, u_used).ok(),
    })
}

/// Whether `name` is one of `model`'s varying coefficients.
fn varying_in(model: &LpvModel, name: &str) -> bool {
    model.varying.iter().any(|v| v.name == name)
}

/// The predicted coefficients' errors against the truth on the grid
/// ([`crate::pipeline::analyse::errors::errors_at`]).
fn errors_against(
    coefficients: &[(String, Vec<f64>, Vec<f64>)],
    grid: &[usize],
    truth: &ltvid_sim::Truth,
    varying: &dyn Fn(&str) -> bool,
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
    crate::pipeline::analyse::errors::errors_at(&points, truth, varying)
}

/// `prediction.csv`: `t`, `p`, every coefficient, then `<name>_std`, then for each varying
/// coefficient `<name>_std_with_misfit`.
pub fn prediction_csv(prediction: &Prediction) -> Result<Vec<u8>, PipelineError> {
    let mut header = vec!["t".to_string(), "p".to_string()];
    header.extend(prediction.coefficients.iter().map(|c| c.0.clone()));
    header.extend(
        prediction
            .coefficients
            .iter()
            .map(|c| format!("{}_std", c.0)),
    );
    let misfit: Vec<(&Vec<f64>, f64)> = prediction
        .misfit
        .iter()
        .filter_map(|(name, rms)| {
            let c = prediction.coefficients.iter().find(|c| &c.0 == name)?;
            header.push(format!("{name}_std_with_misfit"));
            Some((&c.2, *rms))
        })
        .collect();
    let rows = (0..prediction.t.len()).map(|k| {
        let mut row = vec![prediction.t[k], prediction.p[k]];
        row.extend(prediction.coefficients.iter().map(|c| c.1[k]));
        row.extend(prediction.coefficients.iter().map(|c| c.2[k]));
        row.extend(misfit.iter().map(|(std, rms)| std[k].hypot(*rms)));
        row
    });
    crate::pipeline::table::csv(&header, rows)
}

/// `predicted_output.csv`: `t`, the band-passed measured output, the predicted model's
/// output and the directly identified model's, at every sample.
pub fn predicted_output_csv(output: &PredictedOutput, ts: f64) -> Result<Vec<u8>, PipelineError> {
    let header = ["t", "y_measured_band", "y_predicted", "y_direct"].map(String::from);
    let rows = (0..output.measured.len()).map(|k| {
        vec![
            k as f64 * ts,
            output.measured[k],
            output.predicted[k],
            output.direct[k],
        ]
    });
    crate::pipeline::table::csv(&header, rows)
}
