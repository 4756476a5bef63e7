//! What a run produced ([`RunOutput`]), what the outputs, figures and report are written
//! from, and its assembly from what the stages made ([`assemble`]).

use std::path::PathBuf;

use num_complex::Complex64;

use ltvid_analysis::{LpvFit, PoleTracks};
use ltvid_estimator::LtvEstimate;

use crate::pipeline::analyse::errors::TruthErrors;
use crate::pipeline::analyse::impedance::{BodeMap, ImpedanceErrors};
use crate::pipeline::config::ExperimentConfig;
use crate::pipeline::data::load::Loaded;
use crate::pipeline::data::truth::SimulatedTruth;
use crate::pipeline::model::delay::Delay;
use crate::pipeline::model::noise::NoisePath;
use crate::pipeline::model::search::StructureSearch;
use crate::pipeline::run::baselines::Baselines;
use crate::pipeline::run::whole;
use crate::pipeline::slow::leakage::SlowPartReading;
use crate::pipeline::slow::tones::OutputTone;
use crate::pipeline::warning::Warning;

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
    /// How well the slow part was separated (small-signal mode).
    pub slow_part: Option<crate::pipeline::slow::leakage::SlowPartReading>,
    /// The narrowband tones between the excitation's lines the estimator modelled as
    /// disturbances (`[estimator] tones_hz`).
    pub tones: Vec<crate::pipeline::slow::tones::OutputTone>,
    /// The delay of the output behind the input applied to `u_used` (`[data] delay_s`).
    pub delay: crate::pipeline::model::delay::Delay,
    /// Scheduling signal.
    pub scheduling: Vec<f64>,
    /// The declared input intersample against the other (`checks::intersample`; `None`
    /// when not read: `"auto"`, large-signal mode).
    pub intersample_check: Option<crate::pipeline::checks::intersample::IntersampleReading>,
    /// The second scheduling signal (`[data] scheduling = [first, second]`).
    pub scheduling_second: Option<Vec<f64>>,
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
    /// The LPV model that predicts (`lpv.json`, `crate::pipeline::analyse::lpv_model`), with varying
    /// coefficients.
    pub lpv_model: Option<crate::pipeline::analyse::lpv_model::LpvModel>,
    /// Stage timings in ms.
    pub timings_ms: Vec<(&'static str, f64)>,
    /// The noise model.
    pub noise_path: NoisePath,
    /// The files the run read (no output directory may contain them).
    pub inputs: Vec<PathBuf>,
    /// Warnings on doubtful results (`docs/experiment.md`).
    pub warnings: Vec<Warning>,
    /// The excitation's period read against the declared one (`crate::pipeline::data::period`).
    pub excitation_period: Option<crate::pipeline::data::period::PeriodCheck>,
    /// The structure search, when `[model]` lists candidates (`crate::pipeline::model::search`).
    pub structure_search: Option<crate::pipeline::model::search::StructureSearch>,
    /// The residual tests of the estimation record (`ltvid_analysis::residual`).
    pub residual_tests: Option<ltvid_analysis::ResidualTests>,
    /// The residual tests on the validation record (simulations).
    pub validation_residual_tests: Option<ltvid_analysis::ResidualTests>,
    /// The start (s) of each quarter the local check left out: its own fit's
    /// errors-in-variables passes did not converge (`crate::pipeline::checks::local`).
    pub local_check_left_out_s: Vec<f64>,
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
    /// Frozen LTI models on windows (`[baseline] windows`, `crate::pipeline::baselines`).
    pub baseline: Option<crate::pipeline::baselines::WindowBaseline>,
    /// The nonparametric response (`[baseline] nonparametric`, `crate::pipeline::baselines::nonparametric`).
    pub nonparametric: Option<crate::pipeline::baselines::nonparametric::NonparametricBaseline>,
    /// The whole output of the LPV model and of the equivalent circuit on the record
    /// (`[model] static_map`, `[baseline] ecm`; `crate::pipeline::run::whole`).
    pub whole_output: Option<crate::pipeline::run::whole::WholeOutput>,
}

