//! The stages: load or simulate, detrend, estimate, analyse.

use std::borrow::Cow;
use std::path::PathBuf;
use std::time::Instant;

use num_complex::Complex64;

use ltvid_analysis::{LpvFit, PoleTracks};
use ltvid_estimator::{Feedback, Hyper, LtvEstimate, LtvEstimator};

use super::PipelineError;
use super::analyse::{analyse, lpv_fits, output_grid};
use super::config::{AutoOr, ExperimentConfig, IntersampleSetting};
use super::data::read_csv;
use super::detrend::detrend_pair;
use super::impedance::{BodeMap, ImpedanceErrors, frozen_responses};
use super::limits::check_peak_memory;
pub use super::limits::{MAX_PEAK_MEMORY_BYTES, estimated_peak_bytes};
use super::noise::{NoisePath, noise_path};
use super::period::{on_period, period_check};
use super::search::{StructureSearch, on_search, structure_search};
use super::truth::truth_errors;
pub use super::truth::{SimulatedTruth, TruthErrors};
use super::warnings::{self, ResultView, Warning};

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
    /// True when the scheduling signal is an angle (`[analysis] scheduling_kind`).
    pub scheduling_is_angle: bool,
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
    /// When the fits are those of the closed-loop simulation: the open-loop simulation's
    /// fit on the estimation record, for comparison.
    pub fit_open_loop: Option<f64>,
    /// Band-passed measured output and simulated output (estimation record).
    pub simulated: (Vec<f64>, Vec<f64>),
    /// Errors against the truth.
    pub errors: Option<TruthErrors>,
    /// LPV fits (Fourier in an angle, or polynomial) of the varying coefficients against
    /// the scheduling signal.
    pub lpv: Vec<(String, LpvFit)>,
    /// The LPV model that predicts (`lpv.json`, `super::lpv_model`), with varying
    /// coefficients.
    pub lpv_model: Option<super::lpv_model::LpvModel>,
    /// Stage timings in ms.
    pub timings_ms: Vec<(&'static str, f64)>,
    /// The noise model.
    pub noise_path: NoisePath,
    /// The files the run read (no output directory may contain them).
    pub inputs: Vec<PathBuf>,
    /// Warnings on doubtful results (`docs/experiment.md`).
    pub warnings: Vec<Warning>,
    /// The excitation's period read against the declared one (`super::period`).
    pub excitation_period: Option<super::period::PeriodCheck>,
    /// The structure search, when `[model]` lists candidates (`super::search`).
    pub structure_search: Option<super::search::StructureSearch>,
    /// The residual tests of the estimation record (`ltvid_analysis::residual`).
    pub residual_tests: Option<ltvid_analysis::ResidualTests>,
    /// The residual tests on the validation record (simulations).
    pub validation_residual_tests: Option<ltvid_analysis::ResidualTests>,
    /// The frozen response at 7 times and 30 frequencies (`[analysis] impedance`).
    pub impedance: Vec<ltvid_analysis::FrozenValue>,
    /// Per point of `impedance`: the model misfit's std per real component, from the
    /// residual beyond the sensor noise (`ltvid_analysis::misfit_map`).
    pub impedance_misfit_std: Vec<f64>,
    /// A simulated battery: the true frozen response at the same points `(t, f, value)`.
    pub impedance_truth: Vec<(f64, f64, Complex64)>,
    /// A simulated battery: the errors of the frozen response against the truth.
    pub impedance_errors: Option<ImpedanceErrors>,
    /// The Bode-magnitude map (`[analysis] impedance`).
    pub bode_map: Option<BodeMap>,
    /// Frozen LTI models on windows (`[baseline] windows`, `super::baseline`).
    pub baseline: Option<super::baseline::WindowBaseline>,
    /// The nonparametric response (`[baseline] nonparametric`, `super::nonparametric`).
    pub nonparametric: Option<super::nonparametric::NonparametricBaseline>,
}

fn to_hyper(v: AutoOr<f64>) -> Hyper {
    match v {
        AutoOr::Auto => Hyper::Auto,
        AutoOr::Value(x) => Hyper::Fixed(x),
    }
}

