//! The builder, the regressors and the fit loop (first solve, then IWLS).

use std::f64::consts::PI;

use num_complex::Complex64;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use ltvid_signals::{RealDft, band_bins};

use crate::basis::{CoefficientBasis, HilbertSe};
use crate::error::{EstimatorError, Result};
use crate::estimate::{Diagnostics, LtvEstimate};
use crate::gtls::{Feedback, Gtls};
use crate::model::{Coefficient, ModelStructure, Side};
use crate::solve::{Normal, Solution, golden_min};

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

/// A hyperparameter fixed by the user or tuned by the evidence.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Hyper {
    /// Maximise the log marginal likelihood.
    Auto,
    /// This value.
    Fixed(f64),
}

/// What one unknown of the linear problem is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Unknown {
    /// The constant part `alpha` of free coefficient `c` (index into `free`).
    Constant(usize),
    /// Weight `theta_j` of free coefficient `c`'s deviation.
    Deviation(usize, usize),
    /// Transient term `tau_r` of `(j w / w_top)^r`.
    Transient(usize),
    /// Weight `zeta_j` of the smooth term.
    Smooth(usize),
}

/// Builder of an [`LtvEstimator`]; every setter is checked by [`LtvEstimatorBuilder::build`].
#[derive(Debug, Clone)]
pub struct LtvEstimatorBuilder {
    na: usize,
    nb: usize,
    varying: Vec<String>,
    fixed: String,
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
}

