//! The builder of an [`LtvEstimator`] and the settings it takes: every setter is checked
//! by [`LtvEstimatorBuilder::build`].

use serde::{Deserialize, Serialize};

use crate::controller::Controller;
use crate::error::{EstimatorError, Result};
use crate::model::ModelStructure;

/// The largest output or input order accepted.
pub const MAX_ORDER: usize = 20;

/// The most IWLS passes accepted (the passes stop earlier when they converge).
pub const MAX_IWLS_ITERATIONS: usize = 100;

/// The most transient terms accepted.
pub const MAX_TRANSIENT_TERMS: usize = 50;

/// The range of a fixed length scale or prior std: their squares and inverse squares stay
/// normal numbers.
pub const HYPER_RANGE: [f64; 2] = [1e-150, 1e150];

/// How the input behaves between samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Intersample {
    /// Sampled band-limited signal: the DFT is the Fourier coefficient.
    #[default]
    BandLimited,
    /// Zero-order hold: `u[n]` held over `[n Ts, (n+1) Ts)`; the input's DFT is multiplied
    /// by `(1 - exp(-j w Ts)) / (j w Ts)`.
    Zoh,
}

/// How the coefficients are solved for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Least squares, then regularised generalised total least squares with the noise Gram
    /// of the regressors (consistent under sensor noise on the output, in open and closed
    /// loop; `docs/method.md`, "Noisy measurements").
    #[default]
    Gtls,
    /// Least squares with IWLS only (biased when the measured output is noisy).
    Ls,
}

/// How the frequency bins are weighted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BinWeighting {
    /// [`BinWeighting::Residual`] without input dynamics (`nb = 0`, the paper's
    /// structures), [`BinWeighting::OutputError`] with them (`nb >= 1`: impedances and
    /// other responses over decades).
    #[default]
    Auto,
    /// IWLS: each bin by the inverse of the local mean of the squared residual (the paper's).
    Residual,
    /// The output error (Sanathanan-Koerner): each bin by `c_k / mean_t |A(t, jw_k)|^2`
    /// from the previous estimate (first `c_k / |w_k|^(2 na)`), with `c_k = 1 / f_k` (a
    /// uniform density over log-frequency): the equation error divided by `A` is the
    /// output error, so every decade of the band counts alike (`docs/method.md`).
    OutputError,
}

/// Whether [`Method::Gtls`] checks its noise level against the output's noise floor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NoiseCheck {
    /// Read the white-noise floor of the measured output above the band, on
    /// `[1.25 f_max, 0.8 f_Nyquist]` where the model has no signal
    /// ([`ltvid_signals::white_noise_floor`]). When the GTLS noise level exceeds
    /// [`NOISE_FLOOR_RATIO`] times that floor, the residual is model error (a nonlinearity,
    /// a misfit), not sensor noise, and correcting for it as noise would be wrong: the
    /// least-squares estimate is kept. Without 32 bins there, no check.
    #[default]
    OutOfBand,
    /// Trust the GTLS noise level as it is.
    Off,
}

/// The GTLS noise level may exceed the out-of-band noise floor by this factor (10 in std)
/// before the residual counts as model error ([`NoiseCheck::OutOfBand`]).
pub const NOISE_FLOOR_RATIO: f64 = 100.0;

/// A hyperparameter fixed by the user or tuned by the evidence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Hyper {
    /// Maximise the log marginal likelihood.
    Auto,
    /// This value.
    Fixed(f64),
}

/// Builder of an [`LtvEstimator`]; every setter is checked by [`LtvEstimatorBuilder::build`].
#[derive(Debug, Clone)]
pub struct LtvEstimatorBuilder {
    na: usize,
    nb: usize,
    varying: Vec<String>,
    fixed: Option<String>,
    band_hz: Option<[f64; 2]>,
    length_scale: Hyper,
    prior_std: Hyper,
    iwls_iterations: usize,
    tolerance: f64,
    smooth_term: bool,
    transient_terms: Option<usize>,
    intersample: Intersample,
    padding_factor: f64,
    cutoff: f64,
    basis_count: Option<usize>,
    noise_window_bins: usize,
    method: Method,
    feedback: Feedback,
    sandwich: bool,
    weighting: BinWeighting,
    noise_check: NoiseCheck,
}

