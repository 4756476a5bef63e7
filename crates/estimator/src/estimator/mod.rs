//! [`LtvEstimator`], the validated estimator, and its fit: the length-scale search
//! (`length_scale.rs`), the least-squares stage with IWLS (`least_squares.rs`), then the method's refinement (the
//! errors-in-variables passes of `gtls/`), and the estimate. Built by
//! [`LtvEstimatorBuilder`].

mod builder;
mod evidence;
mod least_squares;
mod length_scale;
#[cfg(test)]
mod length_scale_tests;
pub mod prescribed;

pub use builder::LtvEstimatorBuilder;
pub use evidence::EvidenceAgainst;
pub use prescribed::PrescribedModel;

use faer::Mat;

use crate::basis::HilbertSe;
use crate::error::{EstimatorError, Result, check_finite, check_sample_time};
use crate::estimate::{Diagnostics, LtvEstimate};
use crate::gtls::Gtls;
use crate::model::{Coefficient, ModelStructure};
use crate::problem::{Problem, residuals};
use crate::settings::{BinWeighting, Hyper, Method, NOISE_FLOOR_RATIO, NoiseCheck, Settings};
use crate::spectra::Spectra;
use least_squares::LeastSquares;

/// Times at which the IWLS convergence test compares the coefficient trajectories.
const TRAJECTORY_POINTS: usize = 200;

/// What [`LtvEstimator::problem_size`] says of a record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ProblemSize {
    /// DFT bins in the band.
    pub bins: usize,
    /// Unknowns (regressor columns), the largest over the length scales tried.
    pub unknowns: usize,
}

/// The most sub-windows the out-of-band noise floor is read on.
pub const FLOOR_WINDOWS: usize = 24;

/// The window above the band where the output's white-noise floor is read,
/// `[1.25 f_max, 0.8 f_Nyquist]`, `None` when it is empty (no room above the band).
pub fn out_of_band_window(band_hz: [f64; 2], ts: f64) -> Option<[f64; 2]> {
    let window = [1.25 * band_hz[1], 0.8 * 0.5 / ts];
    (window[0] < window[1]).then_some(window)
}

/// A validated estimator, made by [`LtvEstimator::builder`]; [`LtvEstimator::fit`] runs it
/// on a record, [`LtvEstimator::prescribed`] makes a model of its structure from given
/// coefficients.
#[derive(Debug, Clone)]
pub struct LtvEstimator {
    settings: Settings,
}

impl LtvEstimator {
    /// A builder with the defaults (`na = 2`, `nb = 0`, `b0` fixed, all constant).
    pub fn builder() -> LtvEstimatorBuilder {
        LtvEstimatorBuilder::default()
    }

    /// The estimator of validated settings (by [`LtvEstimatorBuilder::build`]).
    pub(crate) fn from_settings(settings: Settings) -> Self {
        Self { settings }
    }

    /// The solution method.
    pub fn method(&self) -> Method {
        self.settings.method
    }

    /// The bin weighting in use (`Auto` resolved).
    pub fn weighting(&self) -> BinWeighting {
        self.settings.weighting
    }

    /// The validated settings, for the fit's stages and their tests.
    #[cfg(test)]
    pub(crate) fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The model structure: orders, the fixed coefficient, which free ones vary.
    pub fn structure(&self) -> &ModelStructure {
        &self.settings.structure
    }

    /// The size of the problem [`Self::fit`] builds for `samples` samples at `ts`, known
    /// before any work: the band's bins and the largest number of unknowns over the length
    /// scales it tries. The regressor columns take `16 x bins x unknowns` bytes.
    pub fn problem_size(&self, samples: usize, ts: f64) -> Result<ProblemSize> {
        self.settings.problem_size(samples, ts)
    }

