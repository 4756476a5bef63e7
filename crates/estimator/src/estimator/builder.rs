//! [`LtvEstimatorBuilder`]: the estimator's settings, each with its default, every one
//! checked by [`LtvEstimatorBuilder::build`].

use super::LtvEstimator;
use crate::error::{EstimatorError, Result};
use crate::model::{Coefficient, ModelStructure};
use crate::settings::{
    BinWeighting, Feedback, HYPER_RANGE, Hyper, Intersample, MAX_IWLS_ITERATIONS,
    MAX_NOISE_WINDOW_BINS, MAX_ORDER, MAX_TONES, MAX_TRANSIENT_TERMS, Method, NoiseCheck, Settings,
};

/// Builder of an [`LtvEstimator`]; every setter is checked by [`LtvEstimatorBuilder::build`].
#[derive(Debug, Clone)]
pub struct LtvEstimatorBuilder {
    na: usize,
    nb: usize,
    varying: Vec<Coefficient>,
    fixed: Option<Coefficient>,
    band_hz: Option<[f64; 2]>,
    length_scale: Hyper,
    prior_std: Hyper,
    iwls_iterations: usize,
    tolerance: f64,
    smooth_term: bool,
    tones_hz: Vec<f64>,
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
            tones_hz: Vec::new(),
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
    /// The time-varying coefficients (`Coefficient::a(0)`, ...; from names by
    /// `Coefficient::try_from("a0")`); the others are constant. Default: none.
    pub fn varying<C: Into<Coefficient>>(
        mut self,
        coefficients: impl IntoIterator<Item = C>,
    ) -> Self {
        self.varying = coefficients.into_iter().map(Into::into).collect();
        self
    }
    /// The coefficient fixed to 1, or `None` for the default: `b0` for `nb = 0` (the
    /// paper's structures), the leading output coefficient `a<na>` for `nb >= 1` (a monic
    /// `A`: with `b0 = 1` a strongly varying leading coefficient distorts the normalisation
    /// of a wide-dynamic-range response).
    pub fn fixed(mut self, coefficient: impl Into<Option<Coefficient>>) -> Self {
        self.fixed = coefficient.into();
        self
    }
    /// The band `[f_min, f_max]` in Hz (required; `0 < f_min < f_max`, finite, checked by
    /// [`Self::build`]; against the record's Nyquist frequency by the fit).
    pub fn band_hz(mut self, f_min: f64, f_max: f64) -> Self {
        self.band_hz = Some([f_min, f_max]);
        self
    }
    /// The SE length scale in seconds: a value (`80.0`) or [`Hyper::Auto`] (the default:
    /// tuned by the evidence). A value must lie in [`HYPER_RANGE`].
    pub fn length_scale_s(mut self, length_scale_s: impl Into<Hyper>) -> Self {
        self.length_scale = length_scale_s.into();
        self
    }
    /// The prior std of every varying coefficient, in its units: a value or [`Hyper::Auto`]
    /// (the default: tuned by the evidence). A value must lie in [`HYPER_RANGE`].
    pub fn prior_std(mut self, prior_std: impl Into<Hyper>) -> Self {
        self.prior_std = prior_std.into();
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
    /// Narrowband output disturbances at these frequencies (Hz; default none), each
    /// entering the equation as `sum_m P_m(2t/T - 1) (c_m cos + s_m sin)(2 pi f t)` with
    /// [`TONE_MODULATORS`](crate::TONE_MODULATORS) Legendre polynomials and flat priors on
    /// `c_m, s_m`: a tone the input does not explain, whose amplitude drifts slowly (an
    /// additive output tone passed through slowly varying coefficients). Find them with
    /// `ltvid_signals::narrowband_tones`.
    pub fn tones_hz(mut self, tones_hz: Vec<f64>) -> Self {
        self.tones_hz = tones_hz;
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
    /// Width in bins of the local mean that estimates the noise variance (default 31; at
    /// least 1, at most [`MAX_NOISE_WINDOW_BINS`]).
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

    /// The IWLS passes, the noise window and the transient terms within their limits.
    fn check_passes(&self) -> Result<()> {
        if self.noise_window_bins == 0 {
            return Err(EstimatorError::NotPositive {
                what: "noise_window_bins",
                value: 0.0,
            });
        }
        for (what, value, limit) in [
            ("iwls_iterations", self.iwls_iterations, MAX_IWLS_ITERATIONS),
            (
                "noise_window_bins",
                self.noise_window_bins,
                MAX_NOISE_WINDOW_BINS,
            ),
            (
                "transient_terms",
                self.transient_terms.unwrap_or(0),
                MAX_TRANSIENT_TERMS,
            ),
            ("tones_hz", self.tones_hz.len(), MAX_TONES),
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
        if let Some(&value) = self.tones_hz.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
            return Err(EstimatorError::NotPositive {
                what: "tone frequency",
                value,
            });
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
        let fixed = self
            .fixed
            .unwrap_or(Coefficient::default_fixed(self.na, self.nb));
        let structure = ModelStructure::new(self.na, self.nb, &self.varying, fixed)?;
        self.check_passes()?;
        let band_hz = self.band_hz.ok_or(EstimatorError::MissingBand)?;
        ltvid_signals::check_band_edges(band_hz)?;
        self.check_values()?;
        let transient_terms = self.transient_terms.unwrap_or(self.na.max(self.nb) + 2);
        Ok(LtvEstimator::from_settings(Settings {
            structure,
            band_hz,
            length_scale: self.length_scale,
            prior_std: self.prior_std,
            iwls_iterations: self.iwls_iterations,
            tolerance: self.tolerance,
            smooth_term: self.smooth_term,
            tones_hz: self.tones_hz,
            transient_terms,
            intersample: self.intersample,
            padding_factor: self.padding_factor,
            cutoff: self.cutoff,
            basis_count: self.basis_count,
            noise_window_bins: self.noise_window_bins,
            method: self.method,
            feedback: self.feedback,
            sandwich: self.sandwich,
            noise_check: self.noise_check,
            weighting: match self.weighting {
                BinWeighting::Auto if self.nb == 0 => BinWeighting::Residual,
                BinWeighting::Auto => BinWeighting::OutputError,
                chosen => chosen,
            },
        }))
    }
}