impl Default for LtvEstimatorBuilder {
    fn default() -> Self {
        Self {
            na: 2,
            nb: 0,
            varying: Vec::new(),
            fixed: None,
            band_hz: None,
            length_scale: Hyper::Auto,
            prior_std: Hyper::Auto,
            iwls_iterations: 10,
            tolerance: 1e-5,
            smooth_term: true,
            transient_terms: None,
            intersample: Intersample::BandLimited,
            padding_factor: 2.0,
            cutoff: 4.0,
            basis_count: None,
            noise_window_bins: 31,
            method: Method::Gtls,
            feedback: Feedback::Open,
            sandwich: true,
            weighting: BinWeighting::Auto,
            noise_check: NoiseCheck::OutOfBand,
        }
    }
}

impl LtvEstimatorBuilder {
    /// Orders `na` (output) and `nb` (input). Default 2, 0.
    pub fn orders(mut self, na: usize, nb: usize) -> Self {
        self.na = na;
        self.nb = nb;
        self
    }
    /// The time-varying coefficients by name (`"a0"`, `"b1"`, ...); the others are constant.
    pub fn varying<S: AsRef<str>>(mut self, names: impl IntoIterator<Item = S>) -> Self {
        self.varying = names.into_iter().map(|s| s.as_ref().to_string()).collect();
        self
    }
    /// The coefficient fixed to 1. Default: `"b0"` for `nb = 0` (the paper's structures),
    /// the leading output coefficient `"a<na>"` for `nb >= 1` (a monic `A`: with `b0 = 1`
    /// a strongly varying leading coefficient distorts the normalisation of a
    /// wide-dynamic-range response).
    pub fn fixed(mut self, name: &str) -> Self {
        self.fixed = Some(name.to_string());
        self
    }
    /// The band `[f_min, f_max]` in Hz (required).
    pub fn band_hz(mut self, f_min: f64, f_max: f64) -> Self {
        self.band_hz = Some([f_min, f_max]);
        self
    }
    /// Fixed SE length scale in seconds (default: tuned by the evidence).
    pub fn length_scale_s(mut self, length_scale_s: f64) -> Self {
        self.length_scale = Hyper::Fixed(length_scale_s);
        self
    }
    /// [`LtvEstimatorBuilder::fixed`] when given, else the default.
    pub fn fixed_if(self, name: Option<&str>) -> Self {
        match name {
            Some(name) => self.fixed(name),
            None => self,
        }
    }
    /// Length scale fixed or `Hyper::Auto`.
    pub fn length_scale(mut self, length_scale: Hyper) -> Self {
        self.length_scale = length_scale;
        self
    }
    /// Fixed prior std of every varying coefficient, in its units (default: evidence).
    pub fn prior_std(mut self, prior_std: f64) -> Self {
        self.prior_std = Hyper::Fixed(prior_std);
        self
    }
    /// Prior std fixed or `Hyper::Auto`.
    pub fn prior(mut self, prior_std: Hyper) -> Self {
        self.prior_std = prior_std;
        self
    }
    /// The most IWLS reweighted solves after the first (default 10, at most
    /// [`MAX_IWLS_ITERATIONS`]; 0 = one global noise level).
    pub fn iwls(mut self, iterations: usize) -> Self {
        self.iwls_iterations = iterations;
        self
    }
    /// Stop IWLS when no coefficient trajectory moves by more than this relative to its
    /// largest magnitude (default 1e-5, as for the GTLS passes).
    pub fn tolerance(mut self, tolerance: f64) -> Self {
        self.tolerance = tolerance;
        self
    }
    /// Include the smooth term `f(t)` (default true).
    pub fn smooth_term(mut self, on: bool) -> Self {
        self.smooth_term = on;
        self
    }
    /// Number of transient terms (default `max(na, nb) + 2`).
    pub fn transient_terms(mut self, terms: usize) -> Self {
        self.transient_terms = Some(terms);
        self
    }
    /// Input intersample behaviour (default band-limited).
    pub fn intersample(mut self, intersample: Intersample) -> Self {
        self.intersample = intersample;
        self
    }
    /// Padding `L' = factor * l` of the reduced-rank basis (default 2).
    pub fn padding_factor(mut self, factor: f64) -> Self {
        self.padding_factor = factor;
        self
    }
    /// Explicit basis size `J` (default: smallest with `pi J / (2L) >= 4 / l`).
    pub fn basis_count(mut self, count: usize) -> Self {
        self.basis_count = Some(count);
        self
    }
    /// Width in bins of the local mean that estimates the noise variance (default 31).
    pub fn noise_window_bins(mut self, bins: usize) -> Self {
        self.noise_window_bins = bins;
        self
    }

