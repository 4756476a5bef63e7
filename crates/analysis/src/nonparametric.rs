//! A nonparametric estimate of the frozen frequency response along a record excited by a
//! periodic multisine: what an operando-impedance user computes without a parametric model.
//!
//! The record is cut into its periods `P` (the first dropped as the transient's when four
//! or more remain); in period `m` the response at each excited line `l` is the ratio of the
//! DFTs over that period,
//!
//! ```text
//! G_m(l) = sign Y_m(l) / U_m(l),        t_m = the period's centre,
//! ```
//!
//! the quasi-stationary estimate of one period (Pintelon & Schoukens, *System
//! Identification: A Frequency Domain Approach*, 2nd ed., section 2.4: the per-period FRF
//! of a periodic excitation). Its variation over the record is then smoothed per line by a
//! polynomial of degree `d` in time fitted by least squares to the real and imaginary parts
//! of `G_m(l)` over the periods, as in operando EIS, where the impedance at each excited
//! frequency is a low-order polynomial in time (Hallemans et al., "Operando electrochemical
//! impedance spectroscopy and its application to commercial Li-ion batteries", J. Power
//! Sources 547, 2022). The std of the smoothed value at `t` is `sigma sqrt(v(t)' (V'V)^-1
//! v(t))`, `sigma^2` the residual variance of that line's part over the periods (noise, and
//! the variation a polynomial of degree `d` does not follow, within one period's leakage).
//!
//! Excited lines are the bins of the band where the input's power, averaged over the
//! periods, is at least 1 % of the band's largest. A period that is not a whole number of
//! samples is an error (the lines would leak).
//!
//! # Example
//! ```
//! use ltvid_analysis::nonparametric::nonparametric_response;
//!
//! // y = 2 u on a periodic input: the response is 2 at every line, at every time.
//! let (ts, period_s) = (0.1, 10.0);
//! let u: Vec<f64> = (0..1000)
//!     .map(|i| {
//!         let t = i as f64 * ts;
//!         (1..=5).map(|k| (2.0 * std::f64::consts::PI * 0.1 * k as f64 * t + k as f64).sin()).sum()
//!     })
//!     .collect();
//! let y: Vec<f64> = u.iter().map(|v| 2.0 * v).collect();
//! let response = nonparametric_response(&u, &y, ts, period_s, [0.05, 1.0], 2, 1.0)?;
//! assert_eq!(response.lines_hz.len(), 5);
//! let (value, _, _) = response.at(0, 50.0);
//! assert!((value.re - 2.0).abs() < 1e-9 && value.im.abs() < 1e-9);
//! # Ok::<(), ltvid_analysis::AnalysisError>(())
//! ```

use faer::Mat;
use faer::linalg::solvers::Solve;
use num_complex::Complex64;

use ltvid_signals::RealDft;

use crate::error::{AnalysisError, Result, check_finite};

/// The per-period responses and their polynomial smoothing in time, per excited line.
#[derive(Debug, Clone, PartialEq)]
pub struct NonparametricResponse {
    /// The excited lines, Hz.
    pub lines_hz: Vec<f64>,
    /// Centre times of the periods used, s.
    pub period_times_s: Vec<f64>,
    /// `G_m(l)`, period-major: `per_period[m][l]`.
    pub per_period: Vec<Vec<Complex64>>,
    /// Degree of the polynomials in time.
    pub degree: usize,
    /// Per line, the polynomial coefficients of the real and of the imaginary part in the
    /// normalised time `(t - centre) / half_span`.
    coefficients: Vec<[Vec<f64>; 2]>,
    /// Per line, the residual std of the real and of the imaginary part.
    residual_std: Vec<[f64; 2]>,
    /// `(V'V)^-1` of the normalised Vandermonde matrix, row-major.
    inverse_gram: Vec<f64>,
    centre_s: f64,
    half_span_s: f64,
}

impl NonparametricResponse {
    /// The smoothed response at line `line` and time `t` (s): `(value, std_re, std_im)`.
    pub fn at(&self, line: usize, t: f64) -> (Complex64, f64, f64) {
        let tau = (t - self.centre_s) / self.half_span_s;
        let v: Vec<f64> = (0..=self.degree).map(|p| tau.powi(p as i32)).collect();
        let k = self.degree + 1;
        let quadratic: f64 = (0..k)
            .map(|i| {
                (0..k)
                    .map(|j| v[i] * self.inverse_gram[i * k + j] * v[j])
                    .sum::<f64>()
            })
            .sum();
        let [re, im] = &self.coefficients[line];
        let eval = |c: &[f64]| c.iter().zip(&v).map(|(a, b)| a * b).sum::<f64>();
        let [s_re, s_im] = self.residual_std[line];
        let leverage = quadratic.max(0.0).sqrt();
        (
            Complex64::new(eval(re), eval(im)),
            s_re * leverage,
            s_im * leverage,
        )
    }
}

