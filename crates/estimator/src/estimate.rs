//! The estimate: coefficients and their posterior std at any time, diagnostics, and the
//! estimated LTV operator applied to other signals.

use faer::Mat;
use num_complex::Complex64;

use rayon::prelude::*;

use crate::basis::{HilbertSe, SAMPLE_BLOCK};
use crate::error::Result;
use crate::model::Coefficient;
use crate::problem::Unknown;
use crate::settings::{Method, Settings};
use crate::spectra::{Spectra, smooth_column, tone_column, tone_value, transient_column};

mod operator;
mod posterior;

/// What the fit reports besides the coefficients.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct Diagnostics {
    /// The solution method.
    pub method: Method,
    /// The bin weighting used (`Auto` resolved).
    pub weighting: crate::settings::BinWeighting,
    /// IWLS reweighted solves done after the first.
    pub iwls_iterations: usize,
    /// True when IWLS stopped on the tolerance (or none was asked for).
    pub converged: bool,
    /// Relative change of the estimate at the last IWLS pass (NaN without IWLS).
    pub last_relative_change: f64,
    /// Final weighted cost `sum_k 2 |E_k|^2 / sigma_k^2`.
    pub cost: f64,
    /// Estimated equation-error variance `sigma_k^2 = E|E_k|^2` per band bin.
    pub noise_variance: Vec<f64>,
    /// Condition number of the column-scaled regularised normal matrix.
    pub condition_number: f64,
    /// Log marginal likelihood (evidence) at the final hyperparameters.
    pub log_evidence: f64,
    /// SE length scale used, s.
    pub length_scale_s: f64,
    /// Prior std of each varying coefficient (in the order of the model), its units.
    pub prior_std: Vec<f64>,
    /// Basis size `J`.
    pub basis_count: usize,
    /// Padding `L'`, s.
    pub padding_s: f64,
    /// The DFT bins of the band.
    pub bins: Vec<usize>,
    /// Number of real unknowns.
    pub unknowns: usize,
    /// [`Method::Gtls`]: the estimated variance of the white sensor noise on the output,
    /// per sample, in the output's units squared (`None` for least squares).
    pub sensor_noise_variance: Option<f64>,
    /// The white-noise variance of the measured output read above the band
    /// ([`crate::NoiseCheck::OutOfBand`]; `None` when not checked or too few bins there).
    pub out_of_band_noise_variance: Option<f64>,
    /// The largest sub-window floor above the band over the smallest: near 1 for white
    /// sensor noise, large where a filter on the output removes the noise above the band.
    pub out_of_band_floor_spread: Option<f64>,
    /// True when the GTLS noise level exceeded [`crate::NOISE_FLOOR_RATIO`] times the
    /// out-of-band floor, so that the least-squares estimate was kept (the residual is
    /// model error, not sensor noise); `sensor_noise_variance` is then the floor.
    pub gtls_skipped: bool,
    /// GTLS passes done.
    pub gtls_passes: usize,
    /// True when the GTLS passes stopped on their tolerance.
    pub gtls_converged: bool,
    /// Largest relative change of a coefficient trajectory at the last GTLS pass.
    pub gtls_last_change: f64,
}

/// The fitted LTV model.
pub struct LtvEstimate {
    estimator: Settings,
    spectra: Spectra,
    basis: HilbertSe,
    unknowns: Vec<Unknown>,
    x: Vec<f64>,
    covariance: Mat<f64>,
    residual: Vec<Complex64>,
    /// What the fit reports.
    pub diagnostics: Diagnostics,
}

impl std::fmt::Debug for LtvEstimate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LtvEstimate")
            .field("coefficients", &self.coefficients())
            .field("diagnostics", &self.diagnostics)
            .finish()
    }
}