impl Default for LtvEstimatorBuilder {
    fn default() -> Self {
        Self {
            na: 2,
            nb: 0,
            varying: Vec::new(),
            fixed: "b0".into(),
            band_hz: None,
            length_scale: Hyper::Auto,
            prior_std: Hyper::Auto,
            iwls_iterations: 3,
            tolerance: 1e-6,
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
    /// The coefficient fixed to 1 (default `"b0"`).
    pub fn fixed(mut self, name: &str) -> Self {
        self.fixed = name.to_string();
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
    /// IWLS reweighted solves after the first (default 3; 0 = one global noise level).
    pub fn iwls(mut self, iterations: usize) -> Self {
        self.iwls_iterations = iterations;
        self
    }
    /// Stop IWLS when the relative change of the estimate is below this (default 1e-6).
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
    /// With [`Method::Gtls`], report the sandwich covariance built with the equation
    /// error's correlation across bins (default true) instead of `(M - lambda G)^-1`.
    pub fn sandwich(mut self, on: bool) -> Self {
        self.sandwich = on;
        self
    }

    /// Validate and build.
    pub fn build(self) -> Result<LtvEstimator> {
        if let Feedback::Closed(controller) = &self.feedback {
            controller.validate()?;
        }
        let structure = ModelStructure::new(self.na, self.nb, &self.varying, &self.fixed)?;
        let band_hz = self.band_hz.ok_or(EstimatorError::MissingBand)?;
        for (what, h) in [
            ("length_scale_s", self.length_scale),
            ("prior_std", self.prior_std),
        ] {
            if let Hyper::Fixed(v) = h
                && !(v.is_finite() && v > 0.0)
            {
                return Err(EstimatorError::NotPositive { what, value: v });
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
        })
    }
}

/// A validated estimator; [`LtvEstimator::fit`] runs it on a record.
#[derive(Debug, Clone)]
pub struct LtvEstimator {
    pub(crate) structure: ModelStructure,
    pub(crate) band_hz: [f64; 2],
    length_scale: Hyper,
    prior_std: Hyper,
    iwls_iterations: usize,
    tolerance: f64,
    pub(crate) smooth_term: bool,
    pub(crate) transient_terms: usize,
    pub(crate) intersample: Intersample,
    padding_factor: f64,
    cutoff: f64,
    basis_count: Option<usize>,
    noise_window_bins: usize,
    method: Method,
    feedback: Feedback,
    sandwich: bool,
}

/// Relative weight of the smooth term's prior: in column-normalised coordinates its
/// precision is this fraction of one column's data information (scaled by the SE decay).
const SMOOTH_PRIOR_RELATIVE: f64 = 1e-6;

/// The signals of a record on the band, shared by all columns.
pub(crate) struct Spectra {
    pub n: usize,
    pub ts: f64,
    pub bins: Vec<usize>,
    /// `j w_k` on the band.
    pub jw: Vec<Complex64>,
    /// ZOH factor of the input on the band (ones when band-limited).
    pub input_factor: Vec<Complex64>,
    pub plan: RealDft,
}

impl Spectra {
    pub(crate) fn new(
        n: usize,
        ts: f64,
        band_hz: [f64; 2],
        intersample: Intersample,
    ) -> Result<Self> {
        let band = band_bins(n, ts, band_hz)?;
        let bins: Vec<usize> = band.collect();
        let t_total = n as f64 * ts;
        let jw: Vec<Complex64> = bins
            .iter()
            .map(|k| Complex64::new(0.0, 2.0 * PI * *k as f64 / t_total))
            .collect();
        let input_factor = jw
            .iter()
            .map(|s| match intersample {
                Intersample::BandLimited => Complex64::new(1.0, 0.0),
                Intersample::Zoh => (Complex64::new(1.0, 0.0) - (-s * ts).exp()) / (s * ts),
            })
            .collect();
        Ok(Self {
            n,
            ts,
            bins,
            jw,
            input_factor,
            plan: RealDft::cached(n),
        })
    }

    /// DFT of `x` on the band, times the input factor for the input side.
    pub(crate) fn band_dft(&self, x: &[f64], side: Side) -> Vec<Complex64> {
        let full = self.plan.forward(x);
        self.bins
            .iter()
            .enumerate()
            .map(|(i, k)| match side {
                Side::Output => full[*k],
                Side::Input => full[*k] * self.input_factor[i],
            })
            .collect()
    }

    /// `DFT{ g(t) x^(n)(t) }` on the band, without its transient, for a smooth `g` given by
    /// its sampled derivatives `g(i)`: the adjoint Leibniz identity
    /// `g x^(n) = sum_i (-1)^i C(n,i) d^{n-i}/dt^{n-i} [g^(i) x]`.
    pub(crate) fn product_dft(
        &self,
        g: &(dyn Fn(usize) -> Vec<f64> + Sync),
        x: &[f64],
        order: usize,
        side: Side,
    ) -> Vec<Complex64> {
        let terms: Vec<Vec<Complex64>> = (0..=order)
            .into_par_iter()
            .map(|i| {
                let product: Vec<f64> = g(i).iter().zip(x).map(|(a, b)| a * b).collect();
                self.band_dft(&product, side)
            })
            .collect();
        (0..self.bins.len())
            .map(|k| {
                let mut acc = Complex64::new(0.0, 0.0);
                for (i, term) in terms.iter().enumerate() {
                    let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
                    acc +=
                        term[k] * (sign * binomial(order, i)) * self.jw[k].powu((order - i) as u32);
                }
                acc
            })
            .collect()
    }
}

/// The binomial coefficient `C(n, k)` as a float (the adjoint Leibniz weights).
pub fn binomial(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

/// The columns of the linear problem for one basis.
pub(crate) struct Problem {
    pub unknowns: Vec<Unknown>,
    pub columns: Vec<Vec<Complex64>>,
    pub rhs: Vec<Complex64>,
    /// Unit-std prior variance `S(w_j)` of each regularised unknown (0 = flat prior).
    pub unit_variance: Vec<f64>,
}

impl LtvEstimator {
    /// A builder with the defaults (`na = 2`, `nb = 0`, `b0` fixed, all constant).
    pub fn builder() -> LtvEstimatorBuilder {
        LtvEstimatorBuilder::default()
    }

    /// Width of the local mean that estimates the equation-error variance, bins.
    pub(crate) fn noise_window_bins(&self) -> usize {
        self.noise_window_bins
    }

    /// The solution method.
    pub fn method(&self) -> Method {
        self.method
    }

    /// True when the prior std is tuned (not fixed by the user).
    pub(crate) fn prior_is_tuned(&self) -> bool {
        self.prior_std == Hyper::Auto
    }

    fn validate(&self, u: &[f64], y: &[f64], ts: f64) -> Result<()> {
        if u.len() != y.len() {
            return Err(EstimatorError::LengthMismatch {
                u: u.len(),
                y: y.len(),
            });
        }
        for (signal, x) in [("u", u), ("y", y)] {
            if let Some(index) = x.iter().position(|v| !v.is_finite()) {
                return Err(EstimatorError::NonFinite {
                    signal,
                    index,
                    value: x[index],
                });
            }
        }
        if !(ts.is_finite() && ts > 0.0) {
            return Err(EstimatorError::NotPositive {
                what: "sample time",
                value: ts,
            });
        }
        let needed = 16.max(4 * (self.structure.na.max(self.structure.nb) + 2));
        if u.len() < needed {
            return Err(EstimatorError::TooFewSamples {
                samples: u.len(),
                needed,
            });
        }
        Ok(())
    }

    pub(crate) fn basis_for(&self, record_s: f64, length_scale_s: f64) -> HilbertSe {
        let basis = HilbertSe::new(record_s, length_scale_s, self.padding_factor, self.cutoff);
        match self.basis_count {
            Some(count) => basis.with_count(count),
            None => basis,
        }
    }

    /// Build the columns for `basis`.
    pub(crate) fn problem(
        &self,
        spectra: &Spectra,
        u: &[f64],
        y: &[f64],
        basis: &HilbertSe,
    ) -> Problem {
        let signal = |side: Side| if side == Side::Output { y } else { u };
        let mut unknowns = Vec::new();
        let mut columns = Vec::new();
        let mut unit_variance = Vec::new();
        let (y_dft, u_dft) = rayon::join(
            || spectra.band_dft(y, Side::Output),
            || spectra.band_dft(u, Side::Input),
        );
        let plain = |c: Coefficient| -> Vec<Complex64> {
            let x = if c.side == Side::Output {
                &y_dft
            } else {
                &u_dft
            };
            x.iter()
                .zip(&spectra.jw)
                .map(|(v, s)| v * s.powu(c.order as u32) * c.sign())
                .collect()
        };
        for (index, (c, varying)) in self.structure.free.iter().enumerate() {
            unknowns.push(Unknown::Constant(index));
            columns.push(plain(*c));
            unit_variance.push(0.0);
            if *varying {
                let deviation: Vec<Vec<Complex64>> = (0..basis.len())
                    .into_par_iter()
                    .map(|j| {
                        let g = |i: usize| basis.sample(j, i, spectra.n, spectra.ts);
                        spectra
                            .product_dft(&g, signal(c.side), c.order, c.side)
                            .into_iter()
                            .map(|v| v * c.sign())
                            .collect()
                    })
                    .collect();
                for (j, col) in deviation.into_iter().enumerate() {
                    unknowns.push(Unknown::Deviation(index, j));
                    columns.push(col);
                    unit_variance.push(basis.prior_variance(j, 1.0));
                }
            }
        }
        let w_top = spectra.jw.last().map_or(1.0, |s| s.im);
        for r in 0..self.transient_terms {
            unknowns.push(Unknown::Transient(r));
            columns.push(
                spectra
                    .jw
                    .iter()
                    .map(|s| (s / w_top).powu(r as u32))
                    .collect(),
            );
            unit_variance.push(0.0);
        }
        if self.smooth_term {
            let smooth: Vec<Vec<Complex64>> = (0..basis.len())
                .into_par_iter()
                .map(|j| {
                    basis
                        .sampled_dft(j, &spectra.bins, spectra.n, spectra.ts)
                        .into_iter()
                        .map(|v| -v)
                        .collect()
                })
                .collect();
            for (j, col) in smooth.into_iter().enumerate() {
                unknowns.push(Unknown::Smooth(j));
                columns.push(col);
                unit_variance.push(basis.prior_variance(j, 1.0));
            }
        }
        let fixed = self.structure.fixed;
        let rhs = plain(fixed).into_iter().map(|v| -v).collect();
        Problem {
            unknowns,
            columns,
            rhs,
            unit_variance,
        }
    }

    /// Estimate the model from `u`, `y` sampled at `ts` seconds.
    pub fn fit(&self, u: &[f64], y: &[f64], ts: f64) -> Result<LtvEstimate> {
        self.validate(u, y, ts)?;
        let n = u.len();
        let record_s = n as f64 * ts;
        let spectra = Spectra::new(n, ts, self.band_hz, self.intersample)?;
        let bins = spectra.bins.len();
        let candidates: Vec<f64> = match (
            self.length_scale,
            self.structure.has_varying() || self.smooth_term,
        ) {
            (Hyper::Fixed(l), _) => vec![l],
            (Hyper::Auto, true) => [2.0, 3.0, 5.0, 8.0, 12.0]
                .iter()
                .map(|d| record_s / d)
                .collect(),
            (Hyper::Auto, false) => vec![record_s / 5.0],
        };
        let mut best: Option<(f64, HilbertSe, Problem)> = None;
        let ones = vec![1.0; bins];
        for l in candidates.iter().copied() {
            let basis = self.basis_for(record_s, l);
            let problem = self.problem(&spectra, u, y, &basis);
            let p = problem.columns.len();
            if 2 * bins < p {
                return Err(EstimatorError::TooFewEquations {
                    bins,
                    equations: 2 * bins,
                    unknowns: p,
                });
            }
            let evidence = if candidates.len() > 1 {
                let normal = Normal::new(&problem.columns, &problem.rhs, &ones)?;
                self.tune(&problem, &normal, None, None)?.2
            } else {
                0.0
            };
            if best.as_ref().is_none_or(|b| evidence > b.0) {
                best = Some((evidence, basis, problem));
            }
        }
        let (_, basis, problem) = best.expect("at least one length scale");
        self.iterate(spectra, basis, problem)
    }

    /// Relative prior precisions `r_e` for the given per-coefficient `lambda` (auto) or
    /// fixed prior std and `omega`.
    pub(crate) fn relative_precision(
        &self,
        problem: &Problem,
        normal: &Normal,
        lambda: &[f64],
    ) -> Vec<f64> {
        let first_unit = problem
            .unknowns
            .iter()
            .zip(&problem.unit_variance)
            .find(|(u, _)| matches!(u, Unknown::Smooth(0)))
            .map_or(1.0, |(_, v)| *v);
        problem
            .unknowns
            .iter()
            .enumerate()
            .map(|(e, unknown)| match unknown {
                Unknown::Deviation(c, _) => lambda[self.group(*c)] / problem.unit_variance[e],
                Unknown::Smooth(_) => {
                    SMOOTH_PRIOR_RELATIVE * first_unit
                        / (problem.unit_variance[e] * normal.scale[e] * normal.scale[e])
                }
                _ => 0.0,
            })
            .collect()
    }

    /// Index of free coefficient `c` among the varying ones.
    pub(crate) fn group(&self, c: usize) -> usize {
        self.structure.free[..c].iter().filter(|(_, v)| *v).count()
    }

    fn groups(&self) -> usize {
        self.structure.free.iter().filter(|(_, v)| *v).count()
    }

    /// Hyperparameters for one weight set: returns `(lambda, omega, log evidence)`.
    /// `omega_fixed` is the absolute noise precision scale when the prior std is fixed.
    fn tune(
        &self,
        problem: &Problem,
        normal: &Normal,
        omega_fixed: Option<f64>,
        warm_start: Option<&[f64]>,
    ) -> Result<(Vec<f64>, f64, f64)> {
        let groups = self.groups();
        match (self.prior_std, omega_fixed) {
            (Hyper::Fixed(s), Some(omega)) => {
                let lambda = vec![1.0 / (omega * s * s); groups];
                let r = self.relative_precision(problem, normal, &lambda);
                let sol = normal.solve(&r)?;
                Ok((lambda, omega, normal.log_evidence(&sol, &r, omega)))
            }
            (Hyper::Fixed(s), None) => {
                // First pass with a fixed prior: estimate omega from the residual of a
                // weak-prior solve, then use the user's prior.
                let weak = vec![1e-6 / (s * s); groups];
                let r = self.relative_precision(problem, normal, &weak);
                let sol = normal.solve(&r)?;
                let omega = normal.profiled_omega(&sol, &r);
                self.tune(problem, normal, Some(omega), None)
            }
            (Hyper::Auto, _) => {
                // Centre of the search: prior information equal to one column's data
                // information for the first basis function of each group.
                let cold: Vec<f64> = (0..groups)
                    .map(|g| {
                        let e = problem
                            .unknowns
                            .iter()
                            .position(
                                |u| matches!(u, Unknown::Deviation(c, 0) if self.group(*c) == g),
                            )
                            .expect("each group has a first function");
                        (problem.unit_variance[e] / (normal.scale[e] * normal.scale[e])).log10()
                    })
                    .collect();
                // A cold start scans 24 decades in steps of one; a warm start (the previous
                // IWLS pass) 2 decades in steps of a half. Then 16 golden-section steps (to 2e-3 decades).
                let (mut log_lambda, half_width, step) = match warm_start {
                    Some(previous) => (
                        previous.iter().map(|l| l.log10()).collect::<Vec<_>>(),
                        2,
                        0.5,
                    ),
                    None => (cold, 12, 1.0),
                };
                let objective = |ll: &[f64]| -> f64 {
                    let lambda: Vec<f64> = ll.iter().map(|v| 10f64.powf(*v)).collect();
                    let r = self.relative_precision(problem, normal, &lambda);
                    match normal.solve(&r) {
                        Ok(sol) => {
                            let omega = normal.profiled_omega(&sol, &r);
                            -normal.log_evidence(&sol, &r, omega)
                        }
                        Err(_) => f64::INFINITY,
                    }
                };
                let sweeps = if groups > 1 { 3 } else { 1 };
                for _ in 0..sweeps {
                    for g in 0..groups {
                        let centre = log_lambda[g];
                        let mut best = (centre, f64::INFINITY);
                        for offset in -half_width..=half_width {
                            let mut trial = log_lambda.clone();
                            trial[g] = centre + step * offset as f64;
                            let v = objective(&trial);
                            if v < best.1 {
                                best = (trial[g], v);
                            }
                        }
                        let (arg, _) = golden_min(
                            |x| {
                                let mut trial = log_lambda.clone();
                                trial[g] = x;
                                objective(&trial)
                            },
                            best.0 - step,
                            best.0 + step,
                            16,
                        );
                        log_lambda[g] = arg;
                    }
                }
                let lambda: Vec<f64> = log_lambda.iter().map(|v| 10f64.powf(*v)).collect();
                let r = self.relative_precision(problem, normal, &lambda);
                let sol = normal.solve(&r)?;
                let omega = normal.profiled_omega(&sol, &r);
                Ok((lambda, omega, normal.log_evidence(&sol, &r, omega)))
            }
        }
    }

    /// First solve, then IWLS reweighting; assemble the estimate.
    fn iterate(&self, spectra: Spectra, basis: HilbertSe, problem: Problem) -> Result<LtvEstimate> {
        let bins = spectra.bins.len();
        let mut w0 = vec![1.0; bins];
        let mut normal = Normal::new(&problem.columns, &problem.rhs, &w0)?;
        let (mut lambda, mut omega, mut evidence) = self.tune(&problem, &normal, None, None)?;
        let mut r = self.relative_precision(&problem, &normal, &lambda);
        let mut solution: Solution = normal.solve(&r)?;
        let mut iterations = 0;
        let mut converged = self.iwls_iterations == 0;
        let mut last_change = f64::NAN;
        for _ in 0..self.iwls_iterations {
            let residual = residuals(&problem, &solution.x);
            // sigma_k^2 = E|E_k|^2 by a local mean; weights w_k = 2 / sigma_k^2.
            let sigma2 = local_mean(
                &residual.iter().map(|e| e.norm_sqr()).collect::<Vec<_>>(),
                self.noise_window_bins,
            );
            if sigma2.iter().any(|v| !(*v > 0.0 && v.is_finite())) {
                break; // an exact fit: nothing to reweight
            }
            let mean_precision = sigma2.iter().map(|v| 1.0 / v).sum::<f64>() / bins as f64;
            w0 = sigma2.iter().map(|v| 1.0 / (v * mean_precision)).collect();
            normal = Normal::new(&problem.columns, &problem.rhs, &w0)?;
            let fixed_omega = match self.prior_std {
                Hyper::Fixed(_) => Some(2.0 * mean_precision),
                Hyper::Auto => None,
            };
            let tuned = self.tune(&problem, &normal, fixed_omega, Some(&lambda))?;
            lambda = tuned.0;
            omega = tuned.1;
            evidence = tuned.2;
            r = self.relative_precision(&problem, &normal, &lambda);
            let next = normal.solve(&r)?;
            iterations += 1;
            let change = relative_change(&solution.x, &next.x, &normal.scale);
            solution = next;
            last_change = change;
            if change < self.tolerance {
                converged = true;
                break;
            }
        }
        let condition = normal.condition(&r);
        if condition.is_nan() || condition >= 1e14 {
            return Err(EstimatorError::Singular {
                condition,
                hint: "collinear regressors: too few excited bins, an unidentifiable coefficient, or too many transient terms",
            });
        }
        let prior_std: Vec<f64> = lambda.iter().map(|l| 1.0 / (omega * l).sqrt()).collect();
        let mut diagnostics = Diagnostics {
            method: self.method,
            iwls_iterations: iterations,
            converged,
            last_relative_change: last_change,
            cost: 0.0,
            noise_variance: w0.iter().map(|w| 2.0 / (omega * w)).collect(),
            condition_number: condition,
            log_evidence: evidence,
            length_scale_s: basis.length_scale_s,
            prior_std,
            basis_count: basis.count,
            padding_s: basis.padding_s,
            bins: spectra.bins.clone(),
            unknowns: problem.columns.len(),
            sensor_noise_variance: None,
            gtls_passes: 0,
            gtls_converged: false,
            gtls_last_change: f64::NAN,
        };
        let (x, covariance) = match self.method {
            Method::Ls => {
                let covariance = normal.covariance(&solution, omega);
                (solution.x, covariance)
            }
            Method::Gtls if w0.iter().any(|w| !(omega * w).is_finite()) => {
                // An exact fit (zero residual): no noise to correct; least squares stands.
                diagnostics.sensor_noise_variance = Some(0.0);
                diagnostics.gtls_converged = true;
                let covariance = normal.covariance(&solution, omega);
                (solution.x, covariance)
            }
            Method::Gtls => {
                // Absolute weights and prior precisions (omega = 1): w_k = 2 / sigma_k^2.
                let weights: Vec<f64> = w0.iter().map(|w| omega * w).collect();
                let lambda_abs: Vec<f64> = lambda.iter().map(|l| omega * l).collect();
                let gtls = Gtls::new(self, &spectra, &problem, &basis, &self.feedback);
                let refined = gtls.refine(&solution.x, &weights, &lambda_abs, self.sandwich)?;
                diagnostics.prior_std = refined.prior_std.clone();
                diagnostics.noise_variance = refined.noise_variance;
                diagnostics.condition_number = refined.condition;
                diagnostics.sensor_noise_variance = Some(refined.sensor_variance);
                diagnostics.gtls_passes = refined.passes;
                diagnostics.gtls_converged = refined.converged;
                diagnostics.gtls_last_change = refined.last_change;
                (refined.x, refined.covariance)
            }
        };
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
}

/// `E_k(x) = sum_c x_c A_c(k) - b(k)`.
pub(crate) fn residuals(problem: &Problem, x: &[f64]) -> Vec<Complex64> {
    (0..problem.rhs.len())
        .map(|k| {
            problem
                .columns
                .iter()
                .zip(x)
                .map(|(col, v)| col[k] * v)
                .sum::<Complex64>()
                - problem.rhs[k]
        })
        .collect()
}

pub(crate) fn local_mean(values: &[f64], window: usize) -> Vec<f64> {
    let n = values.len();
    let half = window / 2;
    let mut prefix = vec![0.0; n + 1];
    for i in 0..n {
        prefix[i + 1] = prefix[i] + values[i];
    }
    (0..n)
        .map(|i| {
            let lo = i.saturating_sub(half);
            let hi = (i + half + 1).min(n);
            (prefix[hi] - prefix[lo]) / (hi - lo) as f64
        })
        .collect()
}

fn relative_change(old: &[f64], new: &[f64], scale: &[f64]) -> f64 {
    let mut num = 0.0;
    let mut den = 0.0;
    for ((a, b), d) in old.iter().zip(new).zip(scale) {
        num += ((a - b) / d).powi(2);
        den += (a / d).powi(2);
    }
    (num / den.max(f64::MIN_POSITIVE)).sqrt()
}
