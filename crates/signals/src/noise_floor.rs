//! The level of white noise in a signal, read where the signal has no content of its own.
//!
//! For white noise of variance `sigma^2` per sample, the unnormalised DFT bins
//! `X_k` (`k = 1..N/2 - 1`) are independent with `E|X_k|^2 = N sigma^2`. A smooth spectrum
//! (the leakage of a record that is not periodic, a transient, the roll-off of a plant) is
//! nearly linear over three neighbouring bins, so the second difference along frequency
//!
//! ```text
//! d_k = X_k - 2 X_{k+1} + X_{k+2},     E|d_k|^2 = 6 N sigma^2   (white noise)
//! ```
//!
//! removes it and keeps the noise. `|d_k|^2 / (6 N sigma^2)` is exponential with median
//! `ln 2` for complex Gaussian bins, so
//!
//! ```text
//! sigma^2 ~ median_k |d_k|^2 / (6 N ln 2),
//! ```
//!
//! which also ignores a minority of bins that carry lines (harmonics, hum). This is the
//! first-order case of the local polynomial method's noise estimate (Pintelon, Schoukens,
//! "System Identification: A Frequency Domain Approach", 2nd ed., Wiley 2012, ch. 7).

use num_complex::Complex64;

use crate::dft::{RealDft, band_bins};
use crate::error::{Result, SignalsError, check_finite};

/// Fewest second differences the estimate is formed from.
pub const MIN_NOISE_BINS: usize = 32;

/// The white-noise level of a signal over a band.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseFloor {
    /// Estimated variance per sample, in the signal's units squared.
    pub variance: f64,
    /// Number of second differences the median was taken over.
    pub differences: usize,
}

/// The variance per sample of white noise in `x` (sampled at `ts` s), read on the DFT bins
/// of `band_hz` (see the module doc). Errors: an empty or non-finite `x`, an invalid band,
/// and fewer than [`MIN_NOISE_BINS`] second differences in the band.
///
/// ```
/// use ltvid_signals::white_noise_floor;
///
/// // A smooth, non-periodic signal plus white noise of std 0.01 (a fixed LCG for the noise).
/// let (n, ts) = (4000, 0.01);
/// let mut state = 7u64;
/// let mut uniform = || {
///     state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
///     (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
/// };
/// // Uniform noise of std 0.01: width 0.01 * sqrt(12).
/// let x: Vec<f64> = (0..n)
///     .map(|i| (0.3 * i as f64 * ts).sin() * 5.0 + 0.01 * 12f64.sqrt() * uniform())
///     .collect();
/// let floor = white_noise_floor(&x, ts, [10.0, 40.0])?;
/// assert!((floor.variance.sqrt() / 0.01 - 1.0).abs() < 0.1);
/// # Ok::<(), ltvid_signals::SignalsError>(())
/// ```
pub fn white_noise_floor(x: &[f64], ts: f64, band_hz: [f64; 2]) -> Result<NoiseFloor> {
    if x.is_empty() {
        return Err(SignalsError::Empty { what: "signal" });
    }
    check_finite("signal", x)?;
    let spectrum = RealDft::cached(x.len()).forward(x);
    white_noise_floor_of_spectrum(&spectrum, x.len(), ts, band_hz)
}

