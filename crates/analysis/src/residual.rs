//! Model-validation tests on the estimation residual, in the frequency domain (the
//! residual tests of system identification, as Ljung's `resid`).
//!
//! The residual is the equation error `E_k` on the band bins, whitened by the estimate's
//! noise model: `z_k = E_k / sigma_k` with `sigma_k^2` the per-bin variance of
//! [`ltvid_estimator::Diagnostics::noise_variance`]. For a model that holds, `z_k` is close
//! to independent unit complex Gaussians, uncorrelated with the input.
//!
//! - **Cross-correlation with past inputs.** With the input whitened alike,
//!   `a_k = U_k / sigma_k`,
//!
//!   ```text
//!   rho(tau) = sum_k z_k conj(a_k) exp(j w_k tau Ts) / (|a| rms(z)),   tau = 1..M samples,
//!   ```
//!
//!   the normalised cross-correlation of the residual with the input `tau` samples earlier.
//!   Under the null hypothesis each `rho(tau)` is a unit complex Gaussian, `|rho|^2 ~
//!   Exp(1)`, so `max_tau |rho(tau)| > sqrt(ln(M / alpha))` has probability `alpha` at most
//!   (a union bound over the `M` lags). A delay between the logged input and output, a held
//!   input read as band-limited, or missing dynamics (a sensor filter or resonance) leave a
//!   residual that is a filtered copy of the input: `|rho|` of 7 to 20 where a model that
//!   holds gives 0.3 to 1.3 (`docs/method.md`, "Residual tests").
//! - **Outliers.** The whitened residual in time, `z(t)` (inverse DFT of `z_k` on the band),
//!   has a peak factor `max |z(t)| / rms(z)` of about `sqrt(2 ln N)` for Gaussian noise; a
//!   spike in the output leaves a band-limited pulse far above it. The first and last
//!   [`EDGE_FRACTION`] of the record are left out: the band-limited residual wraps around
//!   there, where the transient terms model the record's discontinuity approximately.
//!
//! Past inputs only: in closed loop the residual feeds back into later inputs, so
//! correlation with future inputs is expected there.

use num_complex::Complex64;

use ltvid_estimator::LtvEstimate;
use ltvid_signals::RealDft;

use crate::error::{AnalysisError, Result, check_record_signal};

/// The test level `alpha` of the cross-correlation test.
pub const RESIDUAL_TEST_LEVEL: f64 = 0.01;

/// The most lags tested (samples).
pub const MAX_LAGS: usize = 200;

/// A peak factor of the whitened residual above this is an outlier (Gaussian noise of
/// 10^6 samples peaks at 5.3; the noiseless pendulum's linearisation error at 8.7).
pub const OUTLIER_PEAK_FACTOR: f64 = 20.0;

/// The fraction of the record left out at each end by the outlier test.
pub const EDGE_FRACTION: f64 = 0.02;

/// What [`residual_tests`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct ResidualTests {
    /// `max |rho(tau)|` over the lags tested.
    pub input_correlation: f64,
    /// The lag (samples) of that maximum.
    pub input_correlation_lag: usize,
    /// Lags tested, `1..=lags`.
    pub lags: usize,
    /// `sqrt(ln(lags / alpha))`: the bound the maximum stays under with probability
    /// `1 - alpha` when the model holds.
    pub input_correlation_bound: f64,
    /// `max |z(t)| / rms(z)` of the whitened residual in time.
    pub peak_factor: f64,
    /// The time (s from the record's start) of that peak.
    pub peak_time_s: f64,
    /// `|rho(tau)|` for `tau = 1..=lags` samples (for a figure with the bound).
    pub correlation: Vec<f64>,
    /// `(t, max |z| / rms z)` over blocks of the record's interior, at most
    /// [`ENVELOPE_POINTS`] of them (for a figure with the outlier bound).
    pub envelope: Vec<(f64, f64)>,
}

/// The most points of [`ResidualTests::envelope`].
pub const ENVELOPE_POINTS: usize = 2000;

impl ResidualTests {
    /// True when the residual correlates with past inputs beyond the bound.
    pub fn correlates_with_input(&self) -> bool {
        self.input_correlation > self.input_correlation_bound
    }

    /// True when the residual holds an outlier.
    pub fn has_outlier(&self) -> bool {
        self.peak_factor > OUTLIER_PEAK_FACTOR
    }
}