impl RunOutput {
    /// True when the coefficient named `name` (as in [`RunOutput::coefficients`]) varies.
    pub fn is_varying(&self, name: &str) -> bool {
        ltvid_estimator::Coefficient::try_from(name)
            .is_ok_and(|c| self.estimate.is_varying(c).unwrap_or(false))
    }

    /// The largest real part of the frozen poles when the fit is of an open-loop
    /// simulation (no loop controller) and the model is unstable on part of the record,
    /// which makes that fit low for the simulation, not only for the model.
    pub fn open_loop_unstable(&self) -> Option<f64> {
        let largest = self.poles.largest_real_part();
        (self.fit_estimation.is_some()
            && self.noise_path.loop_controller.is_none()
            && largest > 0.0)
            .then_some(largest)
    }
}

/// What the run's analysis stage gives besides the estimate.
pub(crate) struct Results {
    pub(crate) analysed: crate::pipeline::analyse::Analysed,
    pub(crate) errors: Option<TruthErrors>,
    pub(crate) lpv: Vec<(String, LpvFit)>,
    pub(crate) lpv_model: Option<crate::pipeline::analyse::lpv_model::LpvModel>,
    pub(crate) frozen: crate::pipeline::analyse::impedance::FrozenResponses,
    pub(crate) residual_tests: Option<ltvid_analysis::ResidualTests>,
    pub(crate) intersample: Option<crate::pipeline::checks::intersample::IntersampleReading>,
    pub(crate) local_left_out_s: Vec<f64>,
}

/// What the stages made, for [`assemble`].
pub(super) struct Made {
    /// The input and output used (detrended), their trends and the trend's terms.
    pub(super) used: crate::pipeline::slow::detrend::Detrended,
    /// How well the slow part was separated.
    pub(super) slow_part: Option<SlowPartReading>,
    /// The tones between the lines the estimator modelled.
    pub(super) tones: Vec<OutputTone>,
    /// The delay applied to the used input.
    pub(super) delay: Delay,
    pub(super) search: Option<StructureSearch>,
    pub(super) estimate: LtvEstimate,
    pub(super) results: Results,
    pub(super) baselines: Baselines,
    /// The whole output (`[model] static_map`, `[baseline] ecm`).
    pub(super) whole: Option<whole::WholeOutput>,
    /// The noise path, the excitation's period check and the warnings.
    pub(super) checks: (
        NoisePath,
        Option<crate::pipeline::data::period::PeriodCheck>,
        Vec<Warning>,
    ),
    pub(super) timings: Vec<(&'static str, f64)>,
}

/// The run's output from its record and what the stages made.
pub(super) fn assemble(config: &ExperimentConfig, loaded: Loaded, made: Made) -> RunOutput {
    let Made {
        used: (u_used, y_used, trends, detrend_terms),
        slow_part,
        tones,
        delay,
        search,
        estimate,
        results,
        baselines: (baseline, nonparametric),
        whole: whole_output,
        checks: (noise_path, excitation_period, warnings),
        timings,
    } = made;
    let Results {
        analysed,
        errors,
        lpv,
        lpv_model,
        frozen,
        residual_tests,
        intersample,
        local_left_out_s,
    } = results;
    RunOutput {
        name: config.name.clone(),
        intersample_check: intersample,
        ts: loaded.ts,
        t: loaded.t,
        time_origin_s: loaded.time_origin_s,
        u: loaded.u,
        y: loaded.y,
        u_used,
        y_used,
        trends,
        detrend_terms,
        slow_part,
        tones,
        delay,
        scheduling: loaded.scheduling,
        scheduling_second: loaded.scheduling_second,
        scheduling_is_angle: config.scheduling_kind()
            == crate::pipeline::config::SchedulingKind::Angle,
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
        local_check_left_out_s: local_left_out_s,
        impedance: frozen.values,
        impedance_misfit_std: frozen.misfit_std,
        impedance_truth: frozen.truth,
        impedance_errors: frozen.errors,
        bode_map: frozen.bode_map,
        baseline,
        nonparametric,
        whole_output,
    }
}