/// [`white_noise_floor`] from the signal's half spectrum (`RealDft::forward` of its `n`
/// samples), for reading several bands of one signal with one FFT.
pub fn white_noise_floor_of_spectrum(
    spectrum: &[Complex64],
    n: usize,
    ts: f64,
    band_hz: [f64; 2],
) -> Result<NoiseFloor> {
    // Bins 0 and N/2 are real: they do not carry the complex noise of the others.
    let band = band_bins(n, ts, band_hz)?;
    let (lo, hi) = (band.start.max(1), band.end.min(n.div_ceil(2)));
    let differences = (hi.saturating_sub(lo)).saturating_sub(2);
    if differences < MIN_NOISE_BINS {
        return Err(SignalsError::TooFewNoiseBins {
            f_min: band_hz[0],
            f_max: band_hz[1],
            differences,
            needed: MIN_NOISE_BINS,
        });
    }
    let mut power: Vec<f64> = (lo..lo + differences)
        .map(|k| (spectrum[k] - 2.0 * spectrum[k + 1] + spectrum[k + 2]).norm_sqr())
        .collect();
    let middle = power.len() / 2;
    let (_, median, _) = power.select_nth_unstable_by(middle, f64::total_cmp);
    Ok(NoiseFloor {
        variance: *median / (6.0 * n as f64 * std::f64::consts::LN_2),
        differences,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Gaussian noise by Box-Muller from a fixed LCG.
    fn gaussian(n: usize, seed: u64) -> Vec<f64> {
        let mut state = seed;
        let mut uniform = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        (0..n)
            .map(|_| {
                let (a, b) = (uniform(), uniform());
                (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
            })
            .collect()
    }

    #[test]
    fn reads_the_noise_under_leakage_that_the_raw_spectrum_shows() {
        // 40 000 samples at 100 Hz; a ramp-plus-chirp-like trend whose end does not meet its
        // start (leakage ~ 1/f everywhere) plus unit-scaled noise of std 1e-3.
        let (n, ts, sigma) = (40_000, 0.01, 1e-3);
        let noise = gaussian(n, 3);
        let x: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 * ts;
                0.5 + 0.01 * t + 0.3 * (0.05 * t * t / 400.0).sin() + sigma * noise[i]
            })
            .collect();
        let band = [10.0, 40.0];
        let floor = white_noise_floor(&x, ts, band).unwrap();
        let ratio = floor.variance.sqrt() / sigma;
        assert!((ratio - 1.0).abs() < 0.03, "std ratio {ratio}");
        // Without the second difference, the leakage would dominate: the raw median is
        // far above the noise (this is what the difference is for).
        let spectrum = RealDft::new(n).forward(&x);
        let mut raw: Vec<f64> = (1000..4000).map(|k| spectrum[k].norm_sqr()).collect();
        raw.sort_by(f64::total_cmp);
        let raw_std = (raw[raw.len() / 2] / (n as f64 * std::f64::consts::LN_2)).sqrt();
        assert!(raw_std > 3.0 * sigma, "raw {raw_std}");
        // Noise-free: the floor is the rounding level.
        let clean: Vec<f64> = (0..n).map(|i| 0.5 + 0.01 * i as f64 * ts).collect();
        let floor = white_noise_floor(&clean, ts, band).unwrap();
        assert!(floor.variance.sqrt() < 1e-9, "{floor:?}");
    }

    #[test]
    fn a_few_strong_lines_do_not_move_the_median() {
        let (n, ts, sigma) = (20_000, 0.01, 1e-2);
        let noise = gaussian(n, 5);
        let x: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 * ts;
                let lines: f64 = (0..20)
                    .map(|l| (2.0 * std::f64::consts::PI * (12.0 + l as f64) * t).cos())
                    .sum();
                lines + sigma * noise[i]
            })
            .collect();
        let floor = white_noise_floor(&x, ts, [10.0, 40.0]).unwrap();
        let ratio = floor.variance.sqrt() / sigma;
        assert!((ratio - 1.0).abs() < 0.05, "std ratio {ratio}");
    }

    #[test]
    fn refuses_bad_input_with_its_reason() {
        let x = vec![0.0; 1000];
        let err = white_noise_floor(&x, 0.01, [40.0, 41.0]).unwrap_err();
        assert!(err.to_string().contains("second differences"), "{err}");
        let err = white_noise_floor(&[], 0.01, [1.0, 2.0]).unwrap_err();
        assert!(err.to_string().contains("empty"), "{err}");
        let mut y = vec![0.0; 1000];
        y[3] = f64::NAN;
        let err = white_noise_floor(&y, 0.01, [1.0, 40.0]).unwrap_err();
        assert!(err.to_string().contains("index 3"), "{err}");
        assert!(white_noise_floor(&x, 0.01, [1.0, 60.0]).is_err());
    }
}