    /// Estimate the model from `u`, `y` sampled at `ts` seconds.
    ///
    /// Errors: unequal lengths, a non-finite sample or sample time, too short a record,
    /// a band beyond Nyquist or without a bin, more unknowns than equations, a singular
    /// problem (each [`EstimatorError`] names the value).
    pub fn fit(&self, u: &[f64], y: &[f64], ts: f64) -> Result<LtvEstimate> {
        self.settings.fit(u, y, ts)
    }

    /// The log evidence `ln p(y | u)` of the record under this estimator: the
    /// least-squares stage's, which is [`LtvEstimate::diagnostics`]'
    /// `log_evidence` of [`LtvEstimator::fit`] on the same record to the bit, without the
    /// refinement that follows it (GTLS, the output-error sandwich) or the estimate's
    /// assembly: for a search that compares evidences only (a delay's, whose fits were
    /// mostly that refinement).
    ///
    /// Errors: those of [`LtvEstimator::fit`] but the out-of-band noise floor's reading.
    pub fn log_evidence(&self, u: &[f64], y: &[f64], ts: f64) -> Result<f64> {
        self.settings.log_evidence(u, y, ts)
    }

    /// [`LtvEstimator::log_evidence`] of many inputs against the one output `y`, the
    /// output's side of the problem built once ([`EvidenceAgainst`]): for a search over
    /// the input (a delay's).
    pub fn evidence_against<'a>(&'a self, y: &'a [f64], ts: f64) -> EvidenceAgainst<'a> {
        EvidenceAgainst::new(&self.settings, y, ts)
    }

    /// The model of this estimator's structure on the record `(u, y, ts)` with the given
    /// coefficients: `values` names every free coefficient once, a constant one with one
    /// value, a varying one with a value at every sample. See the [`prescribed`] module's docs.
    ///
    /// Errors: the record errors of [`LtvEstimator::fit`], an unknown, missing, fixed or
    /// repeated coefficient, a trajectory of the wrong length or with a non-finite value.
    pub fn prescribed(
        &self,
        record: (&[f64], &[f64], f64),
        values: &[(Coefficient, &[f64])],
    ) -> Result<PrescribedModel> {
        self.settings.prescribed(record, values)
    }
}

impl Settings {
    /// True when the prior std is tuned (not fixed by the user).
    pub(crate) fn prior_is_tuned(&self) -> bool {
        self.prior_std == Hyper::Auto
    }

    pub(crate) fn validate(&self, u: &[f64], y: &[f64], ts: f64) -> Result<()> {
        if u.len() != y.len() {
            return Err(EstimatorError::LengthMismatch {
                u: u.len(),
                y: y.len(),
            });
        }
        for (signal, x) in [("u", u), ("y", y)] {
            check_finite(signal, x)?;
        }
        check_sample_time(ts)?;
        let needed = 16.max(4 * (self.structure.na.max(self.structure.nb) + 2));
        if u.len() < needed {
            return Err(EstimatorError::TooFewSamples {
                samples: u.len(),
                needed,
            });
        }
        Ok(())
    }

    /// The length scales tried for a record of `record_s` seconds.
    fn length_scale_candidates(&self, record_s: f64) -> Vec<f64> {
        match (
            self.length_scale,
            self.structure.has_varying() || self.smooth_term,
        ) {
            (Hyper::Fixed(l), _) => vec![l],
            (Hyper::Auto, true) => [2.0, 3.0, 5.0, 8.0, 12.0]
                .iter()
                .map(|d| record_s / d)
                .collect(),
            (Hyper::Auto, false) => vec![record_s / 5.0],
        }
    }

    /// See [`LtvEstimator::problem_size`].
    pub(crate) fn problem_size(&self, samples: usize, ts: f64) -> Result<ProblemSize> {
        check_sample_time(ts)?;
        let bins = ltvid_signals::band_bins(samples, ts, self.band_hz)?.len();
        let record_s = samples as f64 * ts;
        let unknowns = self
            .length_scale_candidates(record_s)
            .into_iter()
            .map(|l| self.unknown_count(&self.basis_for(record_s, l)))
            .max()
            .unwrap_or(0);
        Ok(ProblemSize { bins, unknowns })
    }