impl LtvEstimate {
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        estimator: Settings,
        spectra: Spectra,
        basis: HilbertSe,
        unknowns: Vec<Unknown>,
        x: Vec<f64>,
        covariance: Mat<f64>,
        residual: Vec<Complex64>,
        diagnostics: Diagnostics,
    ) -> Self {
        Self {
            estimator,
            spectra,
            basis,
            unknowns,
            x,
            covariance,
            residual,
            diagnostics,
        }
    }

    /// Every coefficient `a0..a_na, b0..b_nb` (the fixed one included).
    pub fn coefficients(&self) -> Vec<Coefficient> {
        let (na, nb) = self.orders();
        Coefficient::all(na, nb).collect()
    }

    /// The record's duration `N Ts`, s.
    pub fn duration_s(&self) -> f64 {
        self.spectra.n as f64 * self.spectra.ts
    }

    /// The sample time, s.
    pub fn sample_time_s(&self) -> f64 {
        self.spectra.ts
    }

    /// The record length `N`.
    pub fn samples(&self) -> usize {
        self.spectra.n
    }

    /// The basis of the time-varying deviations.
    pub fn basis(&self) -> &HilbertSe {
        &self.basis
    }

    /// The coefficient fixed to 1.
    pub fn fixed(&self) -> Coefficient {
        self.estimator.structure.fixed
    }

    /// Output and input orders `(na, nb)`.
    pub fn orders(&self) -> (usize, usize) {
        (self.estimator.structure.na, self.estimator.structure.nb)
    }

    /// True when the coefficient varies in time.
    pub fn is_varying(&self, coefficient: impl Into<Coefficient>) -> Result<bool> {
        let c = self.within(coefficient)?;
        Ok(self
            .estimator
            .structure
            .free
            .iter()
            .any(|(f, v)| *f == c && *v))
    }

    /// The coefficient when this model has it, else [`EstimatorError::UnknownCoefficient`](crate::EstimatorError::UnknownCoefficient).
    fn within(&self, coefficient: impl Into<Coefficient>) -> Result<Coefficient> {
        let (na, nb) = self.orders();
        coefficient.into().within(na, nb)
    }

    fn free_index(&self, c: Coefficient) -> Option<usize> {
        self.estimator
            .structure
            .free
            .iter()
            .position(|(f, _)| *f == c)
    }

    /// The coefficient at time `t` (seconds from the record start; 1 for the fixed one).
    pub fn coefficient(&self, coefficient: impl Into<Coefficient>, t: f64) -> Result<f64> {
        let c = self.within(coefficient)?;
        Ok(match self.row(c, t) {
            None => 1.0,
            Some(v) => v.iter().zip(&self.x).map(|(a, b)| a * b).sum(),
        })
    }

    /// The `order`-th time derivative of the coefficient at `t` (analytic, from the basis).
    pub fn coefficient_derivative(
        &self,
        coefficient: impl Into<Coefficient>,
        t: f64,
        order: usize,
    ) -> Result<f64> {
        if order == 0 {
            return self.coefficient(coefficient, t);
        }
        let c = self.within(coefficient)?;
        let Some(index) = self.free_index(c) else {
            return Ok(0.0);
        };
        Ok(self
            .unknowns
            .iter()
            .zip(&self.x)
            .map(|(u, v)| match *u {
                Unknown::Deviation(i, j) if i == index => v * self.basis.eval(j, t, order),
                _ => 0.0,
            })
            .sum())
    }

    /// The coefficient's `order`-th derivative at every sample time `n Ts`.
    /// Equal to [`LtvEstimate::coefficient_derivative`] at each sample time, computed from
    /// the basis functions' sampled form ([`HilbertSe::sample`]) in `O(N J)` products.
    pub fn sampled_coefficient(
        &self,
        coefficient: impl Into<Coefficient>,
        order: usize,
    ) -> Result<Vec<f64>> {
        let c = self.within(coefficient)?;
        let n = self.spectra.n;
        let Some(index) = self.free_index(c) else {
            // The fixed coefficient: 1, its derivatives 0.
            return Ok(vec![if order == 0 { 1.0 } else { 0.0 }; n]);
        };
        let mut out = vec![0.0; n];
        // Block by block (each block's sums stay in cache while every function is added,
        // where a pass per function streamed the whole record), the same sums in the same
        // order as function by function over the record.
        out.par_chunks_mut(SAMPLE_BLOCK)
            .enumerate()
            .for_each(|(block, chunk)| {
                let start = block * SAMPLE_BLOCK;
                for (unknown, value) in self.unknowns.iter().zip(&self.x) {
                    match *unknown {
                        Unknown::Constant(i) if i == index && order == 0 => {
                            chunk.iter_mut().for_each(|o| *o += value);
                        }
                        Unknown::Deviation(i, j) if i == index => {
                            let range = start..start + chunk.len();
                            let sampled = self.basis.samples_of(j, order, range, self.spectra.ts);
                            for (o, s) in chunk.iter_mut().zip(sampled) {
                                *o += value * s;
                            }
                        }
                        _ => {}
                    }
                }
            });
        Ok(out)
    }

    /// The coefficient and its std at every sample time `n Ts` of the record.
    pub fn coefficient_series(
        &self,
        coefficient: impl Into<Coefficient>,
    ) -> Result<(Vec<f64>, Vec<f64>)> {
        let c = self.within(coefficient)?;
        let times: Vec<f64> = (0..self.spectra.n)
            .map(|i| i as f64 * self.spectra.ts)
            .collect();
        let values = times
            .iter()
            .map(|t| self.coefficient(c, *t))
            .collect::<Result<Vec<_>>>()?;
        let stds = times
            .iter()
            .map(|t| self.coefficient_std(c, *t))
            .collect::<Result<Vec<_>>>()?;
        Ok((values, stds))
    }

    /// The residual `E_k` of the estimated equation on the band bins.
    pub fn residual(&self) -> &[Complex64] {
        &self.residual
    }

    /// `j w_k` of the band bins.
    pub fn band_jw(&self) -> &[Complex64] {
        &self.spectra.jw
    }

    /// The input's intersample factor `F(j w_k)` on the band bins (1 band-limited,
    /// `(1 - exp(-j w Ts)) / (j w Ts)` held), by which the input side of the equation is
    /// multiplied.
    pub fn input_factor(&self) -> &[Complex64] {
        &self.spectra.input_factor
    }

    /// The estimated transient polynomial plus smooth term (and tones) on the band bins, as they
    /// enter the equation `A{y} - B{u} + transient - f = E` of the estimation record:
    /// one value per band bin (`diagnostics.bins.len()`, in the order of
    /// `diagnostics.bins`), the sum over [`Self::boundary_and_smooth_columns`] weighted by
    /// their estimated values.
    pub fn boundary_and_smooth(&self) -> Vec<Complex64> {
        let columns = self.boundary_and_smooth_columns();
        let mut out = vec![Complex64::new(0.0, 0.0); self.spectra.jw.len()];
        for (col, value) in columns.iter().zip(self.boundary_and_smooth_values()) {
            for k in 0..out.len() {
                out[k] += col[k] * value;
            }
        }
        out
    }

    /// The regressor columns of the transient terms, of the smooth term and of the tones,
    /// for estimating them on another record with the coefficients frozen.
    ///
    /// Dimensions: `R + S + 6 Q` columns, each of `F` values, where `F =
    /// diagnostics.bins.len()` (value `k` is at DFT bin `diagnostics.bins[k]`), `R` the
    /// transient terms (column `r < R` is `(j w_k / w_top)^r`, `w_top` the band's top
    /// angular frequency), `S` the smooth term's basis functions (`0` when the smooth term
    /// is off; column `R + j` is `-DFT{phi_j}` of basis function `j`, the smooth term
    /// entering with a minus sign) and `Q` the tones (each `-DFT{P_m(2t/T - 1) cos}` and
    /// `-DFT{... sin}` for its [`TONE_MODULATORS`](crate::TONE_MODULATORS) modulators).
    pub fn boundary_and_smooth_columns(&self) -> Vec<Vec<Complex64>> {
        self.unknowns
            .iter()
            .filter_map(|u| match *u {
                Unknown::Transient(r) => Some(transient_column(&self.spectra, r)),
                Unknown::Smooth(j) => Some(smooth_column(&self.spectra, &self.basis, j)),
                Unknown::Tone(i, m, sine) => Some(tone_column(
                    &self.spectra,
                    self.estimator.tones_hz[i],
                    m,
                    sine,
                )),
                _ => None,
            })
            .collect()
    }

    fn boundary_and_smooth_values(&self) -> Vec<f64> {
        self.unknowns
            .iter()
            .zip(&self.x)
            .filter(|(u, _)| {
                matches!(
                    u,
                    Unknown::Transient(_) | Unknown::Smooth(_) | Unknown::Tone(..)
                )
            })
            .map(|(_, v)| *v)
            .collect()
    }

    /// The smooth term `f(t)` at `t`, with the tones fitted beside the model (0 when
    /// neither is on).
    pub fn smooth_term(&self, t: f64) -> f64 {
        self.unknowns
            .iter()
            .zip(&self.x)
            .map(|(u, v)| match *u {
                Unknown::Smooth(j) => v * self.basis.eval(j, t, 0),
                Unknown::Tone(i, m, sine) => {
                    let record_s = self.spectra.n as f64 * self.spectra.ts;
                    v * tone_value(t, record_s, self.estimator.tones_hz[i], m, sine)
                }
                _ => 0.0,
            })
            .sum()
    }

    fn position(&self, unknown: Unknown) -> usize {
        self.unknowns
            .iter()
            .position(|u| *u == unknown)
            .expect("unknown present by construction")
    }
}
