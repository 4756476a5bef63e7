//! The stages: load or simulate, detrend, estimate, analyse.

use std::path::PathBuf;
use std::time::Instant;

use num_complex::Complex64;

use ltvid_analysis::{
    Boundary, LpvFit, PoleTracks, Simulator, band_pass, fit_fourier, fit_on_band, fit_polynomial,
    frozen_poles, frozen_zeros,
};
use ltvid_estimator::{Feedback, Hyper, LtvEstimate, LtvEstimator};
use ltvid_signals::{TrendTerms, detrend};
use ltvid_sim::{Diagnostics as SimDiagnostics, Truth};

use super::PipelineError;
use super::config::{AutoOr, DetrendMode, ExperimentConfig, SchedulingKind};
use super::data::read_csv;
use super::noise::{NoisePath, noise_path};
use super::warnings::{self, ResultView, Warning};

/// The truth of a simulated experiment, on the record.
#[derive(Debug, Clone)]
pub struct SimulatedTruth {
    /// `"pendulum"` or `"rrr_joint"`.
    pub system: &'static str,
    /// The simulator's truth.
    pub truth: Truth,
    /// The reference.
    pub r: Vec<f64>,
    /// Simulator diagnostics.
    pub diagnostics: SimDiagnostics,
}

/// Errors of the estimate against the truth (simulations only).
#[derive(Debug, Clone, PartialEq)]
pub struct TruthErrors {
    /// Per coefficient `(name, error)`: relative error for constants, RMS error over the
    /// middle 80 % relative to `max |truth|` for varying ones.
    pub coefficients: Vec<(String, f64, bool)>,
    /// Median distance of the frozen poles to the true slow-trajectory poles over the
    /// middle 80 %, relative to `pole_scale`.
    pub poles_median: f64,
    /// `sqrt(max |a0| / a2)` of the truth (for the pendulum `sqrt(g / l)`).
    pub pole_scale: f64,
    /// Per constant coefficient `(name, (estimate - truth) / posterior std)`.
    pub z_scores: Vec<(String, f64)>,
}

