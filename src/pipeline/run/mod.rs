//! The stages: load or simulate, detrend, estimate, analyse.

mod baselines;
pub mod memory;
pub(crate) mod output;
pub mod whole;

use std::borrow::Cow;
use std::time::Instant;

use ltvid_analysis::ResidualTests;
use ltvid_estimator::LtvEstimate;

use crate::pipeline::PipelineError;
pub use crate::pipeline::analyse::errors::TruthErrors;
use crate::pipeline::analyse::errors::truth_errors;
use crate::pipeline::analyse::impedance::frozen_responses;
use crate::pipeline::analyse::{analyse, lpv_fits, output_grid};
use crate::pipeline::checks::intersample::{on_intersample, read_intersample};
use crate::pipeline::checks::{self as warnings, ResultView};
use crate::pipeline::config::ExperimentConfig;
use crate::pipeline::data::check_record_length;
use crate::pipeline::data::load::{Loaded, Trends, load};
use crate::pipeline::data::period::{on_period, period_check};
pub use crate::pipeline::data::truth::SimulatedTruth;
use crate::pipeline::model::delay::delay_stage;
use crate::pipeline::model::estimator::estimator;
pub use crate::pipeline::model::limits::{MAX_PEAK_MEMORY_BYTES, estimated_peak_bytes};
use crate::pipeline::model::limits::{check_memory, check_simulated_memory};
use crate::pipeline::model::noise::{NoisePath, noise_path};
use crate::pipeline::model::search::{
    CandidateFit, StructureSearch, on_search, score, structure_search,
};
use crate::pipeline::run::baselines::baseline_stage;
use crate::pipeline::slow::detrend::{Detrended, separate};
use crate::pipeline::slow::leakage::{SlowPartReading, slow_part_warning};
use crate::pipeline::slow::static_map::{FirstMap, small_output};
use crate::pipeline::slow::tones::{output_tones, with_tones};
use crate::pipeline::warning::{Warning, with_cause};

pub use crate::pipeline::run::output::RunOutput;
use crate::pipeline::run::output::{Made, Results, assemble};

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
/// signals, its failure led by the warnings that explain it; after a structure search, the
/// chosen candidate's fit (the same settings on the same record: not fitted again).
fn estimate_stage(
    config: &ExperimentConfig,
    (loaded, u_used, y_used): (&Loaded, &[f64], &[f64]),
    (noise_path, chosen): (&NoisePath, Option<CandidateFit>),
    warnings: &mut Vec<Warning>,
) -> Result<(LtvEstimate, Option<ResidualTests>), PipelineError> {
    warnings.extend(warnings::on_signals(
        config,
        (&loaded.u, &loaded.y),
        (u_used, y_used),
        loaded.ts,
    ));
    warnings.extend(warnings::capacity::on_record(config, loaded));
    if let Some(fit) = chosen {
        return Ok((fit.estimate, Some(fit.residual_tests)));
    }
    estimator(config, noise_path.feedback.clone())?
        .fit(u_used, y_used, loaded.ts)
        .map_err(|source| {
            let mut causes = warnings.clone();
            let duration_s = loaded.t.len() as f64 * loaded.ts;
            causes.extend(warnings::on_estimation_failure(config, duration_s));
            estimation_error(source, &causes)
        })
        .map(|estimate| (estimate, None))
}

