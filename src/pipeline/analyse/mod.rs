//! The analysis stage: coefficients, frozen poles, zeros and responses on the output grid,
//! the frequency-domain simulation and its fits, and the LPV fits.

pub mod circuit;
pub mod errors;
pub mod full_output;
pub mod impedance;
pub mod lpv_model;
pub mod output_errors;
pub mod scheduling;
pub mod tables;

use num_complex::Complex64;

use ltvid_analysis::{
    AnalysisError, Boundary, LpvFit, PoleTracks, Simulator, band_pass, fit_fourier, fit_on_band,
    fit_polynomial, fit_with_second, frozen_poles, frozen_zeros,
};
use ltvid_estimator::{Controller, LtvEstimate};

use crate::pipeline::PipelineError;
use crate::pipeline::Record;
use crate::pipeline::analysis_err;
use crate::pipeline::config::{DetrendMode, ExperimentConfig, SchedulingKind, coefficient_named};
use crate::pipeline::model::simulate::{LoopSimulator, ScoredSimulation};
use crate::pipeline::warning::{Warning, WarningCode};

/// What the analysis stage produces.
pub(crate) struct Analysed {
    pub(crate) grid: Vec<usize>,
    pub(crate) coefficients: Vec<(String, Vec<f64>, Vec<f64>)>,
    pub(crate) poles: PoleTracks,
    pub(crate) zeros: Vec<Vec<Complex64>>,
    pub(crate) fit_estimation: Option<f64>,
    pub(crate) fit_validation: Option<f64>,
    /// The residual tests on the validation record (simulations).
    pub(crate) validation_residual_tests: Option<ltvid_analysis::ResidualTests>,
    /// Closed loop: the open-loop simulation's fit on the estimation record.
    pub(crate) fit_open_loop: Option<f64>,
    /// Band-passed measured output and simulated output (empty when not simulated).
    pub(crate) simulated: (Vec<f64>, Vec<f64>),
    /// `fit_not_computed` when the simulation was skipped.
    pub(crate) warnings: Vec<Warning>,
}

/// Sample indices of the output grid: `points` (at most the record's samples), evenly
/// spread; a warning when the request was clamped.
pub(crate) fn output_grid(
    config: &ExperimentConfig,
    n: usize,
    warnings: &mut Vec<Warning>,
) -> Vec<usize> {
    let points = config.analysis.output_points.min(n);
    if points < config.analysis.output_points {
        warnings.push(Warning {
            code: WarningCode::OutputPointsClamped,
            message: format!(
                "[analysis] output_points = {} exceeds the {n} samples: the outputs hold {n} points",
                config.analysis.output_points
            ),
        });
    }
    config.analysis.grid(n)
}

/// `(name, values, stds)` of each coefficient at the times of a grid.
pub(crate) type CoefficientSeries = Vec<(String, Vec<f64>, Vec<f64>)>;

/// The [`CoefficientSeries`] of every coefficient of `estimate` at `times` (s).
pub(crate) fn coefficients_at(
    estimate: &LtvEstimate,
    times: &[f64],
) -> Result<CoefficientSeries, PipelineError> {
    let mut coefficients = Vec::new();
    for coefficient in estimate.coefficients() {
        let name = coefficient.to_string();
        let values = times
            .iter()
            .map(|s| estimate.coefficient(coefficient, *s))
            .collect::<Result<Vec<_>, _>>();
        let stds = times
            .iter()
            .map(|s| estimate.coefficient_std(coefficient, *s))
            .collect::<Result<Vec<_>, _>>();
        let (values, stds) = (values.map_err(analysis_err)?, stds.map_err(analysis_err)?);
        coefficients.push((name, values, stds));
    }
    Ok(coefficients)
}

/// Said with `fit_not_computed` when the model was simulated in open loop.
const OPEN_LOOP_HINT: &str = ". The simulation ran in open loop, which is ill-conditioned \
    where the model is unstable on part of the record; for a closed loop, `[data] reference` \
    (and `controller`) simulate it through the loop";

