//! DFT helpers: thin wrappers over [`realfft`] with a documented normalisation.
//!
//! # Normalisation
//! The forward transform is unnormalised,
//!
//! ```text
//! X(k) = sum_{n=0}^{N-1} x[n] exp(-j 2 pi k n / N),   k = 0..=N/2,
//! ```
//!
//! and the inverse carries the `1/N`, so that `inverse(forward(x)) == x`. Bin `k` sits at
//! `f_k = k / (N Ts)` Hz, i.e. the angular frequency `w_k = 2 pi k / T` with `T = N Ts`.
//!
//! A band `[f_min, f_max]` selects all bins with `f_min <= f_k <= f_max` (edges included up
//! to a relative rounding tolerance of `1e-9` of the bin spacing).

use std::ops::Range;
use std::sync::{Arc, Mutex};

use num_complex::Complex64;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};

use crate::error::{Result, SignalsError};

mod band;
mod buffers;
mod cache;

pub use band::{BandDft, BandWorkspace, SMOOTH_FACTOR};
pub use buffers::DftBuffers;
use cache::Recent;

/// A planned real DFT of one length, forward and inverse. Cheap to share between threads.
#[derive(Clone)]
pub struct RealDft {
    len: usize,
    forward: Arc<dyn RealToComplex<f64>>,
    inverse: Arc<dyn ComplexToReal<f64>>,
}

impl std::fmt::Debug for RealDft {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RealDft").field("len", &self.len).finish()
    }
}

impl RealDft {
    /// Plan the transforms of length `len` (any length; fastest for products of small primes).
    ///
    /// # Panics
    /// If `len == 0` (a programmer error: there is nothing to transform).
    pub fn new(len: usize) -> Self {
        assert!(len > 0, "RealDft::new: length must be positive");
        let mut planner = RealFftPlanner::<f64>::new();
        Self {
            len,
            forward: planner.plan_fft_forward(len),
            inverse: planner.plan_fft_inverse(len),
        }
    }

    /// A plan of length `len` from a process-wide cache (planning a length costs about a
    /// millisecond for 40 000 points; the cache makes repeated fits of one length free of it).
    /// The cache keeps the plans of the 32 lengths most recently used.
    ///
    /// # Panics
    /// If `len == 0`.
    pub fn cached(len: usize) -> Self {
        static CACHE: Mutex<Recent<usize, RealDft>> = Mutex::new(Recent::new(cache::CAPACITY));
        let mut cache = CACHE
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        cache.get_or_insert_with(len, || RealDft::new(len))
    }

    /// The transform length `N`.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Always false: a plan has a positive length.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Number of non-negative-frequency bins, `N/2 + 1`.
    pub fn bins(&self) -> usize {
        self.len / 2 + 1
    }

    /// Unnormalised forward DFT of `x` (bins `0..=N/2`).
    ///
    /// # Panics
    /// If `x.len() != N`.
    pub fn forward(&self, x: &[f64]) -> Vec<Complex64> {
        let mut spectrum = vec![Complex64::new(0.0, 0.0); self.bins()];
        self.forward_into(x, &mut spectrum);
        spectrum
    }

    /// Forward DFT into a caller-provided buffer of `N/2 + 1` bins.
    ///
    /// # Panics
    /// If the lengths do not match the plan.
    pub fn forward_into(&self, x: &[f64], spectrum: &mut [Complex64]) {
        assert_eq!(x.len(), self.len, "RealDft::forward: input length");
        assert_eq!(
            spectrum.len(),
            self.bins(),
            "RealDft::forward: output length"
        );
        let mut input = x.to_vec();
        self.forward
            .process(&mut input, spectrum)
            .expect("buffer lengths were checked above");
    }

    /// Inverse DFT (with the `1/N`) of a half spectrum of `N/2 + 1` bins.
    ///
    /// The imaginary parts of bin 0 (and of bin `N/2` for even `N`) are ignored, as they
    /// must be zero for a real signal.
    ///
    /// # Panics
    /// If `spectrum.len() != N/2 + 1`.
    pub fn inverse(&self, spectrum: &[Complex64]) -> Vec<f64> {
        assert_eq!(
            spectrum.len(),
            self.bins(),
            "RealDft::inverse: input length"
        );
        let mut buffer = spectrum.to_vec();
        buffer[0].im = 0.0;
        if self.len.is_multiple_of(2) {
            buffer[self.len / 2].im = 0.0;
        }
        let mut out = vec![0.0; self.len];
        self.inverse
            .process(&mut buffer, &mut out)
            .expect("buffer lengths were checked above");
        let scale = 1.0 / self.len as f64;
        out.iter_mut().for_each(|v| *v *= scale);
        out
    }