    /// Least squares or errors-in-variables (default [`Method::Gtls`]).
    pub fn method(mut self, method: Method) -> Self {
        self.method = method;
        self
    }
    /// Where the output's sensor noise goes (default open loop); in closed loop give the
    /// controller, so that the noise fed back into the input is accounted for.
    pub fn feedback(mut self, feedback: Feedback) -> Self {
        self.feedback = feedback;
        self
    }
    /// How the bins are weighted (default [`BinWeighting::Auto`]: residual for `nb = 0`,
    /// output error for `nb >= 1`).
    pub fn weighting(mut self, weighting: BinWeighting) -> Self {
        self.weighting = weighting;
        self
    }
    /// With [`Method::Gtls`], report the sandwich covariance built with the equation
    /// error's correlation across bins (default true) instead of `(M - lambda G)^-1`.
    pub fn sandwich(mut self, on: bool) -> Self {
        self.sandwich = on;
        self
    }
    /// Whether [`Method::Gtls`] checks its noise level against the out-of-band noise floor
    /// of the output (default [`NoiseCheck::OutOfBand`]).
    pub fn noise_check(mut self, check: NoiseCheck) -> Self {
        self.noise_check = check;
        self
    }

    /// The IWLS passes and transient terms within their limits.
    fn check_passes(&self) -> Result<()> {
        for (what, value, limit) in [
            ("iwls_iterations", self.iwls_iterations, MAX_IWLS_ITERATIONS),
            (
                "transient_terms",
                self.transient_terms.unwrap_or(0),
                MAX_TRANSIENT_TERMS,
            ),
        ] {
            if value > limit {
                return Err(EstimatorError::TooLarge { what, value, limit });
            }
        }
        Ok(())
    }