/// The analysis stage: grid, simulation and fits, errors against the truth, LPV fits,
/// frozen responses, residual tests, and the warnings on the result; a failure led by the
/// warnings that explain it. After a structure search, the chosen candidate's simulation
/// and residual tests are taken as they are.
fn analyse_stage(
    config: &ExperimentConfig,
    (loaded, estimate, noise_path): (&Loaded, &LtvEstimate, &NoisePath),
    (u_used, y_used, validation): (&[f64], &[f64], Option<&crate::pipeline::Record>),
    (trends, detrend_terms): (&Trends, Option<usize>),
    (search, residual_tests): (Option<&StructureSearch>, Option<ResidualTests>),
    warnings: &mut Vec<Warning>,
) -> Result<Results, PipelineError> {
    let ts = loaded.ts;
    let grid = output_grid(config, loaded.t.len(), warnings);
    let loop_controller = noise_path.loop_controller.as_ref();
    let mut analysed = analyse(
        config,
        estimate,
        (u_used, y_used, validation),
        (grid, ts),
        (
            loop_controller,
            search.map(StructureSearch::scored).as_ref(),
        ),
    )
    .map_err(|e| with_cause(e, warnings))?;
    warnings.append(&mut analysed.warnings);
    let errors = loaded
        .truth
        .as_ref()
        .map(|truth| truth_errors(estimate, truth, &analysed, ts));
    let scheduling = (&loaded.scheduling[..], loaded.scheduling_second.as_deref());
    let lpv =
        lpv_fits(config, estimate, trends, scheduling).map_err(|e| with_cause(e, warnings))?;
    let lpv_model = crate::pipeline::analyse::lpv_model::lpv_model(
        config,
        estimate,
        &lpv,
        (trends, scheduling, ts),
    )
    .map_err(|e| with_cause(e, warnings))?;
    let frozen = frozen_responses(config, estimate, y_used, loaded.battery.as_ref())
        .map_err(|e| with_cause(e, warnings))?;
    let residual_tests =
        residual_tests.or_else(|| ltvid_analysis::residual_tests(estimate, u_used).ok());
    let (on_estimate, local_left_out_s) = warnings::on_estimate(
        (config, estimate, &noise_path.feedback),
        (u_used, y_used, ts),
        (&analysed.grid, &frozen.values),
    );
    warnings.extend(on_estimate);
    warnings.extend(warnings::on_result(&ResultView {
        config,
        estimate,
        poles: &analysed.poles,
        zeros: &analysed.zeros,
        fits: [analysed.fit_estimation, analysed.fit_validation],
        detrend_terms,
        residual_tests: residual_tests.as_ref(),
        open_loop: loop_controller.is_none(),
    }));
    let other = |s: &_| {
        let scored = score(config, s, (u_used, y_used, ts), noise_path, None);
        scored.ok().map(|(candidate, _)| candidate)
    };
    let intersample = read_intersample(config, (estimate, analysed.fit_estimation), &other);
    warnings.extend(on_intersample(intersample.as_ref()));
    Ok(Results {
        analysed,
        errors,
        lpv,
        lpv_model,
        frozen,
        residual_tests,
        intersample,
        local_left_out_s,
    })
}

/// What [`search_stage`] gives: the validation record, the search, the chosen experiment.
type SearchStage<'a> = (
    Option<crate::pipeline::Record>,
    Option<(StructureSearch, CandidateFit)>,
    Cow<'a, ExperimentConfig>,
);
/// The validation record (simulated once, for the search's candidates and the analysis
/// alike; `lap` "validation"), then the structure search (when `[model]` lists candidates;
/// `stage` and `lap` "search") and the experiment with the chosen structure (`config`
/// itself otherwise).
fn search_stage<'a>(
    config: &'a ExperimentConfig,
    record: (&[f64], &[f64], f64),
    noise_path: &NoisePath,
    (stage, lap): (&mut dyn FnMut(&'static str), &mut dyn FnMut(&'static str)),
) -> Result<SearchStage<'a>, PipelineError> {
    let validation = crate::pipeline::slow::validation::validation_record(config)?;
    if validation.is_some() {
        lap("validation");
    }
    if config.searches_structure() {
        stage("search");
    }
    let searched = structure_search(config, record, noise_path, validation.as_ref())?;
    Ok(match searched {
        Some((search, fit)) => {
            lap("search");
            let chosen = config.with_structure(&search.chosen().structure);
            (validation, Some((search, fit)), Cow::Owned(chosen))
        }
        None => (validation, None, Cow::Borrowed(config)),
    })
}