/// The estimator of `config`'s structure and settings (`auto` intersample: band-limited;
/// the structure search resolves it first).
pub(crate) fn estimator(
    config: &ExperimentConfig,
    feedback: Feedback,
) -> Result<LtvEstimator, PipelineError> {
    let e = &config.estimator;
    let mut builder = LtvEstimator::builder()
        .method(e.method)
        .weighting(e.weighting)
        .noise_check(e.noise_check)
        .feedback(feedback)
        .orders(config.model.na, config.model.nb)
        .varying(config.model.varying.iter())
        .fixed_if(config.model.fixed.as_deref())
        .band_hz(e.band_hz[0], e.band_hz[1])
        .length_scale(to_hyper(e.length_scale_s))
        .prior(to_hyper(e.prior_std))
        .iwls(e.iwls_iterations)
        .intersample(match e.input_intersample {
            IntersampleSetting::Given(i) => i,
            IntersampleSetting::Auto => ltvid_estimator::Intersample::BandLimited,
        })
        .smooth_term(e.smooth_term);
    if let Some(r) = e.transient_terms {
        builder = builder.transient_terms(r);
    }
    builder
        .build()
        .map_err(|err| PipelineError::Config(format!("[model]/[estimator]: {err}")))
}

/// The record of a run, simulated or read.
pub(crate) struct Loaded {
    pub(crate) ts: f64,
    pub(crate) t: Vec<f64>,
    pub(crate) time_origin_s: f64,
    pub(crate) u: Vec<f64>,
    pub(crate) y: Vec<f64>,
    pub(crate) scheduling: Vec<f64>,
    pub(crate) truth: Option<SimulatedTruth>,
    pub(crate) reference: Option<Vec<f64>>,
    /// A simulated battery: its frozen impedance is the truth.
    pub(crate) battery: Option<ltvid_sim::BatteryRecord>,
}