    /// Fixed hyperparameters, the tolerance, the padding and the basis size positive and
    /// within range.
    fn check_values(&self) -> Result<()> {
        for (what, h) in [
            ("length_scale_s", self.length_scale),
            ("prior_std", self.prior_std),
        ] {
            if let Hyper::Fixed(v) = h
                && !(v.is_finite() && v > 0.0)
            {
                return Err(EstimatorError::NotPositive { what, value: v });
            }
            if let Hyper::Fixed(v) = h
                && !(HYPER_RANGE[0]..=HYPER_RANGE[1]).contains(&v)
            {
                return Err(EstimatorError::OutOfRange {
                    what,
                    value: v,
                    min: HYPER_RANGE[0],
                    max: HYPER_RANGE[1],
                });
            }
        }
        for (what, v) in [
            ("tolerance", self.tolerance),
            ("padding_factor", self.padding_factor),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(EstimatorError::NotPositive { what, value: v });
            }
        }
        if self.basis_count == Some(0) {
            return Err(EstimatorError::NotPositive {
                what: "basis_count",
                value: 0.0,
            });
        }
        Ok(())
    }

    /// Validate and build.
    pub fn build(self) -> Result<LtvEstimator> {
        if let Feedback::Closed(controller) = &self.feedback {
            controller.validate()?;
        }
        for (what, value) in [("na", self.na), ("nb", self.nb)] {
            if value > MAX_ORDER {
                return Err(EstimatorError::TooLarge {
                    what,
                    value,
                    limit: MAX_ORDER,
                });
            }
        }
        let fixed = self.fixed.clone().unwrap_or_else(|| match self.nb {
            0 => "b0".to_string(),
            _ => format!("a{}", self.na),
        });
        let structure = ModelStructure::new(self.na, self.nb, &self.varying, &fixed)?;
        self.check_passes()?;
        let band_hz = self.band_hz.ok_or(EstimatorError::MissingBand)?;
        self.check_values()?;
        let transient_terms = self.transient_terms.unwrap_or(self.na.max(self.nb) + 2);
        Ok(LtvEstimator {
            structure,
            band_hz,
            length_scale: self.length_scale,
            prior_std: self.prior_std,
            iwls_iterations: self.iwls_iterations,
            tolerance: self.tolerance,
            smooth_term: self.smooth_term,
            transient_terms,
            intersample: self.intersample,
            padding_factor: self.padding_factor,
            cutoff: self.cutoff,
            basis_count: self.basis_count,
            noise_window_bins: self.noise_window_bins.max(1),
            method: self.method,
            feedback: self.feedback,
            sandwich: self.sandwich,
            noise_check: self.noise_check,
            weighting: match self.weighting {
                BinWeighting::Auto if self.nb == 0 => BinWeighting::Residual,
                BinWeighting::Auto => BinWeighting::OutputError,
                chosen => chosen,
            },
        })
    }
}

/// A validated estimator; [`LtvEstimator::fit`] runs it on a record.
#[derive(Debug, Clone)]
pub struct LtvEstimator {
    pub(crate) structure: ModelStructure,
    pub(crate) band_hz: [f64; 2],
    pub(crate) length_scale: Hyper,
    pub(crate) prior_std: Hyper,
    pub(crate) iwls_iterations: usize,
    pub(crate) tolerance: f64,
    pub(crate) smooth_term: bool,
    pub(crate) transient_terms: usize,
    pub(crate) intersample: Intersample,
    pub(crate) padding_factor: f64,
    pub(crate) cutoff: f64,
    pub(crate) basis_count: Option<usize>,
    pub(crate) noise_window_bins: usize,
    pub(crate) method: Method,
    pub(crate) feedback: Feedback,
    pub(crate) sandwich: bool,
    pub(crate) noise_check: NoiseCheck,
    /// Never `Auto`: resolved by `build`.
    pub(crate) weighting: BinWeighting,
}

impl LtvEstimator {
    /// A builder with the defaults (`na = 2`, `nb = 0`, `b0` fixed, all constant).
    pub fn builder() -> LtvEstimatorBuilder {
        LtvEstimatorBuilder::default()
    }

    /// The solution method.
    pub fn method(&self) -> Method {
        self.method
    }

    /// The bin weighting in use (`Auto` resolved).
    pub fn weighting(&self) -> BinWeighting {
        self.weighting
    }

    /// True when the prior std is tuned (not fixed by the user).
    pub(crate) fn prior_is_tuned(&self) -> bool {
        self.prior_std == Hyper::Auto
    }
}

/// Where white sensor noise on the measured output goes.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Feedback {
    /// Open loop: the input is not affected by the output's noise.
    #[default]
    Open,
    /// Closed loop `u = C (r - y_meas)`: the noise is fed back through this controller.
    Closed(Controller),
}