/// Run one experiment; `stage` is called with each stage's name as it starts.
pub fn run_experiment(
    config: &ExperimentConfig,
    stage: &mut dyn FnMut(&'static str),
) -> Result<RunOutput, PipelineError> {
    let clock = Instant::now();
    config.check()?;
    config.one_record("run_experiment")?;
    // A measured record's first stage is its reading (the `[data]` CSV), not a simulation.
    let first = if config.data.is_some() {
        "read"
    } else {
        "simulate"
    };
    stage(first);
    check_simulated_memory(config)?;
    let loaded = load(config)?;
    let timings = vec![(first, clock.elapsed().as_secs_f64() * 1e3)];
    run_loaded(config, loaded, (timings, Instant::now()), stage)
}

/// What [`record_checks`] gives.
type RecordChecks = (
    NoisePath,
    Option<crate::pipeline::data::period::PeriodCheck>,
    Vec<Warning>,
);

/// The checks of a record before any work on it: its size and memory, its noise path
/// and its excitation's period, with their warnings.
fn record_checks(
    config: &ExperimentConfig,
    loaded: &Loaded,
) -> Result<RecordChecks, PipelineError> {
    let (ts, n) = (loaded.ts, loaded.t.len());
    check_record_length(config, n, ts)?;
    if config.data.is_some() {
        check_memory(config, n, ts)?;
    }
    let reference = loaded.reference.as_deref();
    let noise_path = noise_path(config, reference, &loaded.u, &loaded.y, ts)?;
    let mut warnings = crate::pipeline::model::noise::on_noise_path(&noise_path);
    let period = period_check(config, (reference, &loaded.u), &noise_path.feedback, ts)?;
    warnings.extend(period.as_ref().and_then(|c| on_period(c, ts)));
    Ok((noise_path, period, warnings))
}

/// The slow stage: the output less a table's static map, separated into its small signal
/// and slow part, and how well.
fn slow_stage(
    config: &ExperimentConfig,
    loaded: &Loaded,
) -> Result<(FirstMap, Detrended, Option<SlowPartReading>), PipelineError> {
    let (first, y_small) = small_output(config, &loaded.scheduling, &loaded.y)?;
    let (detrended, reading) = separate(config, &loaded.u, &y_small, loaded.ts)?;
    Ok((first, detrended, reading))
}

/// The warnings before the estimate: the settings', the record's, the slow part's and the
/// structure search's.
fn early_warnings(
    config: &ExperimentConfig,
    record: Vec<Warning>,
    slow_part: Option<&SlowPartReading>,
    search: Option<&StructureSearch>,
) -> Vec<Warning> {
    let mut out = warnings::on_settings(config);
    out.extend(record);
    out.extend(slow_part_warning(config, slow_part));
    out.extend(search.and_then(on_search));
    out
}

/// The run from its record on: what [`run_experiment`] does after simulating or reading,
/// and [`crate::pipeline::run::memory::run_record`] after taking a record from memory.
/// `lap`'s state (the timings so far and the clock) carries over.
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
    let ts = loaded.ts;
    let (noise_path, excitation_period, warnings) = record_checks(config, &loaded)?;
    lap("checks");

    stage("detrend");
    let (first, (u_used, y_used, trends, detrend_terms), slow_part) = slow_stage(config, &loaded)?;
    let tones = output_tones(config, &y_used, ts);
    let config = with_tones(config, &tones);
    let config = config.as_ref();
    lap("detrend");
    let (u_used, delay) = delay_stage(config, (u_used, &y_used, ts), &noise_path, &mut lap)?;

    let (validation, searched, config) = search_stage(
        config,
        (&u_used, &y_used, ts),
        &noise_path,
        (stage, &mut lap),
    )?;
    let config = config.as_ref();
    let (search, chosen) = searched.unzip();
    let mut warnings = early_warnings(config, warnings, slow_part.as_ref(), search.as_ref());

    stage("estimate");
    let (estimate, residual_tests) = estimate_stage(
        config,
        (&loaded, &u_used, &y_used),
        (&noise_path, chosen),
        &mut warnings,
    )?;
    lap("estimate");

    stage("analyse");
    let mut results = analyse_stage(
        config,
        (&loaded, &estimate, &noise_path),
        (&u_used, &y_used, validation.as_ref()),
        (&trends, detrend_terms),
        (search.as_ref(), residual_tests),
        &mut warnings,
    )?;
    lap("analyse");

    let made = (&loaded, &delay, first.as_ref(), &mut results.lpv_model);
    let whole = whole::whole_output_stage(config, made, (&mut warnings, &mut lap))?;
    let (baseline, nonparametric) = baseline_stage(
        config,
        (&loaded, &u_used, &y_used),
        (&noise_path, &estimate, &results.frozen.truth),
        (stage, &mut lap),
    )?;

    Ok(assemble(
        config,
        loaded,
        Made {
            used: (u_used, y_used, trends, detrend_terms),
            slow_part,
            tones,
            delay,
            search,
            estimate,
            results,
            baselines: (baseline, nonparametric),
            whole,
            checks: (noise_path, excitation_period, warnings),
            timings,
        },
    ))
}
