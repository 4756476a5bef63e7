//! The model's own misfit, measured from its residual: how far the frozen response of an
//! estimate is from the system's, beyond what the sensor noise explains.
//!
//! The posterior bands of an estimate hold the noise. A model of too low an order also
//! misfits: on the battery stand-in at 40 dB the order-3 impedance is off by several
//! posterior std at 0.05-2 Hz (`docs/benchmarks.md`). That misfit is in the residual. On
//! the band, the equation error is `E = A{y} - B{u} - transient - f`, so the part of the
//! output that the model does not explain, relative to what it does, is `E / A{y}`: for a
//! frozen response `Z = B/A` and `y ~ Z_true u`, `E / A{y} ~ 1 - Z / Z_true`, the relative
//! error of the response. Its power, less the power the sensor noise puts there, measures
//! the misfit:
//!
//! ```text
//! delta^2(t_w, f) = max(0, sum_k (|E_w(k)|^2 - lambda sum_t h_w(t)^2 |A(t, j w_k)|^2))
//!                   / sum_k |A{y}_w(k)|^2,
//! ```
//!
//! with `E_w`, `A{y}_w` the DFTs of the band-limited signals `e(t)`, `A{y}(t)` under a Hann
//! window `h_w` of length `window_s` (non-overlapping windows; the taper keeps the slow
//! content of one window from leaking into the others' bins), the sums over the window's
//! bins within half an octave of `f` (or the nearest bin when none is), `lambda` the sensor noise variance (white, on `y`), and
//! `delta^2` averaged over each window and its neighbours. Then `delta |Z|` is the RMS of the
//! complex misfit there, `delta |Z| / sqrt(2)` per real component.
//!
//! Measured on the battery stand-in (order 3, 40 dB, 6 noise seeds, 3360 points): the ±2σ
//! bands of the noise alone cover the truth at 70 %, those of noise and misfit at 94 %.

use ltvid_estimator::{LtvEstimate, Side};
use ltvid_signals::dft::{RealDft, forward};
use num_complex::Complex64;

use crate::error::{AnalysisError, Result};
use crate::poles::output_polynomial;

/// Fewest samples in one window.
pub const MIN_WINDOW_SAMPLES: usize = 16;

/// The relative misfit `delta(t, f)` of an estimate on windows of the record.
#[derive(Debug, Clone, PartialEq)]
pub struct MisfitMap {
    /// Window centres, s.
    pub times_s: Vec<f64>,
    /// The frequencies asked for, Hz.
    pub frequencies_hz: Vec<f64>,
    /// `delta` per window (rows) and frequency (columns): the RMS of `|Z^ - Z| / |Z|`.
    pub relative: Vec<Vec<f64>>,
}

impl MisfitMap {
    /// `delta` at time `t` (the nearest window) and frequency index `frequency_index`.
    ///
    /// # Panics
    /// If `frequency_index` is out of range.
    pub fn relative_at(&self, t: f64, frequency_index: usize) -> f64 {
        let window = self
            .times_s
            .iter()
            .enumerate()
            .min_by(|a, b| (a.1 - t).abs().total_cmp(&(b.1 - t).abs()))
            .map_or(0, |(w, _)| w);
        self.relative[window][frequency_index]
    }
}

/// The sensor-noise variance a misfit map of `estimate` should take away: the smaller of
/// the estimate's own noise level (GTLS's `lambda`, or the floor when the noise check kept
/// least squares) and the white-noise floor read above the band, 0 when neither is known.
///
/// GTLS's `lambda` is the smallest generalised eigenvalue of the regressors against their
/// noise Gram, so a model's misfit raises it as well as the noise: on the PyBaMM cell at
/// 40 dB, order 2's `lambda` is 11 times the true noise variance (3.4 times in std), and
/// taking it all away left the ±2σ bands of noise and misfit holding 62 % of the truth.
/// The floor above the band holds no misfit. Where a filter on the sensor lowers the floor
/// below the noise on the band, the smaller reading takes away too little, and the misfit
/// bands are wide (conservative), not narrow.
pub fn misfit_noise_variance(estimate: &LtvEstimate) -> f64 {
    let d = &estimate.diagnostics;
    match (d.sensor_noise_variance, d.out_of_band_noise_variance) {
        (Some(level), Some(floor)) => level.min(floor),
        (Some(level), None) => level,
        (None, _) => 0.0,
    }
}

/// The misfit map of `estimate` (fitted on output `y`) at `frequencies_hz`, on windows of
/// `window_s`, with white sensor noise of variance `noise_variance` on `y` (0 when none is
/// known: the map then holds the noise as well).
pub fn misfit_map(
    estimate: &LtvEstimate,
    y: &[f64],
    noise_variance: f64,
    window_s: f64,
    frequencies_hz: &[f64],
) -> Result<MisfitMap> {
    let window = check_settings(estimate, y, noise_variance, window_s, frequencies_hz)?;
    let n = estimate.samples();
    let residual = band_limited(estimate, estimate.residual());
    let explained = band_limited(estimate, &estimate.apply_operator(Side::Output, y)?);
    let taper: Vec<f64> = (0..window)
        .map(|i| {
            (std::f64::consts::PI * (i as f64 + 0.5) / window as f64)
                .sin()
                .powi(2)
        })
        .collect();
    let windows = n / window;
    let raw: Vec<Vec<f64>> = (0..windows)
        .map(|w| -> Result<Vec<f64>> {
            let start = w * window;
            let segment = |x: &[f64]| {
                let part: Vec<f64> = x[start..start + window]
                    .iter()
                    .zip(&taper)
                    .map(|(v, h)| v * h)
                    .collect();
                forward(&part)
            };
            let noise = noise_per_bin(estimate, &taper, start, noise_variance)?;
            let bins = window_bins(
                estimate,
                &segment(&residual),
                &segment(&explained),
                window,
                noise,
            );
            Ok(frequencies_hz
                .iter()
                .map(|f| half_octave_ratio(&bins, 2.0 * std::f64::consts::PI * f))
                .collect())
        })
        .collect::<Result<_>>()?;
    // Each window with its neighbours.
    let relative = (0..windows)
        .map(|w| {
            let (lo, hi) = (w.saturating_sub(1), (w + 1).min(windows - 1));
            (0..frequencies_hz.len())
                .map(|f| ((lo..=hi).map(|q| raw[q][f]).sum::<f64>() / (hi - lo + 1) as f64).sqrt())
                .collect()
        })
        .collect();
    let ts = estimate.sample_time_s();
    Ok(MisfitMap {
        times_s: (0..windows)
            .map(|w| (w as f64 + 0.5) * window as f64 * ts)
            .collect(),
        frequencies_hz: frequencies_hz.to_vec(),
        relative,
    })
}