/// Simulate `[simulate]` or read `[data]`.
pub(crate) fn load(config: &ExperimentConfig) -> Result<Loaded, PipelineError> {
    if let Some(experiment) = &config.simulate {
        let simulated = experiment
            .simulate()
            .map_err(|source| PipelineError::Simulation {
                context: "[simulate]",
                source,
            })?;
        let record = match simulated {
            ltvid_sim::Simulated::Loop(record) => record,
            ltvid_sim::Simulated::Battery(cell) => {
                return Ok(Loaded {
                    ts: cell.ts,
                    t: cell.t.clone(),
                    time_origin_s: 0.0,
                    u: cell.current.clone(),
                    y: cell.voltage.clone(),
                    scheduling: cell.soc_slow.clone(),
                    truth: None,
                    reference: None,
                    battery: Some(cell),
                });
            }
        };
        let truth = SimulatedTruth {
            system: match experiment {
                ltvid_sim::Experiment::Pendulum(_) => "pendulum",
                _ => "rrr_joint",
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
            battery: None,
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
            battery: None,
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

/// Refuse, before the work, a record whose estimated peak memory is above the limit.
fn check_memory(config: &ExperimentConfig, samples: usize, ts: f64) -> Result<(), PipelineError> {
    let size = estimator(config, Feedback::Open)?
        .problem_size(samples, ts)
        .map_err(|e| PipelineError::Config(format!("[estimator] band_hz: {e}")))?;
    check_peak_memory(samples, size)
}

/// An error after the signal checks, led by the warnings that explain it (data that cannot
/// identify the model fails somewhere downstream with a message about that place).
fn with_cause(error: PipelineError, warnings: &[Warning]) -> PipelineError {
    let cause: Vec<&str> = warnings
        .iter()
        .filter(|w| {
            matches!(
                w.code,
                "input_not_exciting"
                    | "input_equals_output"
                    | "unstable_growth"
                    | "length_scale_short"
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

/// An estimation failure, led by the warnings that explain it.
fn estimation_error(
    source: ltvid_estimator::EstimatorError,
    warnings: &[Warning],
) -> PipelineError {
    with_cause(
        PipelineError::Estimation {
            cause: None,
            source,
        },
        warnings,
    )
}

/// The estimation stage: the warnings on the signals, then the fit of the used (detrended)
/// signals, its failure led by the warnings that explain it.
fn estimate_stage(
    config: &ExperimentConfig,
    (loaded, u_used, y_used): (&Loaded, &[f64], &[f64]),
    noise_path: &NoisePath,
    warnings: &mut Vec<Warning>,
) -> Result<LtvEstimate, PipelineError> {
    warnings.extend(warnings::on_signals(
        config,
        (&loaded.u, &loaded.y),
        (u_used, y_used),
        loaded.ts,
    ));
    estimator(config, noise_path.feedback.clone())?
        .fit(u_used, y_used, loaded.ts)
        .map_err(|source| {
            let mut causes = warnings.clone();
            causes.extend(warnings::on_estimation_failure(config));
            estimation_error(source, &causes)
        })
}

/// A simulated record's size checked against the memory limit before it is simulated, when
/// the simulator will accept it (its own checks name a bad rate or band); a measured record
/// is checked once read.
fn check_simulated_memory(config: &ExperimentConfig) -> Result<(), PipelineError> {
    let Some(experiment) = &config.simulate else {
        return Ok(());
    };
    let (samples, ts) = experiment.record_size();
    if samples >= 2
        && ts.is_finite()
        && ts > 0.0
        && ltvid_signals::check_band(config.estimator.band_hz, ts).is_ok()
        && ltvid_signals::check_band(experiment.multisine().band_hz, ts).is_ok()
    {
        check_memory(config, samples, ts)?;
    }
    Ok(())
}

/// The slow trends of the input and output (small-signal mode).
pub(crate) type Trends = Option<(Vec<f64>, Vec<f64>)>;

/// What the analysis stage gives besides the estimate.
struct Results {
    analysed: super::analyse::Analysed,
    errors: Option<TruthErrors>,
    lpv: Vec<(String, LpvFit)>,
    lpv_model: Option<super::lpv_model::LpvModel>,
    frozen: super::impedance::FrozenResponses,
    residual_tests: Option<ltvid_analysis::ResidualTests>,
}

/// The analysis stage: grid, simulation and fits, errors against the truth, LPV fits,
/// frozen responses, residual tests, and the warnings on the result; a failure led by the
/// warnings that explain it.
fn analyse_stage(
    config: &ExperimentConfig,
    (loaded, estimate, noise_path): (&Loaded, &LtvEstimate, &NoisePath),
    (u_used, y_used): (&[f64], &[f64]),
    (trends, detrend_terms): (&Trends, Option<usize>),
    warnings: &mut Vec<Warning>,
) -> Result<Results, PipelineError> {
    let ts = loaded.ts;
    let grid = output_grid(config, loaded.t.len(), warnings);
    let loop_controller = noise_path.loop_controller.as_ref();
    let mut analysed = analyse(
        config,
        estimate,
        (u_used, y_used),
        grid,
        ts,
        loop_controller,
    )
    .map_err(|e| with_cause(e, warnings))?;
    warnings.append(&mut analysed.warnings);
    let errors = loaded
        .truth
        .as_ref()
        .map(|truth| truth_errors(estimate, truth, &analysed, ts));
    let lpv = lpv_fits(config, estimate, trends, &loaded.scheduling)
        .map_err(|e| with_cause(e, warnings))?;
    let lpv_model =
        super::lpv_model::lpv_model(config, estimate, &lpv, (trends, &loaded.scheduling, ts))
            .map_err(|e| with_cause(e, warnings))?;
    let frozen = frozen_responses(config, estimate, y_used, loaded.battery.as_ref())
        .map_err(|e| with_cause(e, warnings))?;
    let residual_tests = ltvid_analysis::residual_tests(estimate, u_used).ok();
    warnings.extend(warnings::on_result(&ResultView {
        config,
        estimate,
        poles: &analysed.poles,
        zeros: &analysed.zeros,
        fits: [analysed.fit_estimation, analysed.fit_validation],
        detrend_terms,
        residual_tests: residual_tests.as_ref(),
    }));
    Ok(Results {
        analysed,
        errors,
        lpv,
        lpv_model,
        frozen,
        residual_tests,
    })
}

/// The structure search (when `[model]` lists candidates) and the experiment with the
/// chosen structure (`config` itself otherwise).
fn search_stage<'a>(
    config: &'a ExperimentConfig,
    record: (&[f64], &[f64], f64),
    noise_path: &NoisePath,
) -> Result<(Option<StructureSearch>, Cow<'a, ExperimentConfig>), PipelineError> {
    Ok(match structure_search(config, record, noise_path)? {
        Some(search) => {
            let chosen = config.with_structure(&search.chosen().structure);
            (Some(search), Cow::Owned(chosen))
        }
        None => (None, Cow::Borrowed(config)),
    })
}

/// Run one experiment; `stage` is called with each stage's name as it starts.
pub fn run_experiment(
    config: &ExperimentConfig,
    stage: &mut dyn FnMut(&'static str),
) -> Result<RunOutput, PipelineError> {
    let clock = Instant::now();
    stage("simulate");
    check_simulated_memory(config)?;
    let loaded = load(config)?;
    let timings = vec![("simulate", clock.elapsed().as_secs_f64() * 1e3)];
    run_loaded(config, loaded, (timings, Instant::now()), stage)
}

/// The run from its record on: what [`run_experiment`] does after simulating or reading,
/// and [`super::memory::run_record`] after taking a record from memory. `lap`'s state
/// (the timings so far and the clock) carries over.
pub(crate) fn run_loaded(
    config: &ExperimentConfig,
    loaded: Loaded,
    (mut timings, mut clock): (Vec<(&'static str, f64)>, Instant),
    stage: &mut dyn FnMut(&'static str),
) -> Result<RunOutput, PipelineError> {
    let mut lap = |name: &'static str| {
        timings.push((name, clock.elapsed().as_secs_f64() * 1e3));
        clock = Instant::now();
    };
    let (ts, n) = (loaded.ts, loaded.t.len());
    check_record(config, n, ts)?;
    if config.data.is_some() {
        check_memory(config, n, ts)?;
    }
    let mut warnings = Vec::new();
    let reference = loaded.reference.as_deref();
    let noise_path = noise_path(config, reference, &loaded.u, &loaded.y, ts)?;
    warnings.extend(warnings::on_noise_path(&noise_path));
    let excitation_period = period_check(config, (reference, &loaded.u), &noise_path.feedback, ts)?;
    warnings.extend(excitation_period.as_ref().and_then(|c| on_period(c, ts)));

    stage("detrend");
    let (u_used, y_used, trends, detrend_terms) = detrend_pair(config, &loaded.u, &loaded.y, ts)?;
    lap("detrend");

    if config.searches_structure() {
        stage("search");
    }
    let (search, config) = search_stage(config, (&u_used, &y_used, ts), &noise_path)?;
    let config = config.as_ref();
    if search.is_some() {
        lap("search");
    }
    let mut warnings = [
        warnings::on_settings(config),
        warnings,
        search.iter().filter_map(on_search).collect(),
    ]
    .concat();

    stage("estimate");
    let estimate = estimate_stage(
        config,
        (&loaded, &u_used, &y_used),
        &noise_path,
        &mut warnings,
    )?;
    lap("estimate");

    stage("analyse");
    let Results {
        analysed,
        errors,
        lpv,
        lpv_model,
        frozen,
        residual_tests,
    } = analyse_stage(
        config,
        (&loaded, &estimate, &noise_path),
        (&u_used, &y_used),
        (&trends, detrend_terms),
        &mut warnings,
    )?;
    lap("analyse");

    let baselines = config.baseline.windows || config.baseline.nonparametric;
    if baselines {
        stage("baseline");
    }
    let (baseline, nonparametric) = super::baseline::baselines(
        config,
        (&u_used, &y_used, ts),
        (&noise_path.feedback, &estimate),
        (
            loaded.truth.as_ref().map(|t| &t.truth),
            loaded.battery.as_ref(),
            &frozen.truth,
        ),
    )?;
    if baselines {
        lap("baseline");
    }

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
        scheduling_is_angle: config.scheduling_kind() == super::config::SchedulingKind::Angle,
        truth: loaded.truth,
        estimate,
        grid: analysed.grid,
        coefficients: analysed.coefficients,
        poles: analysed.poles,
        zeros: analysed.zeros,
        fit_estimation: analysed.fit_estimation,
        fit_validation: analysed.fit_validation,
        fit_open_loop: analysed.fit_open_loop,
        simulated: analysed.simulated,
        errors,
        lpv,
        lpv_model,
        timings_ms: timings,
        noise_path,
        inputs: config.inputs(),
        warnings,
        excitation_period,
        structure_search: search,
        residual_tests,
        validation_residual_tests: analysed.validation_residual_tests.clone(),
        impedance: frozen.values,
        impedance_misfit_std: frozen.misfit_std,
        impedance_truth: frozen.truth,
        impedance_errors: frozen.errors,
        bode_map: frozen.bode_map,
        baseline,
        nonparametric,
    })
}