/// Coefficients, frozen poles and zeros on the grid; the frequency-domain simulation and
/// its fits on the estimation record and (simulations) on a validation record, or those of
/// the structure search's chosen candidate (`scored`: the same estimate, simulated the same
/// way).
pub(crate) fn analyse(
    config: &ExperimentConfig,
    estimate: &LtvEstimate,
    (u_used, y_used, validation): (&[f64], &[f64], Option<&Record>),
    (grid, ts): (Vec<usize>, f64),
    (loop_controller, scored): (Option<&Controller>, Option<&ScoredSimulation<'_>>),
) -> Result<Analysed, PipelineError> {
    let grid_t: Vec<f64> = grid.iter().map(|i| *i as f64 * ts).collect();
    let coefficients = coefficients_at(estimate, &grid_t)?;
    let poles = frozen_poles(estimate, &grid_t).map_err(analysis_err)?;
    let zeros = if config.model.nb > 0 {
        frozen_zeros(estimate, &grid_t).map_err(analysis_err)?
    } else {
        Vec::new()
    };
    let measured_band = band_pass(estimate, y_used).map_err(analysis_err)?;
    let (fits, warning) = match simulation_fits(
        config,
        estimate,
        (u_used, y_used, validation),
        (loop_controller, scored),
    ) {
        Ok(fits) => (fits, None),
        Err(PipelineError::Analysis {
            source: source @ AnalysisError::SimulationTooLarge { .. },
            ..
        }) => (
            SimulationFits {
                estimation: None,
                validation: None,
                validation_tests: None,
                open_loop_estimation: None,
                output: Vec::new(),
            },
            Some(Warning {
                code: WarningCode::FitNotComputed,
                message: format!(
                    "{source}; the coefficients and poles are unaffected{}",
                    if loop_controller.is_none() {
                        OPEN_LOOP_HINT
                    } else {
                        ""
                    }
                ),
            }),
        ),
        Err(other) => return Err(other),
    };
    Ok(Analysed {
        grid,
        coefficients,
        poles,
        zeros,
        fit_estimation: fits.estimation,
        fit_open_loop: fits.open_loop_estimation,
        fit_validation: fits.validation,
        validation_residual_tests: fits.validation_tests,
        simulated: (measured_band, fits.output),
        warnings: warning.into_iter().collect(),
    })
}

/// The frequency-domain simulation's fits and the simulated output (estimation record).
struct SimulationFits {
    estimation: Option<f64>,
    validation: Option<f64>,
    /// The residual tests on the validation record.
    validation_tests: Option<ltvid_analysis::ResidualTests>,
    /// Closed loop: the open-loop simulation's fit on the estimation record, for
    /// comparison (it is ill-conditioned where the frozen plant is marginal).
    open_loop_estimation: Option<f64>,
    output: Vec<f64>,
}

/// Simulate the estimation record (and, simulated experiments, a validation record with
/// another multisine realisation) and measure the fits: through the loop when its
/// controller is known (`docs/method.md`, "The fit"), else in open loop.
fn simulation_fits(
    config: &ExperimentConfig,
    estimate: &LtvEstimate,
    (u_used, y_used, validation): (&[f64], &[f64], Option<&Record>),
    (loop_controller, scored): (Option<&Controller>, Option<&ScoredSimulation<'_>>),
) -> Result<SimulationFits, PipelineError> {
    if let Some(candidate) = scored {
        return scored_fits(
            estimate,
            (u_used, y_used, validation),
            candidate,
            loop_controller,
        );
    }
    let small_signal = config.detrend.mode == DetrendMode::SmallSignal;
    let fit = |y: &[f64], simulation: &ltvid_analysis::Simulation| {
        fit_on_band(estimate, y, simulation).map_err(analysis_err)
    };
    let simulator = LoopSimulator::new(estimate, loop_controller).map_err(analysis_err)?;
    let simulation = simulator
        .simulate(u_used, y_used, Boundary::FromEstimate)
        .map_err(analysis_err)?;
    let estimation = if small_signal {
        Some(fit(y_used, &simulation)?)
    } else {
        None
    };
    let open_loop_estimation = match small_signal {
        true => open_loop_fit(estimate, (u_used, y_used), loop_controller)?,
        false => None,
    };
    let (validation, validation_tests) = match validation {
        Some((uv, yv)) => {
            let sim = simulator
                .simulate(uv, yv, Boundary::FitOn(yv))
                .map_err(analysis_err)?;
            let tests =
                ltvid_analysis::residual_tests_on(estimate, uv, yv).map_err(analysis_err)?;
            (Some(fit(yv, &sim)?), Some(tests))
        }
        None => (None, None),
    };
    Ok(SimulationFits {
        estimation,
        validation,
        validation_tests,
        open_loop_estimation,
        output: simulation.output,
    })
}

/// Closed loop: the open-loop simulation's fit on the estimation record; `None` in open
/// loop.
fn open_loop_fit(
    estimate: &LtvEstimate,
    (u_used, y_used): (&[f64], &[f64]),
    loop_controller: Option<&Controller>,
) -> Result<Option<f64>, PipelineError> {
    if loop_controller.is_none() {
        return Ok(None);
    }
    let simulation = match Simulator::new(estimate)
        .and_then(|open| open.simulate(u_used, Boundary::FromEstimate))
    {
        Ok(simulation) => simulation,
        // Only the comparison: an open loop too ill-conditioned for GMRES, with no dense
        // fallback, leaves it out and the closed loop's fits stand.
        Err(AnalysisError::SimulationTooLarge { .. }) => return Ok(None),
        Err(other) => return Err(analysis_err(other)),
    };
    Ok(Some(
        fit_on_band(estimate, y_used, &simulation).map_err(analysis_err)?,
    ))
}

/// [`simulation_fits`] of the structure search's chosen candidate: its fits and simulated
/// spectrum as the search scored them (the search runs in small-signal mode only), the
/// output from that spectrum, and what the search does not compute (the open-loop fit, the
/// validation record's residual tests).
fn scored_fits(
    estimate: &LtvEstimate,
    (u_used, y_used, validation): (&[f64], &[f64], Option<&Record>),
    candidate: &ScoredSimulation<'_>,
    loop_controller: Option<&Controller>,
) -> Result<SimulationFits, PipelineError> {
    let output = ltvid_signals::RealDft::cached(u_used.len()).inverse_on_bins(
        &estimate.diagnostics.bins,
        candidate.spectrum.iter().copied(),
    );
    let validation_tests = match validation {
        Some((uv, yv)) => {
            Some(ltvid_analysis::residual_tests_on(estimate, uv, yv).map_err(analysis_err)?)
        }
        None => None,
    };
    Ok(SimulationFits {
        estimation: Some(candidate.fit_estimation),
        validation: candidate.fit_validation,
        validation_tests,
        open_loop_estimation: open_loop_fit(estimate, (u_used, y_used), loop_controller)?,
        output,
    })
}

/// The points an LPV fit is made on ([`lpv_points`]).
pub(crate) struct LpvPoints {
    /// The scheduling signal at every `step`-th sample.
    pub(crate) p: Vec<f64>,
    /// The second scheduling signal there (`[data] scheduling = [first, second]`).
    pub(crate) q: Option<Vec<f64>>,
    /// The decimation.
    pub(crate) step: usize,
    /// `"output_trend"`, `"output"` or `"column <name>"`.
    pub(crate) definition: String,
}

/// The highest power of a second scheduling variable in an LPV map
/// (`ltvid_analysis::fit_with_second`).
pub(crate) const SECOND_MAX_DEGREE: usize = 1;

/// The scheduling signal of the LPV fits, decimated to at most 4000 points, with `p[k]`
/// at sample `k * step`. It is the output's slow part when the scheduling variable is the
/// output and was detrended (the coefficients are functions of the setpoint, and the small
/// signal on the raw angle would bias the fit: errors in the regressor), else the
/// scheduling signal itself; `definition` says which. A second scheduling signal is
/// decimated beside it.
pub(crate) fn lpv_points(
    config: &ExperimentConfig,
    trends: &Option<(Vec<f64>, Vec<f64>)>,
    (scheduling, second): (&[f64], Option<&[f64]>),
) -> LpvPoints {
    let column = config.scheduling_column();
    let (signal, definition) = match (trends, &column) {
        (_, Some(name)) => (scheduling, format!("column {name}")),
        (Some((_, y_trend)), None) => (y_trend.as_slice(), "output_trend".to_string()),
        (None, None) => (scheduling, "output".to_string()),
    };
    let step = (scheduling.len() / 4000).max(1);
    LpvPoints {
        p: signal.iter().step_by(step).copied().collect(),
        q: second.map(|q| q.iter().step_by(step).copied().collect()),
        step,
        definition,
    }
}

/// LPV Fourier (angle) or polynomial fits of the varying coefficients against the
/// scheduling signal of [`lpv_points`] (and the second one, when given).
pub(crate) fn lpv_fits(
    config: &ExperimentConfig,
    estimate: &LtvEstimate,
    trends: &Option<(Vec<f64>, Vec<f64>)>,
    scheduling: (&[f64], Option<&[f64]>),
) -> Result<Vec<(String, LpvFit)>, PipelineError> {
    let points = lpv_points(config, trends, scheduling);
    let mut lpv = Vec::new();
    for name in &config.model.varying {
        let series = estimate
            .sampled_coefficient(coefficient_named(name)?, 0)
            .map_err(analysis_err)?;
        let a: Vec<f64> = series.iter().step_by(points.step).copied().collect();
        let fit = lpv_fit(config, (&points.p, points.q.as_deref()), &a)?;
        lpv.push((name.clone(), fit));
    }
    Ok(lpv)
}

/// The LPV fit of `a` against `p` (and `q`) of `config`'s scheduling kind: Fourier in an
/// angle, polynomial otherwise, the order by BIC up to `lpv_max_harmonics`; a second
/// variable's powers up to [`SECOND_MAX_DEGREE`], added or tensor, by the same BIC.
pub(crate) fn lpv_fit(
    config: &ExperimentConfig,
    (p, q): (&[f64], Option<&[f64]>),
    a: &[f64],
) -> Result<LpvFit, PipelineError> {
    let max = config.analysis.lpv_max_harmonics;
    let angle = config.scheduling_kind() == SchedulingKind::Angle;
    match (q, angle) {
        (Some(q), _) => {
            let bases = config.analysis.second_basis.bases();
            fit_with_second((p, q), a, (angle, bases), (max, SECOND_MAX_DEGREE))
        }
        (None, true) => fit_fourier(p, a, max),
        (None, false) => fit_polynomial(p, a, max),
    }
    .map_err(analysis_err)
}
