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
    white_noise_floor_of_spectrum(&spectrum, None, x.len(), ts, band_hz)
}

/// Bins of second differences over which the output's response to the input is taken as
/// one complex gain ([`highest_white_noise_floor_given_input`]).
pub const INPUT_WINDOW: usize = 16;

/// `|dY_k - g_w dU_k|^2 W / (W - 1)` over consecutive windows `w` of [`INPUT_WINDOW`]
/// second differences, `g_w` the least-squares gain of the window: the output's power that
/// the input does not explain, the one complex parameter's degree of freedom restored (a
/// short last window joins the one before).
fn less_the_input(dy: &[Complex64], du: &[Complex64]) -> Vec<f64> {
    let count = (dy.len() / INPUT_WINDOW).max(1);
    let mut out = Vec::with_capacity(dy.len());
    for w in 0..count {
        let start = w * INPUT_WINDOW;
        let end = if w + 1 == count {
            dy.len()
        } else {
            start + INPUT_WINDOW
        };
        let (y, u) = (&dy[start..end], &du[start..end]);
        let energy: f64 = u.iter().map(|v| v.norm_sqr()).sum();
        let gain = if energy > 0.0 {
            u.iter()
                .zip(y)
                .map(|(a, b)| a.conj() * b)
                .sum::<Complex64>()
                / energy
        } else {
            Complex64::new(0.0, 0.0)
        };
        let dof = y.len() as f64 / (y.len() as f64 - 1.0).max(1.0);
        out.extend(
            y.iter()
                .zip(u)
                .map(|(b, a)| (b - gain * a).norm_sqr() * dof),
        );
    }
    out
}

/// [`white_noise_floor`] from the signal's half spectrum (`RealDft::forward` of its `n`
/// samples), for reading several bands of one signal with one FFT.
fn white_noise_floor_of_spectrum(
    spectrum: &[Complex64],
    input: Option<&[Complex64]>,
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
    let second = |x: &[Complex64], k: usize| x[k] - 2.0 * x[k + 1] + x[k + 2];
    let mut power: Vec<f64> = match input {
        None => (lo..lo + differences)
            .map(|k| second(spectrum, k).norm_sqr())
            .collect(),
        Some(u) => less_the_input(
            &(lo..lo + differences)
                .map(|k| second(spectrum, k))
                .collect::<Vec<_>>(),
            &(lo..lo + differences)
                .map(|k| second(u, k))
                .collect::<Vec<_>>(),
        ),
    };
    let middle = power.len() / 2;
    let (_, median, _) = power.select_nth_unstable_by(middle, f64::total_cmp);
    Ok(NoiseFloor {
        variance: *median / (6.0 * n as f64 * std::f64::consts::LN_2),
        differences,
    })
}

/// The white-noise floor of `x` over `window_hz` read where it is highest, and how much it
/// falls across the window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HighestFloor {
    /// The variance per sample, read over the run of sub-windows within a factor 3 of the
    /// highest sub-window floor (the whole window for white noise).
    pub variance: f64,
    /// The highest sub-window floor over the lowest: near 1 for white noise, large where a
    /// filter removed the noise in part of the window.
    pub spread: f64,
}

/// The white-noise floor of `x` (sampled at `ts` s) over `window_hz`, read where the noise
/// still passes: the window is cut into up to `max_windows` log-spaced sub-windows of at
/// least `4 MIN_NOISE_BINS` bins, each read by [`white_noise_floor`] from one FFT, and the
/// floor read again over the run of sub-windows within a factor 3 of the highest (the
/// maximum alone is biased upwards). A low-pass filter in the window (an anti-aliasing
/// filter) cannot hide the noise below its corner. Errors: those of [`white_noise_floor`]
/// (the first sub-window's when none has enough bins).
pub fn highest_white_noise_floor(
    x: &[f64],
    ts: f64,
    window_hz: [f64; 2],
    max_windows: usize,
) -> Result<HighestFloor> {
    highest_floor(x, None, ts, (window_hz, max_windows))
}

/// [`highest_white_noise_floor`] of the output `x` less its response to the input `u`
/// (open loop): in each run of [`INPUT_WINDOW`] second differences the output's are
/// regressed on the input's (a gain smooth over the run), and the median is read from what
/// is left. A drive cycle or a PRBS has power above the band, so the output's floor there
/// is its response, not noise; an input without power there leaves the reading as it was
/// (within the one degree of freedom per run). In a closed loop the input carries the
/// output's noise, which this would remove: not for closed loops. Errors: those of
/// [`highest_white_noise_floor`], and signals of unequal length.
pub fn highest_white_noise_floor_given_input(
    x: &[f64],
    u: &[f64],
    ts: f64,
    window_hz: [f64; 2],
    max_windows: usize,
) -> Result<HighestFloor> {
    if u.len() != x.len() {
        return Err(SignalsError::LengthMismatch {
            what: "output and input",
            left: x.len(),
            right: u.len(),
        });
    }
    highest_floor(x, Some(u), ts, (window_hz, max_windows))
}