    /// The real signal whose DFT is `values[j]` at bin `bins[j]` and zero at every other
    /// bin: the inverse DFT of the sparse half spectrum (a band-limited signal from its
    /// band's bins).
    ///
    /// # Panics
    /// If a bin is at or beyond [`Self::bins`] (pairs beyond the shorter of `bins` and
    /// `values` are ignored).
    pub fn inverse_on_bins(
        &self,
        bins: &[usize],
        values: impl IntoIterator<Item = Complex64>,
    ) -> Vec<f64> {
        let mut half = vec![Complex64::new(0.0, 0.0); self.bins()];
        for (k, v) in bins.iter().zip(values) {
            half[*k] = v;
        }
        self.inverse(&half)
    }
}

/// Unnormalised forward DFT of `x` (plans a transform for this one call).
///
/// # Panics
/// If `x` is empty.
pub fn forward(x: &[f64]) -> Vec<Complex64> {
    RealDft::new(x.len()).forward(x)
}

/// Frequency in Hz of bin `k` of an `n`-sample record at sample time `ts` seconds.
pub fn bin_frequency_hz(k: usize, n: usize, ts: f64) -> f64 {
    k as f64 / (n as f64 * ts)
}

/// Validate a band's edges before any record is known: finite, `0 < f_min < f_max`.
pub fn check_band_edges(band_hz: [f64; 2]) -> Result<()> {
    let [f_min, f_max] = band_hz;
    let invalid = |reason: &str| SignalsError::InvalidBand {
        f_min,
        f_max,
        reason: reason.into(),
    };
    if !(f_min.is_finite() && f_max.is_finite()) {
        return Err(invalid("edges must be finite"));
    }
    if f_min <= 0.0 {
        return Err(invalid("the lower edge must be above 0 Hz"));
    }
    if f_min >= f_max {
        return Err(invalid("the lower edge must be below the upper edge"));
    }
    Ok(())
}

/// Validate a band against the Nyquist frequency `1 / (2 ts)`: `0 < f_min < f_max < Nyquist`.
pub fn check_band(band_hz: [f64; 2], ts: f64) -> Result<()> {
    check_band_edges(band_hz)?;
    let [f_min, f_max] = band_hz;
    let invalid = |reason: String| SignalsError::InvalidBand {
        f_min,
        f_max,
        reason,
    };
    let nyquist = 0.5 / ts;
    if f_max > nyquist * (1.0 + 1e-12) {
        return Err(invalid(format!("exceeds Nyquist {nyquist} Hz")));
    }
    if f_max >= nyquist * (1.0 - 1e-12) {
        return Err(invalid(format!(
            "reaches Nyquist {nyquist} Hz: the upper edge must lie below it (the Nyquist bin carries no phase)"
        )));
    }
    Ok(())
}

/// The DFT bins of an `n`-sample record at sample time `ts` that fall in `band_hz`.
///
/// Errors when the band is invalid (see [`check_band`]) or holds no bin.
pub fn band_bins(n: usize, ts: f64, band_hz: [f64; 2]) -> Result<Range<usize>> {
    crate::error::check_positive("sample time", ts)?;
    check_band(band_hz, ts)?;
    let spacing = 1.0 / (n as f64 * ts);
    let lo = (band_hz[0] / spacing - 1e-9).ceil().max(0.0) as usize;
    let hi = ((band_hz[1] / spacing + 1e-9).floor() as usize).min(n / 2);
    if lo > hi {
        return Err(SignalsError::NoLineInBand {
            grid: "DFT bin",
            f_min: band_hz[0],
            f_max: band_hz[1],
            spacing_hz: spacing,
        });
    }
    Ok(lo..hi + 1)
}

/// Excited and non-excited bins of a band, for a record holding whole periods of a
/// periodic multisine.
#[derive(Debug, Clone, PartialEq)]
pub struct BinClasses {
    /// All bins in the band, in increasing order.
    pub band: Range<usize>,
    /// Bins that carry a multisine line (the harmonic times the number of periods).
    pub excited: Vec<usize>,
    /// Bins of the band that carry no line.
    pub non_excited: Vec<usize>,
}