/// The residual tests of `estimate` on its estimation record, whose input (as given to
/// the estimator) is `u`.
pub fn residual_tests(estimate: &LtvEstimate, u: &[f64]) -> Result<ResidualTests> {
    check_record_signal(
        "input",
        "input and estimation record",
        u,
        estimate.samples(),
    )?;
    tests_of(
        estimate,
        (estimate.residual(), &estimate.diagnostics.noise_variance),
        u,
    )
}

/// The residual tests of `estimate` on another record `(u, y)` of the same length (a
/// validation record): the residual `E_k = A{y} - B{u} + T` with the coefficients frozen
/// and the transient and smooth terms `T` fitted by least squares
/// ([`crate::fit_boundary_weighted`], weighted as the estimator weighs the bins), whitened
/// by the estimation record's noise model.
///
/// A reading, not yet a calibrated test: the refitted terms are not regularised as the
/// estimator's smooth term is, so on the estimation record itself this reads 0.33 where
/// [`residual_tests`] reads 0.33 (the pendulum), but 5.1 where it reads 2.3 (the battery
/// stand-in, seven varying coefficients).
pub fn residual_tests_on(estimate: &LtvEstimate, u: &[f64], y: &[f64]) -> Result<ResidualTests> {
    let n = estimate.samples();
    check_record_signal("input", "input and estimation record", u, n)?;
    check_record_signal("output", "output and estimation record", y, n)?;
    let variance = &estimate.diagnostics.noise_variance;
    let weights: Vec<f64> = variance.iter().map(|v| precision(*v)).collect();
    let (error, boundary) =
        crate::simulate::equation_error_and_boundary(estimate, u, y, Some(&weights))?;
    let residual: Vec<Complex64> = error.iter().zip(&boundary).map(|(e, t)| e + t).collect();
    tests_of(estimate, (&residual, variance), u)
}

/// `1 / v` for a usable variance `v`, else 0 (a bin without a noise level carries no
/// weight).
fn precision(v: f64) -> f64 {
    if v > 0.0 && v.is_finite() {
        1.0 / v
    } else {
        0.0
    }
}

/// `|rho(lag)|` for lags `1..=lags`: the normalised correlation of the scaled residual
/// `z` with the scaled input `a` shifted by `lag` samples, from their band spectra.
fn lag_correlations(
    bins: &[usize],
    (z, a): (&[Complex64], &[Complex64]),
    n: usize,
    lags: usize,
    normaliser: f64,
) -> Vec<f64> {
    (1..=lags)
        .map(|lag| {
            let rho: Complex64 = bins
                .iter()
                .zip(z)
                .zip(a)
                .map(|((k, z), a)| {
                    let phase = 2.0 * std::f64::consts::PI * (*k * lag % n) as f64 / n as f64;
                    z * a.conj() * Complex64::from_polar(1.0, phase)
                })
                .sum();
            rho.norm() / normaliser
        })
        .collect()
}

/// The peak of `|interior|` per block of [`ENVELOPE_POINTS`] blocks, over `rms`, at each
/// block's start time (`edge` samples of `ts` s before the interior).
fn envelope(interior: &[f64], edge: usize, ts: f64, rms: f64) -> Vec<(f64, f64)> {
    let block = interior.len().div_ceil(ENVELOPE_POINTS).max(1);
    interior
        .chunks(block)
        .enumerate()
        .map(|(b, chunk)| {
            let top = chunk.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            (
                (edge + b * block) as f64 * ts,
                if rms > 0.0 { top / rms } else { 0.0 },
            )
        })
        .collect()
}