/// The window's length in samples, after the settings' checks.
fn check_settings(
    estimate: &LtvEstimate,
    y: &[f64],
    noise_variance: f64,
    window_s: f64,
    frequencies_hz: &[f64],
) -> Result<usize> {
    if frequencies_hz.is_empty() {
        return Err(AnalysisError::Empty("frequencies of the misfit map"));
    }
    crate::error::check_finite("misfit-map frequencies", frequencies_hz)?;
    if !(noise_variance >= 0.0 && noise_variance.is_finite()) {
        return Err(AnalysisError::InvalidSetting {
            what: "misfit map: noise variance",
            value: noise_variance,
        });
    }
    let n = estimate.samples();
    if y.len() != n {
        return Err(AnalysisError::LengthMismatch {
            what: "misfit map: y against the estimate's record",
            left: y.len(),
            right: n,
        });
    }
    let window = if window_s.is_finite() && window_s > 0.0 {
        (window_s / estimate.sample_time_s()).round() as usize
    } else {
        0
    };
    if window < MIN_WINDOW_SAMPLES || 2 * window > n {
        return Err(AnalysisError::InvalidSetting {
            what: "misfit map: window (needs 16 samples and two windows in the record), s",
            value: window_s,
        });
    }
    Ok(window)
}

/// `(w_k, |E_w(k)|^2 - noise(k), |A{y}_w(k)|^2)` for the window's bins on the band.
fn window_bins(
    estimate: &LtvEstimate,
    residual: &[Complex64],
    explained: &[Complex64],
    window: usize,
    noise: impl Fn(Complex64) -> f64,
) -> Vec<(f64, f64, f64)> {
    let jw = estimate.band_jw();
    let band = [jw[0].im, jw[jw.len() - 1].im];
    let ts = estimate.sample_time_s();
    (1..residual.len())
        .filter_map(|k| {
            let omega = 2.0 * std::f64::consts::PI * k as f64 / (window as f64 * ts);
            (omega >= band[0] && omega <= band[1]).then(|| {
                let s = Complex64::new(0.0, omega);
                (
                    omega,
                    residual[k].norm_sqr() - noise(s),
                    explained[k].norm_sqr(),
                )
            })
        })
        .collect()
}

/// `max(0, sum excess) / sum power` over the bins within half an octave of `omega`, or the
/// nearest bin when none lies there (the band's lowest frequencies on a short window).
fn half_octave_ratio(bins: &[(f64, f64, f64)], omega: f64) -> f64 {
    let distance = |b: &(f64, f64, f64)| (b.0 / omega).ln().abs();
    let nearest = bins.iter().map(distance).fold(f64::INFINITY, f64::min);
    let reach = nearest.max(0.5 * std::f64::consts::LN_2);
    let (excess, power) = bins
        .iter()
        .filter(|b| distance(b) <= reach)
        .fold((0.0, 0.0), |(a, p), b| (a + b.1, p + b.2));
    if power > 0.0 {
        (excess / power).max(0.0)
    } else {
        0.0
    }
}

/// The real signal whose DFT is `spectrum` on the estimate's band bins and 0 elsewhere.
fn band_limited(estimate: &LtvEstimate, spectrum: &[Complex64]) -> Vec<f64> {
    RealDft::cached(estimate.samples())
        .inverse_on_bins(&estimate.diagnostics.bins, spectrum.iter().copied())
}

/// `lambda sum_t h(t)^2 |A(t, s)|^2` over the window starting at sample `start`, with `A`
/// from the estimate at 8 times of the window.
fn noise_per_bin<'a>(
    estimate: &'a LtvEstimate,
    taper: &'a [f64],
    start: usize,
    noise_variance: f64,
) -> Result<impl Fn(Complex64) -> f64 + 'a> {
    let ts = estimate.sample_time_s();
    let nodes: Vec<(f64, Vec<f64>)> = (0..8)
        .map(|q| {
            let i = (q * taper.len() + taper.len() / 2) / 8;
            let a = output_polynomial(estimate, (start + i) as f64 * ts)?;
            Ok((taper[i].powi(2), a))
        })
        .collect::<Result<_>>()?;
    let weight: f64 = nodes.iter().map(|n| n.0).sum();
    let power_sum: f64 = taper.iter().map(|h| h * h).sum();
    Ok(move |s: Complex64| {
        let mean: f64 = nodes
            .iter()
            .map(|(h2, a)| h2 * ltvid_estimator::polynomial_at(a, s).norm_sqr())
            .sum::<f64>()
            / weight;
        noise_variance * power_sum * mean
    })
}