/// Classify the bins of `band_hz` for an `n`-sample record at `ts` that holds a periodic
/// multisine of period `period_s` with lines on the given harmonics of `1/period_s`.
///
/// The record must hold a whole number of periods (to a relative `1e-9`), else the lines
/// do not fall on bins and an error says so.
pub fn classify_bins(
    n: usize,
    ts: f64,
    band_hz: [f64; 2],
    period_s: f64,
    harmonics: &[usize],
) -> Result<BinClasses> {
    crate::error::check_positive("multisine period", period_s)?;
    let band = band_bins(n, ts, band_hz)?;
    let periods = n as f64 * ts / period_s;
    let whole = periods.round();
    if whole < 1.0 || (periods - whole).abs() > 1e-9 * periods {
        return Err(SignalsError::InvalidBand {
            f_min: band_hz[0],
            f_max: band_hz[1],
            reason: format!(
                "the record ({} s) is not a whole number of multisine periods ({period_s} s)",
                n as f64 * ts
            ),
        });
    }
    let p = whole as usize;
    let mut excited: Vec<usize> = harmonics
        .iter()
        .map(|h| h * p)
        .filter(|k| band.contains(k))
        .collect();
    excited.sort_unstable();
    excited.dedup();
    let non_excited = band
        .clone()
        .filter(|k| excited.binary_search(k).is_err())
        .collect();
    Ok(BinClasses {
        band,
        excited,
        non_excited,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Naive O(N^2) DFT, the oracle for the wrapped FFT.
    fn naive_dft(x: &[f64]) -> Vec<Complex64> {
        let n = x.len();
        (0..=n / 2)
            .map(|k| {
                x.iter()
                    .enumerate()
                    .map(|(i, &v)| {
                        let angle = -2.0 * std::f64::consts::PI * (k * i) as f64 / n as f64;
                        Complex64::from_polar(v, angle)
                    })
                    .sum()
            })
            .collect()
    }

    #[test]
    fn forward_matches_naive_dft_and_inverse_roundtrips() {
        for n in [1usize, 2, 7, 16, 45] {
            let x: Vec<f64> = (0..n).map(|i| ((i * 7 + 3) % 11) as f64 - 5.0).collect();
            let plan = RealDft::new(n);
            let fast = plan.forward(&x);
            let slow = naive_dft(&x);
            for (a, b) in fast.iter().zip(&slow) {
                assert!((a - b).norm() < 1e-10 * n as f64, "n = {n}");
            }
            let back = plan.inverse(&fast);
            for (a, b) in back.iter().zip(&x) {
                assert!((a - b).abs() < 1e-12, "n = {n}");
            }
        }
    }

    #[test]
    fn inverse_on_bins_is_the_sum_of_its_cosines() {
        // Bin k with value c in a real signal of N samples: (2/N) |c| cos(2 pi k i/N + arg c),
        // and (1/N) Re c at bin 0.
        let n = 24;
        let bins = [0usize, 3, 5];
        let values = [
            Complex64::new(6.0, 0.0),
            Complex64::new(1.0, -2.0),
            Complex64::new(-0.5, 0.25),
        ];
        let x = RealDft::new(n).inverse_on_bins(&bins, values);
        for (i, xi) in x.iter().enumerate() {
            let oracle: f64 = bins
                .iter()
                .zip(&values)
                .map(|(k, c)| {
                    let weight = if *k == 0 { 1.0 } else { 2.0 };
                    let angle = 2.0 * std::f64::consts::PI * (k * i) as f64 / n as f64;
                    weight * c.norm() * (angle + c.arg()).cos() / n as f64
                })
                .sum();
            assert!((xi - oracle).abs() < 1e-14, "sample {i}: {xi} vs {oracle}");
        }
    }

    #[test]
    fn band_bins_select_edges_and_reject_bad_bands() {
        // 400 s at 100 Hz: spacing 0.0025 Hz, so [0.01, 4] Hz is bins 4..=1600.
        let bins = band_bins(40_000, 0.01, [0.01, 4.0]).unwrap();
        assert_eq!(bins, 4..1601);
        assert!((bin_frequency_hz(1600, 40_000, 0.01) - 4.0).abs() < 1e-12);
        let err = band_bins(40_000, 0.01, [0.01, 60.0]).unwrap_err();
        assert!(err.to_string().contains("exceeds Nyquist 50 Hz"), "{err}");
        assert!(band_bins(100, 0.01, [2.0, 1.0]).is_err());
        assert!(band_bins(100, 0.01, [0.0, 1.0]).is_err());
        assert!(matches!(
            band_bins(100, 0.01, [1.01, 1.02]),
            Err(SignalsError::NoLineInBand { .. })
        ));
    }

    #[test]
    fn classify_bins_finds_lines_of_repeated_periods() {
        // 4 periods of 100 s at 100 Hz, lines on harmonics 1, 3, 5 of 0.01 Hz.
        let classes = classify_bins(40_000, 0.01, [0.01, 0.05], 100.0, &[1, 3, 5]).unwrap();
        assert_eq!(classes.excited, vec![4, 12, 20]);
        assert_eq!(classes.band, 4..21);
        assert_eq!(classes.non_excited.len(), 17 - 3);
        assert!(classify_bins(40_050, 0.01, [0.01, 0.05], 100.0, &[1]).is_err());
    }
}