    /// See [`LtvEstimator::fit`].
    pub(crate) fn fit(&self, u: &[f64], y: &[f64], ts: f64) -> Result<LtvEstimate> {
        let (spectra, basis, problem) = self.prepared(u, y, ts)?;
        let floor = self.out_of_band_floor(u, y, ts)?;
        self.iterate(spectra, basis, problem, floor)
    }

    /// See [`LtvEstimator::log_evidence`].
    pub(crate) fn log_evidence(&self, u: &[f64], y: &[f64], ts: f64) -> Result<f64> {
        let (spectra, basis, problem) = self.prepared(u, y, ts)?;
        self.evidence_of(&spectra, &basis, &problem)
    }

    /// The least-squares stage's log evidence of a built problem, its conditioning
    /// checked.
    pub(crate) fn evidence_of(
        &self,
        spectra: &Spectra,
        basis: &HilbertSe,
        problem: &Problem,
    ) -> Result<f64> {
        let ls = self.least_squares(problem, basis, spectra)?;
        check_condition(ls.normal.condition(&ls.r))?;
        Ok(ls.tuned.log_evidence)
    }

    /// The white-noise variance of `y` above the band, on `[1.25 f_max, 0.8 f_Nyquist]`,
    /// where the model has no signal, for [`NoiseCheck::OutOfBand`] (with
    /// [`NoiseCheck::GivenInput`] in open loop, of `y` less its response to `u` there): read where it is
    /// highest over up to [`FLOOR_WINDOWS`] sub-windows
    /// ([`ltvid_signals::highest_white_noise_floor`]), so that a low-pass filter on the
    /// output cannot hide the noise where it still passes; with the spread of the
    /// sub-windows' floors. `None` when not asked for, not GTLS, or too few bins lie
    /// there (no room above the band: the check is then not made, and the diagnostics
    /// carry no floor); any other error of the floor's reading is returned.
    fn out_of_band_floor(&self, u: &[f64], y: &[f64], ts: f64) -> Result<Option<(f64, f64)>> {
        let given_input = match self.noise_check {
            _ if !self.method.errors_in_variables() => return Ok(None),
            NoiseCheck::Off => return Ok(None),
            NoiseCheck::GivenInput => matches!(self.feedback, crate::Feedback::Open),
            _ => false,
        };
        let Some(window) = out_of_band_window(self.band_hz, ts) else {
            return Ok(None);
        };
        let floor = if given_input {
            ltvid_signals::highest_white_noise_floor_given_input(y, u, ts, window, FLOOR_WINDOWS)
        } else {
            ltvid_signals::highest_white_noise_floor(y, ts, window, FLOOR_WINDOWS)
        };
        match floor {
            Ok(floor) => Ok(Some((floor.variance, floor.spread))),
            Err(
                ltvid_signals::SignalsError::TooFewNoiseBins { .. }
                | ltvid_signals::SignalsError::NoLineInBand { .. },
            ) => Ok(None),
            Err(e) => Err(EstimatorError::Band(e)),
        }
    }

