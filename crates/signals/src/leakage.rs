//! How much of a record's slow part a separation left in the small signal, and how much of
//! that reaches the band, against the noise floor.
//!
//! A separation (the paper's line plus `K` (co)sines, [`crate::detrend()`], or the smooth
//! slow part, [`crate::smooth_trend`]) that does not follow the slow trajectory leaves a
//! slow remainder `e(t)` in the small signal `x~`. The remainder is not periodic in the
//! record, so its DFT leaks into every bin, the band's included, where the estimator reads
//! it as the system's response:
//!
//! ```text
//! E_k ~ N (e(T) - e(0)) / (2 pi j k) + ...      (the jump across the periodic extension)
//! ```
//!
//! The remainder is estimated as the smooth slow part of the small signal itself below
//! `0.8 f_min` (where the excitation has no power: [`crate::smooth_trend`], its smoothness
//! by the evidence, so a remainder of noise alone shrinks to nearly zero). Its leakage is
//! the RMS of `E_k` over the band's bins, compared with what white noise of the floor's
//! variance `sigma^2` gives there, `sqrt(N sigma^2)` per bin:
//!
//! ```text
//! ratio = sqrt( mean_{k in band} |E_k|^2 / (N sigma^2) ).
//! ```
//!
//! Above 1 the remainder the estimator sees in the band exceeds the noise the fit is
//! weighted by. A smooth remainder's leakage is itself smooth in frequency, which an
//! estimator's transient terms can absorb (the LTV estimator's do), so the ratio says how
//! much rests on them, not by itself that the estimate is biased. The smooth separator
//! leaves nothing that a smooth function below its own cut-off can take, so this reading is
//! near zero after it by construction; a trajectory with content in the band is beyond any
//! separation by frequency (and beyond this reading).

use crate::dft::{RealDft, band_bins};
use crate::error::{Result, SignalsError, check_finite, check_positive};
use crate::smooth::smooth_trend;

/// The share of the band's lower edge below which the remainder is read.
pub const REMAINDER_CUTOFF_SHARE: f64 = 0.8;

/// The slow remainder of a small signal and its leakage into the band.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlowLeakage {
    /// RMS of the remainder over the record, in the signal's units.
    pub remainder_rms: f64,
    /// The remainder's RMS per band bin, `sqrt(mean |E_k|^2)` (unnormalised DFT).
    pub band_bin_rms: f64,
    /// White noise of the floor's variance per band bin, `sqrt(N sigma^2)`.
    pub noise_bin_rms: f64,
}

impl SlowLeakage {
    /// The leakage against the noise floor (above 1: not separated).
    pub fn ratio(&self) -> f64 {
        self.band_bin_rms / self.noise_bin_rms
    }
}

/// The slow remainder of the small signal `small` (sampled at `ts` s) below
/// [`REMAINDER_CUTOFF_SHARE`] of the band's lower edge, and its leakage into `band_hz`
/// against white noise of variance `noise_variance` per sample (module docs). Errors: a
/// non-finite signal, a band the record does not hold, a non-positive noise variance, and
/// the smooth separator's own (a record too short, too many functions).
///
/// ```
/// use ltvid_signals::slow_leakage;
/// // A slow ramp left in a small signal of noise std 0.01 on a 600 s record at 10 Hz.
/// let (n, ts) = (6000, 0.1);
/// let mut state = 11u64;
/// let mut noise = || {
///     state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
///     0.01 * 12f64.sqrt() * ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5)
/// };
/// let left: Vec<f64> = (0..n).map(|k| 0.5 * k as f64 / n as f64 + noise()).collect();
/// let clean: Vec<f64> = (0..n).map(|_| noise()).collect();
/// let band = [0.05, 1.0];
/// assert!(slow_leakage(&left, ts, band, 1e-4)?.ratio() > 1.0);
/// assert!(slow_leakage(&clean, ts, band, 1e-4)?.ratio() < 1.0);
/// # Ok::<(), ltvid_signals::SignalsError>(())
/// ```
pub fn slow_leakage(
    small: &[f64],
    ts: f64,
    band_hz: [f64; 2],
    noise_variance: f64,
) -> Result<SlowLeakage> {
    if small.is_empty() {
        return Err(SignalsError::Empty {
            what: "small signal",
        });
    }
    check_finite("small signal", small)?;
    check_positive("noise variance", noise_variance)?;
    let n = small.len();
    let bins = band_bins(n, ts, band_hz)?;
    let remainder = smooth_trend(small, ts, REMAINDER_CUTOFF_SHARE * band_hz[0])?.trend;
    let spectrum = RealDft::cached(n).forward(&remainder);
    let count = bins.len().max(1) as f64;
    let band_power: f64 = bins.map(|k| spectrum[k].norm_sqr()).sum::<f64>() / count;
    let remainder_rms = (remainder.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    Ok(SlowLeakage {
        remainder_rms,
        band_bin_rms: band_power.sqrt(),
        noise_bin_rms: (n as f64 * noise_variance).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Uniform noise of std `std` from a fixed LCG.
    fn noise(n: usize, std: f64, seed: u64) -> Vec<f64> {
        let mut state = seed;
        (0..n)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                std * 12f64.sqrt() * ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5)
            })
            .collect()
    }

    #[test]
    fn a_jump_across_the_record_leaks_as_its_closed_form() {
        // A remainder e(t) = a t / T: its DFT at bin k is -a N / (2 pi j k) (up to
        // O(1/N)), so the band's mean |E_k|^2 is (a N / 2 pi)^2 mean 1/k^2.
        let (n, ts, a) = (8000, 0.05, 0.02);
        let band = [0.1, 2.0];
        let mut x = noise(n, 1e-3, 3);
        for (k, v) in x.iter_mut().enumerate() {
            *v += a * k as f64 / n as f64;
        }
        let leakage = slow_leakage(&x, ts, band, 1e-6).unwrap();
        let bins = band_bins(n, ts, band).unwrap();
        let count = bins.len() as f64;
        let mean_inverse_square = bins.map(|k| 1.0 / (k as f64).powi(2)).sum::<f64>() / count;
        let expected = a * n as f64 / (2.0 * std::f64::consts::PI) * mean_inverse_square.sqrt();
        let relative = leakage.band_bin_rms / expected - 1.0;
        assert!(
            relative.abs() < 0.05,
            "{} vs {expected}",
            leakage.band_bin_rms
        );
        // The ramp's RMS about nothing: a / sqrt(3).
        assert!((leakage.remainder_rms / (a / 3f64.sqrt()) - 1.0).abs() < 0.05);
    }

    #[test]
    fn noise_alone_reads_below_the_floor() {
        let (n, ts) = (8000, 0.05);
        for seed in 1..=5 {
            let x = noise(n, 1e-3, seed);
            let ratio = slow_leakage(&x, ts, [0.1, 2.0], 1e-6).unwrap().ratio();
            assert!(ratio < 0.3, "seed {seed}: {ratio}");
        }
    }

    #[test]
    fn bad_input_is_refused_by_name() {
        let x = noise(1000, 1.0, 1);
        let err = slow_leakage(&x, 0.1, [0.1, 1.0], 0.0).unwrap_err();
        assert!(err.to_string().contains("noise variance"), "{err}");
        let mut y = x.clone();
        y[5] = f64::NAN;
        let err = slow_leakage(&y, 0.1, [0.1, 1.0], 1.0).unwrap_err();
        assert!(err.to_string().contains("small signal"), "{err}");
    }
}