/// Everything a run produced.
pub struct RunOutput {
    /// Experiment name.
    pub name: String,
    /// Sample time.
    pub ts: f64,
    /// Times (relative to the first time stamp of a data file).
    pub t: Vec<f64>,
    /// The first time stamp of a data file (0 for a simulation).
    pub time_origin_s: f64,
    /// Measured input and output.
    pub u: Vec<f64>,
    /// Measured output.
    pub y: Vec<f64>,
    /// Signals given to the estimator (detrended in small-signal mode).
    pub u_used: Vec<f64>,
    /// Output given to the estimator.
    pub y_used: Vec<f64>,
    /// Trends (small-signal mode).
    pub trends: Option<(Vec<f64>, Vec<f64>)>,
    /// Detrending terms used.
    pub detrend_terms: Option<usize>,
    /// Scheduling signal.
    pub scheduling: Vec<f64>,
    /// The simulated truth.
    pub truth: Option<SimulatedTruth>,
    /// The estimate.
    pub estimate: LtvEstimate,
    /// Sample indices of the output grid.
    pub grid: Vec<usize>,
    /// `(name, values, stds)` on the grid for every coefficient.
    pub coefficients: Vec<(String, Vec<f64>, Vec<f64>)>,
    /// Frozen poles on the grid.
    pub poles: PoleTracks,
    /// Frozen zeros on the grid, tracked, branch-major `[branch][time]` (`nb >= 1`).
    pub zeros: Vec<Vec<Complex64>>,
    /// Fit on the estimation record (`None` in large-signal mode: the band-limited
    /// simulation cannot represent the large non-periodic trend that leaks into the band).
    pub fit_estimation: Option<f64>,
    /// Fit on the validation record.
    pub fit_validation: Option<f64>,
    /// Band-passed measured output and simulated output (estimation record).
    pub simulated: (Vec<f64>, Vec<f64>),
    /// Errors against the truth.
    pub errors: Option<TruthErrors>,
    /// LPV fits (Fourier in an angle, or polynomial) of the varying coefficients against
    /// the scheduling signal.
    pub lpv: Vec<(String, LpvFit)>,
    /// Stage timings in ms.
    pub timings_ms: Vec<(&'static str, f64)>,
    /// The noise model.
    pub noise_path: NoisePath,
    /// The files the run read (no output directory may contain them).
    pub inputs: Vec<PathBuf>,
    /// Warnings on doubtful results (`docs/experiment.md`).
    pub warnings: Vec<Warning>,
    /// The frozen response at 7 times and 30 frequencies (`[analysis] impedance`).
    pub impedance: Vec<ltvid_analysis::FrozenValue>,
}

fn to_hyper(v: AutoOr<f64>) -> Hyper {
    match v {
        AutoOr::Auto => Hyper::Auto,
        AutoOr::Value(x) => Hyper::Fixed(x),
    }
}

fn estimator(config: &ExperimentConfig, feedback: Feedback) -> Result<LtvEstimator, PipelineError> {
    let e = &config.estimator;
    let mut builder = LtvEstimator::builder()
        .method(e.method)
        .weighting(e.weighting)
        .feedback(feedback)
        .orders(config.model.na, config.model.nb)
        .varying(config.model.varying.iter())
        .fixed_if(config.model.fixed.as_deref())
        .band_hz(e.band_hz[0], e.band_hz[1])
        .length_scale(to_hyper(e.length_scale_s))
        .prior(to_hyper(e.prior_std))
        .iwls(e.iwls_iterations)
        .intersample(e.input_intersample)
        .smooth_term(e.smooth_term);
    if let Some(r) = e.transient_terms {
        builder = builder.transient_terms(r);
    }
    builder
        .build()
        .map_err(|err| PipelineError::Config(format!("[model]/[estimator]: {err}")))
}

type Detrended = (
    Vec<f64>,
    Vec<f64>,
    Option<(Vec<f64>, Vec<f64>)>,
    Option<usize>,
);

fn detrend_pair(
    config: &ExperimentConfig,
    u: &[f64],
    y: &[f64],
    ts: f64,
) -> Result<Detrended, PipelineError> {
    match config.detrend.mode {
        DetrendMode::LargeSignal => Ok((u.to_vec(), y.to_vec(), None, None)),
        DetrendMode::SmallSignal => {
            let terms = match config.detrend.terms {
                AutoOr::Value(k) => TrendTerms::Fixed(k),
                AutoOr::Auto => TrendTerms::Auto {
                    max: config.detrend.max_terms,
                },
            };
            let lowest = Some(config.estimator.band_hz[0]);
            let du = detrend(u, ts, terms, lowest)
                .map_err(|e| PipelineError::Config(format!("[detrend] input: {e}")))?;
            let dy = detrend(y, ts, terms, lowest)
                .map_err(|e| PipelineError::Config(format!("[detrend] output: {e}")))?;
            let k = du.terms.max(dy.terms);
            Ok((
                du.detrended,
                dy.detrended,
                Some((du.trend, dy.trend)),
                Some(k),
            ))
        }
    }
}

/// The record of a run, simulated or read.
struct Loaded {
    ts: f64,
    t: Vec<f64>,
    time_origin_s: f64,
    u: Vec<f64>,
    y: Vec<f64>,
    scheduling: Vec<f64>,
    truth: Option<SimulatedTruth>,
    reference: Option<Vec<f64>>,
}

/// Simulate `[simulate]` or read `[data]`.
fn load(config: &ExperimentConfig) -> Result<Loaded, PipelineError> {
    if let Some(experiment) = &config.simulate {
        let record = experiment
            .simulate()
            .map_err(|source| PipelineError::Simulation {
                context: "[simulate]",
                source,
            })?;
        let truth = SimulatedTruth {
            system: match experiment {
                ltvid_sim::Experiment::Pendulum(_) => "pendulum",
                ltvid_sim::Experiment::RrrJoint(_) => "rrr_joint",
            },
            truth: record.truth.clone(),
            r: record.r.clone(),
            diagnostics: record.diagnostics.clone(),
        };
        Ok(Loaded {
            ts: record.ts,
            t: record.t,
            time_origin_s: 0.0,
            u: record.u,
            scheduling: record.y.clone(),
            y: record.y,
            truth: Some(truth),
            reference: Some(record.r),
        })
    } else {
        let data = config.data.as_ref().expect("checked when parsed");
        let m = read_csv(data, &config.base_dir)?;
        Ok(Loaded {
            ts: m.ts,
            t: m.t,
            time_origin_s: m.time_origin_s,
            u: m.u,
            y: m.y,
            scheduling: m.scheduling,
            truth: None,
            reference: m.reference,
        })
    }
}

/// The band fits the sampling, and the record resolves its lower edge (a bin spacing of
/// `1/T` at most `f_min`).
fn check_record(config: &ExperimentConfig, samples: usize, ts: f64) -> Result<(), PipelineError> {
    ltvid_signals::check_band(config.estimator.band_hz, ts)
        .map_err(|e| PipelineError::Config(format!("[estimator] band_hz: {e}")))?;
    let duration = samples as f64 * ts;
    let f_min = config.estimator.band_hz[0];
    if duration * f_min < 1.0 {
        return Err(PipelineError::Config(format!(
            "the record ({duration} s, {samples} samples) is too short for the band starting at {f_min} Hz: it needs at least {} s",
            1.0 / f_min
        )));
    }
    Ok(())
}

/// What the analysis stage produces.
struct Analysed {
    grid: Vec<usize>,
    coefficients: Vec<(String, Vec<f64>, Vec<f64>)>,
    poles: PoleTracks,
    zeros: Vec<Vec<Complex64>>,
    fit_estimation: Option<f64>,
    fit_validation: Option<f64>,
    simulated: (Vec<f64>, Vec<f64>),
}

/// Sample indices of the output grid: `points` (at most the record's samples), evenly
/// spread; a warning when the request was clamped.
fn output_grid(config: &ExperimentConfig, n: usize, warnings: &mut Vec<Warning>) -> Vec<usize> {
    let points = config.analysis.output_points.min(n);
    if points < config.analysis.output_points {
        warnings.push(Warning {
            code: "output_points_clamped",
            message: format!(
                "[analysis] output_points = {} exceeds the {n} samples: the outputs hold {n} points",
                config.analysis.output_points
            ),
        });
    }
    (0..points).map(|i| i * (n - 1) / (points - 1)).collect()
}

/// Coefficients, frozen poles and zeros on the grid; the frequency-domain simulation and
/// its fits on the estimation record and (simulations) on a validation record.
fn analyse(
    config: &ExperimentConfig,
    estimate: &LtvEstimate,
    (u_used, y_used): (&[f64], &[f64]),
    grid: Vec<usize>,
    ts: f64,
) -> Result<Analysed, PipelineError> {
    let grid_t: Vec<f64> = grid.iter().map(|i| *i as f64 * ts).collect();
    let mut coefficients = Vec::new();
    for name in estimate.names() {
        let values = grid_t
            .iter()
            .map(|s| estimate.coefficient(&name, *s))
            .collect::<Result<Vec<_>, _>>();
        let stds = grid_t
            .iter()
            .map(|s| estimate.coefficient_std(&name, *s))
            .collect::<Result<Vec<_>, _>>();
        let (values, stds) = (values.map_err(analysis_err)?, stds.map_err(analysis_err)?);
        coefficients.push((name, values, stds));
    }
    let poles = frozen_poles(estimate, &grid_t).map_err(analysis_err)?;
    let zeros = if config.model.nb > 0 {
        frozen_zeros(estimate, &grid_t).map_err(analysis_err)?
    } else {
        Vec::new()
    };
    let simulator = Simulator::new(estimate).map_err(analysis_err)?;
    let simulation = simulator
        .simulate(u_used, Boundary::FromEstimate)
        .map_err(analysis_err)?;
    let small_signal = config.detrend.mode == DetrendMode::SmallSignal;
    let fit_estimation = if small_signal {
        Some(fit_on_band(estimate, y_used, &simulation).map_err(analysis_err)?)
    } else {
        None
    };
    let measured_band = band_pass(estimate, y_used).map_err(analysis_err)?;
    let fit_validation = match (&config.simulate, config.analysis.validation && small_signal) {
        (Some(experiment), true) => {
            let mut other = experiment.clone();
            let spec = other.multisine_mut();
            spec.seed = spec.seed.wrapping_add(1000);
            let record = other
                .simulate()
                .map_err(|source| PipelineError::Simulation {
                    context: "validation record",
                    source,
                })?;
            let (uv, yv, _, _) = detrend_pair(config, &record.u, &record.y, record.ts)?;
            let sim = simulator
                .simulate(&uv, Boundary::FitOn(&yv))
                .map_err(analysis_err)?;
            Some(fit_on_band(estimate, &yv, &sim).map_err(analysis_err)?)
        }
        _ => None,
    };
    Ok(Analysed {
        grid,
        coefficients,
        poles,
        zeros,
        fit_estimation,
        fit_validation,
        simulated: (measured_band, simulation.output),
    })
}

/// LPV Fourier fits of the varying coefficients against the scheduling signal: its slow
/// part when it is the output and was detrended (the coefficients are functions of the
/// setpoint, and the small signal on the raw angle would bias the fit: errors in the
/// regressor).
fn lpv_fits(
    config: &ExperimentConfig,
    estimate: &LtvEstimate,
    trends: &Option<(Vec<f64>, Vec<f64>)>,
    scheduling: &[f64],
) -> Result<Vec<(String, LpvFit)>, PipelineError> {
    let own_output = config
        .data
        .as_ref()
        .is_none_or(|d| d.scheduling.as_ref().is_none_or(|s| *s == d.output));
    let lpv_signal = match (trends, own_output) {
        (Some((_, y_trend)), true) => y_trend,
        _ => scheduling,
    };
    let step = (scheduling.len() / 4000).max(1);
    let mut lpv = Vec::new();
    for name in &config.model.varying {
        let series = estimate
            .sampled_coefficient(name, 0)
            .map_err(analysis_err)?;
        let p: Vec<f64> = lpv_signal.iter().step_by(step).copied().collect();
        let a: Vec<f64> = series.iter().step_by(step).copied().collect();
        let max = config.analysis.lpv_max_harmonics;
        let fit = match config.scheduling_kind() {
            SchedulingKind::Angle => fit_fourier(&p, &a, max),
            SchedulingKind::Linear => fit_polynomial(&p, &a, max),
        };
        lpv.push((name.clone(), fit.map_err(analysis_err)?));
    }
    Ok(lpv)
}

/// The frozen response for `impedance.csv`: 7 times evenly over the middle 80 % of the
/// record and 30 log-spaced frequencies over the band (empty unless asked for).
fn impedance(
    config: &ExperimentConfig,
    estimate: &LtvEstimate,
) -> Result<Vec<ltvid_analysis::FrozenValue>, PipelineError> {
    let Some(sign) = config.analysis.impedance else {
        return Ok(Vec::new());
    };
    let duration = estimate.duration_s();
    let times: Vec<f64> = (0..7)
        .map(|k| duration * (0.1 + 0.8 * k as f64 / 6.0))
        .collect();
    let [f_min, f_max] = config.estimator.band_hz;
    let frequencies: Vec<f64> = (0..30)
        .map(|k| f_min * (f_max / f_min).powf(k as f64 / 29.0))
        .collect();
    ltvid_analysis::frozen_response(estimate, &times, &frequencies, sign.sign())
        .map_err(analysis_err)
}

/// An error after the signal checks, led by the warnings that explain it (data that cannot
/// identify the model fails somewhere downstream with a message about that place).
fn with_cause(error: PipelineError, warnings: &[Warning]) -> PipelineError {
    let cause: Vec<&str> = warnings
        .iter()
        .filter(|w| {
            matches!(
                w.code,
                "input_not_exciting" | "input_equals_output" | "unstable_growth"
            )
        })
        .map(|w| w.message.as_str())
        .collect();
    if cause.is_empty() {
        return error;
    }
    let cause = cause.join("; ");
    match error {
        PipelineError::Estimation { source, .. } => PipelineError::Estimation {
            cause: Some(cause),
            source,
        },
        PipelineError::Analysis { source, .. } => PipelineError::Analysis {
            cause: Some(cause),
            source,
        },
        other => other,
    }
}

/// Run one experiment; `stage` is called with each stage's name as it starts.
pub fn run_experiment(
    config: &ExperimentConfig,
    stage: &mut dyn FnMut(&'static str),
) -> Result<RunOutput, PipelineError> {
    let mut timings = Vec::new();
    let mut clock = Instant::now();
    let mut lap = |name: &'static str| {
        timings.push((name, clock.elapsed().as_secs_f64() * 1e3));
        clock = Instant::now();
    };

    stage("simulate");
    let loaded = load(config)?;
    lap("simulate");
    let (ts, n) = (loaded.ts, loaded.t.len());
    check_record(config, n, ts)?;
    let mut warnings = warnings::on_settings(config);
    let noise_path = noise_path(
        config,
        loaded.reference.as_deref(),
        &loaded.u,
        &loaded.y,
        ts,
    )?;

    stage("detrend");
    let (u_used, y_used, trends, detrend_terms) = detrend_pair(config, &loaded.u, &loaded.y, ts)?;
    lap("detrend");

    stage("estimate");
    warnings.extend(warnings::on_signals(
        config,
        (&loaded.u, &loaded.y),
        (&u_used, &y_used),
        ts,
    ));
    let estimate = estimator(config, noise_path.feedback.clone())?
        .fit(&u_used, &y_used, ts)
        .map_err(|source| {
            with_cause(
                PipelineError::Estimation {
                    cause: None,
                    source,
                },
                &warnings,
            )
        })?;
    lap("estimate");

    stage("analyse");
    let grid = output_grid(config, n, &mut warnings);
    let analysed = analyse(config, &estimate, (&u_used, &y_used), grid, ts)
        .map_err(|e| with_cause(e, &warnings))?;
    let errors = loaded
        .truth
        .as_ref()
        .map(|truth| truth_errors(&estimate, truth, &analysed.poles, &analysed.grid, ts));
    let lpv = lpv_fits(config, &estimate, &trends, &loaded.scheduling)
        .map_err(|e| with_cause(e, &warnings))?;
    let impedance = impedance(config, &estimate).map_err(|e| with_cause(e, &warnings))?;
    warnings.extend(warnings::on_result(&ResultView {
        config,
        estimate: &estimate,
        poles: &analysed.poles,
        zeros: &analysed.zeros,
        fits: [analysed.fit_estimation, analysed.fit_validation],
        detrend_terms,
    }));
    lap("analyse");

    Ok(RunOutput {
        name: config.name.clone(),
        ts,
        t: loaded.t,
        time_origin_s: loaded.time_origin_s,
        u: loaded.u,
        y: loaded.y,
        u_used,
        y_used,
        trends,
        detrend_terms,
        scheduling: loaded.scheduling,
        truth: loaded.truth,
        estimate,
        grid: analysed.grid,
        coefficients: analysed.coefficients,
        poles: analysed.poles,
        zeros: analysed.zeros,
        fit_estimation: analysed.fit_estimation,
        fit_validation: analysed.fit_validation,
        simulated: analysed.simulated,
        errors,
        lpv,
        timings_ms: timings,
        noise_path,
        inputs: config.inputs(),
        warnings,
        impedance,
    })
}

fn analysis_err(e: impl Into<ltvid_analysis::AnalysisError>) -> PipelineError {
    PipelineError::Analysis {
        cause: None,
        source: e.into(),
    }
}

fn truth_errors(
    estimate: &LtvEstimate,
    truth: &SimulatedTruth,
    poles: &PoleTracks,
    grid: &[usize],
    ts: f64,
) -> TruthErrors {
    let truth = &truth.truth;
    let n = truth.y_slow.len();
    let (lo, hi) = (n / 10, n - n / 10);
    let mut coefficients = Vec::new();
    let mut z_scores = Vec::new();
    let (na, _) = estimate.orders();
    for order in 0..=na.min(2) {
        let name = format!("a{order}");
        let series = &truth.coefficients[order];
        let varying = estimate.is_varying(&name).unwrap_or(false);
        if varying {
            let scale = series.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let se: f64 = (lo..hi)
                .map(|i| {
                    (estimate
                        .coefficient(&name, i as f64 * ts)
                        .unwrap_or(f64::NAN)
                        - series[i])
                        .powi(2)
                })
                .sum();
            coefficients.push((name, (se / (hi - lo) as f64).sqrt() / scale, true));
        } else {
            let mean = series[lo..hi].iter().sum::<f64>() / (hi - lo) as f64;
            let value = estimate.coefficient(&name, 0.0).unwrap_or(f64::NAN);
            let std = estimate.coefficient_std(&name, 0.0).unwrap_or(f64::NAN);
            z_scores.push((name.clone(), (value - mean) / std));
            coefficients.push((name, (value - mean) / mean, false));
        }
    }
    let a0_max = truth.coefficients[0]
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let a2_mean = truth.coefficients[2].iter().sum::<f64>() / n as f64;
    let pole_scale = (a0_max / a2_mean).sqrt();
    let mut distances = Vec::new();
    for (g, i) in grid.iter().enumerate() {
        if *i < lo || *i >= hi {
            continue;
        }
        for branch in &poles.branches {
            let p: Complex64 = branch[g];
            let d = truth.poles[*i]
                .iter()
                .map(|q| (p - q).norm())
                .fold(f64::INFINITY, f64::min);
            distances.push(d / pole_scale);
        }
    }
    distances.sort_by(f64::total_cmp);
    TruthErrors {
        coefficients,
        poles_median: distances
            .get(distances.len() / 2)
            .copied()
            .unwrap_or(f64::NAN),
        pole_scale,
        z_scores,
    }
}