    /// The least-squares stage, then the method's refinement; assemble the estimate.
    fn iterate(
        &self,
        spectra: Spectra,
        basis: HilbertSe,
        problem: Problem,
        floor: Option<(f64, f64)>,
    ) -> Result<LtvEstimate> {
        let ls = self.least_squares(&problem, &basis, &spectra)?;
        let condition = ls.normal.condition(&ls.r);
        check_condition(condition)?;
        let omega = ls.tuned.omega;
        let mut diagnostics = Diagnostics {
            method: self.method,
            weighting: self.weighting,
            iwls_iterations: ls.iterations,
            converged: ls.converged,
            last_relative_change: ls.last_change,
            cost: 0.0,
            noise_variance: ls.w0.iter().map(|w| 2.0 / (omega * w)).collect(),
            condition_number: condition,
            log_evidence: ls.tuned.log_evidence,
            length_scale_s: basis.length_scale_s,
            prior_std: ls
                .tuned
                .lambda
                .iter()
                .map(|l| 1.0 / (omega * l).sqrt())
                .collect(),
            basis_count: basis.count,
            padding_s: basis.padding_s,
            bins: spectra.bins.clone(),
            unknowns: problem.columns.len(),
            sensor_noise_variance: None,
            out_of_band_noise_variance: floor.map(|f| f.0),
            out_of_band_floor_spread: floor.map(|f| f.1),
            gtls_skipped: false,
            gtls_passes: 0,
            gtls_converged: false,
            gtls_last_change: f64::NAN,
        };
        let (x, covariance) = self.refine(ls, &spectra, &problem, &basis, &mut diagnostics)?;
        let residual = residuals(&problem, &x);
        diagnostics.cost = residual
            .iter()
            .zip(&diagnostics.noise_variance)
            .map(|(e, s2)| 2.0 * e.norm_sqr() / s2)
            .sum();
        Ok(LtvEstimate::new(
            self.clone(),
            spectra,
            basis,
            problem.unknowns,
            x,
            covariance,
            residual,
            diagnostics,
        ))
    }

    /// The final estimate and covariance of the method from the least-squares stage.
    fn refine(
        &self,
        ls: LeastSquares,
        spectra: &Spectra,
        problem: &Problem,
        basis: &HilbertSe,
        diagnostics: &mut Diagnostics,
    ) -> Result<(Vec<f64>, Mat<f64>)> {
        let omega = ls.tuned.omega;
        // An exact fit (zero residual) has infinite weights: no noise to correct.
        let exact_fit = ls.w0.iter().any(|w| !(omega * w).is_finite());
        match self.method {
            Method::Ls => {
                let output_error =
                    !exact_fit && self.sandwich && self.weighting == BinWeighting::OutputError;
                return Ok(match output_error {
                    true => self.output_error_ls(ls, spectra, problem, basis),
                    false => ls.estimate(),
                });
            }
            Method::Gtls if exact_fit => {
                diagnostics.sensor_noise_variance = Some(0.0);
                diagnostics.gtls_converged = true;
                return Ok(ls.estimate());
            }
            Method::Gtls => {}
        }
        // Absolute weights and prior precisions (omega = 1): w_k = 2 / sigma_k^2.
        let weights = ls.absolute_weights();
        let lambda_abs: Vec<f64> = ls.tuned.lambda.iter().map(|l| omega * l).collect();
        let gtls = Gtls::new(self, spectra, problem, basis);
        let bound = diagnostics
            .out_of_band_noise_variance
            .map(|floor| NOISE_FLOOR_RATIO * floor);
        let Some(refined) =
            gtls.refine(&ls.solution.x, &weights, &lambda_abs, self.sandwich, bound)?
        else {
            // The residual is not sensor noise: keep the least-squares estimate.
            diagnostics.sensor_noise_variance = diagnostics.out_of_band_noise_variance;
            diagnostics.gtls_skipped = true;
            diagnostics.gtls_converged = true;
            return Ok(ls.estimate());
        };
        diagnostics.prior_std = refined.prior_std;
        diagnostics.noise_variance = refined.noise_variance;
        diagnostics.condition_number = refined.condition;
        diagnostics.sensor_noise_variance = Some(refined.sensor_variance);
        diagnostics.gtls_passes = refined.passes;
        diagnostics.gtls_converged = refined.converged;
        diagnostics.gtls_last_change = refined.last_change;
        Ok((refined.x, refined.covariance))
    }
}

/// A least-squares stage whose normal equations' condition number is `NaN` or ≥ 1e14 is
/// singular.
fn check_condition(condition: f64) -> Result<()> {
    if condition.is_nan() || condition >= 1e14 {
        return Err(EstimatorError::Singular {
            condition,
            hint: "collinear regressors: too few excited bins, an unidentifiable coefficient, or too many transient terms",
        });
    }
    Ok(())
}