/// The tests of the band residual `residual`, of per-bin variance `variance`, of a record
/// whose input is `u`.
fn tests_of(
    estimate: &LtvEstimate,
    (residual, variance): (&[Complex64], &[f64]),
    u: &[f64],
) -> Result<ResidualTests> {
    let n = estimate.samples();
    let bins = &estimate.diagnostics.bins;
    let plan = RealDft::cached(n);
    let input = plan.forward(u);
    let scale = |v: f64| precision(v).sqrt();
    let z: Vec<Complex64> = residual
        .iter()
        .zip(variance)
        .map(|(e, v)| e * scale(*v))
        .collect();
    let a: Vec<Complex64> = bins
        .iter()
        .zip(variance)
        .map(|(k, v)| input[*k] * scale(*v))
        .collect();
    let a_norm = a.iter().map(|x| x.norm_sqr()).sum::<f64>().sqrt();
    let z_rms = (z.iter().map(|x| x.norm_sqr()).sum::<f64>() / z.len().max(1) as f64).sqrt();
    if !(a_norm > 0.0 && z_rms > 0.0) {
        return Err(AnalysisError::NoPowerInBand);
    }
    let lags = MAX_LAGS.min(n / 4).max(1);
    let correlation = lag_correlations(bins, (&z, &a), n, lags, a_norm * z_rms);
    let (best_lag, best) =
        correlation.iter().enumerate().fold(
            (1, 0.0),
            |(l, m), (i, r)| if *r > m { (i + 1, *r) } else { (l, m) },
        );
    // The interior only: the band-limited residual wraps around the record's ends, where
    // the transient terms model the discontinuity approximately (an exact large-signal
    // record peaks at 44 times its RMS in its last sample).
    let in_time = plan.inverse_on_bins(bins, z.iter().copied());
    let edge = (n as f64 * EDGE_FRACTION) as usize;
    let interior = &in_time[edge..n - edge];
    let rms = (interior.iter().map(|v| v * v).sum::<f64>() / interior.len() as f64).sqrt();
    let (peak_index, peak) = interior
        .iter()
        .enumerate()
        .fold(
            (0, 0.0f64),
            |(i, m), (j, v)| if v.abs() > m { (j, v.abs()) } else { (i, m) },
        );
    let peak_index = peak_index + edge;
    let ts = estimate.sample_time_s();
    let envelope = envelope(interior, edge, ts, rms);
    Ok(ResidualTests {
        input_correlation: best,
        input_correlation_lag: best_lag,
        lags,
        input_correlation_bound: (lags as f64 / RESIDUAL_TEST_LEVEL).ln().sqrt(),
        peak_factor: if rms > 0.0 { peak / rms } else { 0.0 },
        peak_time_s: peak_index as f64 * ts,
        correlation,
        envelope,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A residual that is the input `delay` samples later (`delay > 0`: the residual
    /// follows past inputs, as a skewed logger gives) or earlier (`delay < 0`: future
    /// inputs, which closed-loop feedback gives and the test must not count), on 400 bins
    /// of a 4000-sample record with pseudo-random phases.
    fn delayed(delay: i64) -> (Vec<usize>, Vec<Complex64>, Vec<Complex64>) {
        let n = 4000;
        let bins: Vec<usize> = (20..420).collect();
        let a: Vec<Complex64> = bins
            .iter()
            .map(|k| Complex64::from_polar(1.0, (*k as f64 * 2.399).sin() * 3.0))
            .collect();
        // x(t - d) has the spectrum X_k exp(-j 2 pi k d / N).
        let z = bins
            .iter()
            .zip(&a)
            .map(|(k, a)| {
                let phase = -2.0 * std::f64::consts::PI * (*k as i64 * delay) as f64 / n as f64;
                a * Complex64::from_polar(1.0, phase)
            })
            .collect();
        (bins, a, z)
    }

    #[test]
    fn the_correlation_peaks_at_a_past_inputs_lag_and_ignores_future_inputs() {
        let n = 4000;
        let norm = |a: &[Complex64]| a.iter().map(|v| v.norm_sqr()).sum::<f64>().sqrt();
        let (bins, a, z) = delayed(7);
        let rho = lag_correlations(&bins, (&z, &a), n, 50, norm(&a) * norm(&z));
        let (lag, peak) = rho
            .iter()
            .enumerate()
            .max_by(|x, y| x.1.total_cmp(y.1))
            .map(|(i, v)| (i + 1, *v))
            .unwrap();
        // The residual is the input 7 samples earlier: the whole correlation, at lag 7.
        assert_eq!(lag, 7);
        assert!((peak - 1.0).abs() < 1e-12, "{peak}");
        // The input 7 samples later (a future input): nowhere near the peak at any past lag
        // (what is left is the leakage of 400 contiguous bins, |sin(400 x)/(400 sin x)|
        // at x = pi (lag + 7) / 4000: 0.23 at lag 1, less beyond).
        let (bins, a, z) = delayed(-7);
        let rho = lag_correlations(&bins, (&z, &a), n, 50, norm(&a) * norm(&z));
        let largest = rho.iter().copied().fold(0.0, f64::max);
        assert!(largest < 0.3, "{largest}");
    }
}