fn highest_floor(
    x: &[f64],
    u: Option<&[f64]>,
    ts: f64,
    (window_hz, max_windows): ([f64; 2], usize),
) -> Result<HighestFloor> {
    if x.is_empty() {
        return Err(SignalsError::Empty { what: "signal" });
    }
    check_finite("signal", x)?;
    if let Some(u) = u {
        check_finite("input", u)?;
    }
    let n = x.len();
    let bins = (window_hz[1] - window_hz[0]) * n as f64 * ts;
    let count = ((bins / (4 * MIN_NOISE_BINS) as f64) as usize).clamp(1, max_windows.max(1));
    let ratio = (window_hz[1] / window_hz[0]).powf(1.0 / count as f64);
    let edges = |i: usize| window_hz[0] * ratio.powi(i as i32);
    let spectrum = RealDft::cached(n).forward(x);
    let input = u.map(|u| RealDft::cached(n).forward(u));
    let read = |lo: usize, hi: usize| {
        white_noise_floor_of_spectrum(&spectrum, input.as_deref(), n, ts, [edges(lo), edges(hi)])
    };
    let mut floors: Vec<(usize, f64)> = Vec::with_capacity(count);
    let mut first_error = None;
    for i in 0..count {
        match read(i, i + 1) {
            Ok(floor) => floors.push((i, floor.variance)),
            Err(e) => {
                first_error.get_or_insert(e);
            }
        }
    }
    let Some(&(top, largest)) = floors.iter().max_by(|a, b| a.1.total_cmp(&b.1)) else {
        return Err(first_error.expect("at least one sub-window"));
    };
    let smallest = floors.iter().map(|f| f.1).fold(f64::INFINITY, f64::min);
    let near = |i: usize| floors.iter().any(|f| f.0 == i && f.1 * 3.0 >= largest);
    let (mut lo, mut hi) = (top, top);
    while lo > 0 && near(lo - 1) {
        lo -= 1;
    }
    while hi + 1 < count && near(hi + 1) {
        hi += 1;
    }
    Ok(HighestFloor {
        variance: read(lo, hi + 1).map_or(largest, |floor| floor.variance),
        spread: largest / smallest,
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

    #[test]
    fn the_highest_floor_sees_the_noise_a_low_pass_filter_leaves() {
        // White noise of std 1e-2 at 100 Hz, low-passed at 6 Hz by zeroing its DFT above:
        // on [5, 40] Hz the whole window's median reads the emptied part, the highest
        // sub-window the noise below 6 Hz.
        let (n, ts, sigma) = (40_000, 0.01, 1e-2);
        let plan = RealDft::cached(n);
        let mut spectrum = plan.forward(&gaussian(n, 11));
        for (k, v) in spectrum.iter_mut().enumerate() {
            if k as f64 / (n as f64 * ts) > 6.0 {
                *v = Complex64::new(0.0, 0.0);
            }
        }
        let x: Vec<f64> = plan.inverse(&spectrum).iter().map(|v| sigma * v).collect();
        let whole = white_noise_floor(&x, ts, [5.0, 40.0]).unwrap();
        assert!(
            whole.variance.sqrt() < 1e-3 * sigma,
            "{}",
            whole.variance.sqrt()
        );
        let highest = highest_white_noise_floor(&x, ts, [5.0, 40.0], 24).unwrap();
        let ratio = highest.variance.sqrt() / sigma;
        assert!((ratio - 1.0).abs() < 0.1, "std ratio {ratio}");
        assert!(highest.spread > 1e6, "spread {}", highest.spread);
        // Unfiltered, every sub-window agrees and the whole window is read.
        let white: Vec<f64> = gaussian(n, 11).iter().map(|v| sigma * v).collect();
        let highest = highest_white_noise_floor(&white, ts, [5.0, 40.0], 24).unwrap();
        let whole = white_noise_floor(&white, ts, [5.0, 40.0]).unwrap();
        assert_eq!(highest.variance, whole.variance);
        assert!(highest.spread < 3.0, "spread {}", highest.spread);
    }

    /// A random-step input (power everywhere, as a drive cycle's) through a first-order
    /// lag with a feed-through, plus white noise of std 1e-3: the plain floor reads the
    /// response (many times the noise); less the input's response it reads the noise within
    /// 10 %. With an input that has no power there, the two readings agree within 10 %.
    #[test]
    fn the_response_to_an_input_above_the_band_is_not_read_as_noise() {
        let (n, ts, sigma) = (40_000, 0.01, 1e-3);
        let steps = gaussian(n / 20, 5);
        let u: Vec<f64> = (0..n).map(|i| steps[i / 20]).collect();
        let noise = gaussian(n, 6);
        let mut state = 0.0;
        let y: Vec<f64> = (0..n)
            .map(|i| {
                state += 0.05 * (u[i] - state);
                0.02 * u[i] + 0.03 * state + sigma * noise[i]
            })
            .collect();
        let window = [10.0, 40.0];
        let plain = highest_white_noise_floor(&y, ts, window, 4)
            .unwrap()
            .variance
            .sqrt();
        let given = highest_white_noise_floor_given_input(&y, &u, ts, window, 4)
            .unwrap()
            .variance
            .sqrt();
        assert!(plain > 3.0 * sigma, "plain {plain}");
        assert!((given / sigma - 1.0).abs() < 0.1, "given the input {given}");
        // An input with no power in the window (a sine below it): the same reading.
        let slow: Vec<f64> = (0..n).map(|i| (0.5 * i as f64 * ts).sin()).collect();
        let only_noise: Vec<f64> = noise.iter().map(|v| sigma * v).collect();
        let plain = highest_white_noise_floor(&only_noise, ts, window, 4)
            .unwrap()
            .variance;
        let given = highest_white_noise_floor_given_input(&only_noise, &slow, ts, window, 4)
            .unwrap()
            .variance;
        assert!((given / plain - 1.0).abs() < 0.1, "{given} vs {plain}");
    }
}