/// The nonparametric response `sign Y/U` of the record `(u, y)` sampled at `ts`, excited
/// with period `period_s`, at the excited lines within `band_hz`, smoothed in time by
/// polynomials of degree `degree` (lowered to leave two residual degrees of freedom when
/// the record has few periods). Errors: unequal lengths, non-finite samples, a period that
/// is not a whole number of samples, fewer than 3 periods, no excited line in the band.
pub fn nonparametric_response(
    u: &[f64],
    y: &[f64],
    ts: f64,
    period_s: f64,
    band_hz: [f64; 2],
    degree: usize,
    sign: f64,
) -> Result<NonparametricResponse> {
    check_finite("input", u)?;
    check_finite("output", y)?;
    if u.len() != y.len() {
        return Err(AnalysisError::LengthMismatch {
            what: "input and output",
            left: u.len(),
            right: y.len(),
        });
    }
    let samples = (period_s / ts).round();
    if !(samples >= 4.0 && (samples * ts - period_s).abs() <= 1e-9 * period_s.max(1.0)) {
        return Err(AnalysisError::InvalidSetting {
            what: "the excitation's period in samples (a whole number of at least 4)",
            value: period_s / ts,
        });
    }
    let np = samples as usize;
    let total = u.len() / np;
    if total < 3 {
        return Err(AnalysisError::InvalidSetting {
            what: "the number of whole excitation periods in the record (at least 3)",
            value: total as f64,
        });
    }
    let first = usize::from(total >= 4);
    let plan = RealDft::cached(np);
    let spectra: Vec<(Vec<Complex64>, Vec<Complex64>)> = (first..total)
        .map(|m| {
            let range = m * np..(m + 1) * np;
            (plan.forward(&u[range.clone()]), plan.forward(&y[range]))
        })
        .collect();
    let band: Vec<usize> = (1..plan.bins())
        .filter(|k| {
            let f = *k as f64 / period_s;
            f >= band_hz[0] * (1.0 - 1e-9) && f <= band_hz[1] * (1.0 + 1e-9)
        })
        .collect();
    let power: Vec<f64> = band
        .iter()
        .map(|k| spectra.iter().map(|(us, _)| us[*k].norm_sqr()).sum::<f64>())
        .collect();
    let largest = power.iter().cloned().fold(0.0f64, f64::max);
    let lines: Vec<usize> = band
        .iter()
        .zip(&power)
        .filter(|(_, p)| largest > 0.0 && **p >= 0.01 * largest)
        .map(|(k, _)| *k)
        .collect();
    if lines.is_empty() {
        return Err(AnalysisError::NoPowerInBand);
    }
    let per_period: Vec<Vec<Complex64>> = spectra
        .iter()
        .map(|(us, ys)| lines.iter().map(|k| sign * ys[*k] / us[*k]).collect())
        .collect();
    let times: Vec<f64> = (first..total)
        .map(|m| (m as f64 + 0.5) * np as f64 * ts)
        .collect();
    smooth(lines, period_s, times, per_period, degree)
}

/// Fit the polynomials in time per line and part (see the module docs).
fn smooth(
    lines: Vec<usize>,
    period_s: f64,
    times: Vec<f64>,
    per_period: Vec<Vec<Complex64>>,
    degree: usize,
) -> Result<NonparametricResponse> {
    let m = times.len();
    let degree = degree.min(m.saturating_sub(3));
    let k = degree + 1;
    let centre_s = 0.5 * (times[0] + times[m - 1]);
    let half_span_s = (0.5 * (times[m - 1] - times[0])).max(f64::MIN_POSITIVE);
    let vandermonde = Mat::from_fn(m, k, |i, p| {
        ((times[i] - centre_s) / half_span_s).powi(p as i32)
    });
    let gram = vandermonde.transpose() * &vandermonde;
    let lu = gram.partial_piv_lu();
    let inverse = lu.solve(Mat::<f64>::identity(k, k));
    let inverse_gram: Vec<f64> = (0..k * k).map(|i| inverse[(i / k, i % k)]).collect();
    let mut coefficients = Vec::with_capacity(lines.len());
    let mut residual_std = Vec::with_capacity(lines.len());
    for line in 0..lines.len() {
        let mut parts: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
        let mut stds = [0.0; 2];
        for (part, (c, s)) in parts.iter_mut().zip(stds.iter_mut()).enumerate() {
            let values: Vec<f64> = per_period
                .iter()
                .map(|g| if part == 0 { g[line].re } else { g[line].im })
                .collect();
            let rhs = Mat::from_fn(k, 1, |p, _| {
                (0..m).map(|i| vandermonde[(i, p)] * values[i]).sum::<f64>()
            });
            let solution = lu.solve(&rhs);
            *c = (0..k).map(|p| solution[(p, 0)]).collect();
            let rss: f64 = (0..m)
                .map(|i| {
                    let fitted: f64 = (0..k).map(|p| vandermonde[(i, p)] * c[p]).sum();
                    (values[i] - fitted).powi(2)
                })
                .sum();
            *s = (rss / (m - k) as f64).sqrt();
        }
        coefficients.push(parts);
        residual_std.push(stds);
    }
    Ok(NonparametricResponse {
        lines_hz: lines.iter().map(|l| *l as f64 / period_s).collect(),
        period_times_s: times,
        per_period,
        degree,
        coefficients,
        residual_std,
        inverse_gram,
        centre_s,
        half_span_s,
    })
}
