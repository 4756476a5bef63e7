//! The slow part's remainder inside the band, read between the excitation's lines: a
//! scheduling signal that follows a setpoint whose harmonics reach into the band.
//!
//! A trend ([`crate::detrend()`] or [`crate::smooth_trend`]) takes nothing above a cut-off
//! below the band's lowest frequency `f_min`, so that it leaves the excitation whole. The
//! slow trajectory of a nonlinear loop is not band-limited there: a sine setpoint of period
//! 170 s through a pendulum has its second and third harmonics at 0.012 and 0.018 Hz,
//! inside a band from 0.01 Hz, and the trend misses them (12 mrad RMS on the shipped
//! pendulum). As a scheduling variable that error moves every coefficient read from an LPV
//! map by its slope times it.
//!
//! With an excitation of period `P` over a record of `T = k P`, the excitation's response
//! (and its modulation by slow coefficients, which stays near the lines) sits on the DFT
//! bins at multiples of `k`; the bins between them hold the slow part's remainder. So
//!
//! ```text
//! p(t) = trend(t) + IDFT[ R ](t),   R_j = X_j - Trend_j  for 0 < j <= f_s T, j not a multiple of k,
//!                                   R_j = 0              otherwise,
//! ```
//!
//! `X` and `Trend` the DFTs of the signal and the trend, `f_s` a cut-off inside the band.
//! The slow part's content at the line bins themselves is left out (it cannot be told from
//! the excitation's there), and so is everything above `f_s`. On the pendulum along sine
//! setpoints of 130 to 530 s, `f_s` from 3 to 8 `f_min` gives the same result within 0.02
//! percentage points of `a0` (`docs/benchmarks.md`).

use crate::dft::RealDft;
use crate::error::{Result, SignalsError, check_finite, check_positive};

/// `p(t)` of the module docs: `trend` plus the remainder `x - trend` on the DFT bins up to
/// `cutoff_hz` that are not multiples of the record's count of excitation periods
/// `period_s`.
///
/// Errors: unequal lengths, non-finite samples, a period or cut-off that is not positive,
/// and a record that does not hold a whole number of periods (within a thousandth of one).
///
/// # Example
/// ```
/// use ltvid_signals::slow_part_between_lines;
///
/// // A slow sine whose harmonic lies in the band (0.012 Hz), beside a line at 0.01 Hz:
/// // a trend that stops below the band missed the harmonic; read between the lines, it is
/// // back, and the line is not taken.
/// let (ts, n) = (0.1, 4000); // 400 s, four periods of 100 s
/// let t = |k: usize| k as f64 * ts;
/// let slow = |k: usize| 0.02 * (2.0 * std::f64::consts::PI * 0.012 * t(k)).sin();
/// let line = |k: usize| 0.01 * (2.0 * std::f64::consts::PI * 0.01 * t(k)).cos();
/// let x: Vec<f64> = (0..n).map(|k| slow(k) + line(k)).collect();
/// let trend = vec![0.0; n];
/// let p = slow_part_between_lines(&x, &trend, ts, (100.0, 0.05))?;
/// let error = (0..n).map(|k| (p[k] - slow(k)).powi(2)).sum::<f64>() / n as f64;
/// assert!(error.sqrt() < 0.005, "{}", error.sqrt()); // against 0.014 for the bare trend
/// # Ok::<(), ltvid_signals::SignalsError>(())
/// ```
pub fn slow_part_between_lines(
    x: &[f64],
    trend: &[f64],
    ts: f64,
    (period_s, cutoff_hz): (f64, f64),
) -> Result<Vec<f64>> {
    check_finite("signal", x)?;
    check_finite("trend", trend)?;
    check_positive("sample time", ts)?;
    check_positive("excitation period", period_s)?;
    check_positive("cut-off", cutoff_hz)?;
    if x.len() != trend.len() {
        return Err(SignalsError::LengthMismatch {
            what: "signal and trend",
            left: x.len(),
            right: trend.len(),
        });
    }
    if x.is_empty() {
        return Err(SignalsError::Empty { what: "signal" });
    }
    let record_s = x.len() as f64 * ts;
    let every = whole_periods(x.len(), ts, period_s)?;
    let dft = RealDft::cached(x.len());
    let remainder: Vec<f64> = x.iter().zip(trend).map(|(a, b)| a - b).collect();
    let spectrum = dft.forward(&remainder);
    let last = ((cutoff_hz * record_s).floor() as usize).min(dft.bins() - 1);
    let bins: Vec<usize> = (1..=last).filter(|j| j % every != 0).collect();
    let values = bins.iter().map(|j| spectrum[*j]);
    let between = dft.inverse_on_bins(&bins, values);
    Ok(trend.iter().zip(&between).map(|(a, b)| a + b).collect())
}

/// How many whole periods of `period_s` a record of `samples` at `ts` holds (within a
/// thousandth of one), else [`SignalsError::PeriodNotDividingRecord`].
pub(crate) fn whole_periods(samples: usize, ts: f64, period_s: f64) -> Result<usize> {
    let record_s = samples as f64 * ts;
    let periods = (record_s / period_s).round();
    if periods < 1.0 || (record_s / period_s - periods).abs() > 1e-3 {
        return Err(SignalsError::PeriodNotDividingRecord { record_s, period_s });
    }
    Ok(periods as usize)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// A trend that missed a slow harmonic between two excitation lines: the harmonic
    /// comes back to 2 % of its amplitude, neither line enters, and nothing above the
    /// cut-off does.
    #[test]
    fn a_harmonic_between_the_lines_is_recovered_and_the_lines_are_not() {
        let (ts, n) = (0.05, 16_000); // 800 s: 8 periods of 100 s
        let t = |k: usize| k as f64 * ts;
        // On a bin between lines (0.015 Hz = bin 12; lines every 8 bins): exact.
        let harmonic = |k: usize| 0.03 * (2.0 * PI * 0.015 * t(k) + 0.4).sin();
        let lines = |k: usize| {
            0.02 * (2.0 * PI * 0.01 * t(k)).cos() + 0.02 * (2.0 * PI * 0.02 * t(k) + 1.0).sin()
        };
        let above = |k: usize| 0.05 * (2.0 * PI * 0.3 * t(k)).sin();
        let x: Vec<f64> = (0..n).map(|k| harmonic(k) + lines(k) + above(k)).collect();
        let trend = vec![0.0; n];
        let p = slow_part_between_lines(&x, &trend, ts, (100.0, 0.05)).unwrap();
        let worst = (0..n)
            .map(|k| (p[k] - harmonic(k)).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-9, "{worst}");
        // Off the bin grid (0.0123 Hz), leakage spreads onto the line bins, which are
        // left out: most of it is still recovered.
        let slow = |k: usize| 0.03 * (2.0 * PI * 0.0123 * t(k)).sin();
        let x: Vec<f64> = (0..n).map(|k| slow(k) + lines(k)).collect();
        let p = slow_part_between_lines(&x, &trend, ts, (100.0, 0.05)).unwrap();
        let rms = |f: &dyn Fn(usize) -> f64| {
            ((0..n).map(|k| f(k).powi(2)).sum::<f64>() / n as f64).sqrt()
        };
        let left = rms(&|k| p[k] - slow(k));
        assert!(left < 0.2 * rms(&slow), "{left}");
    }

    /// The trend is kept as it is: a signal equal to its trend comes back unchanged.
    #[test]
    fn a_signal_that_is_its_trend_is_unchanged() {
        let (ts, n) = (0.1, 2000);
        let x: Vec<f64> = (0..n).map(|k| (k as f64 * 0.001).sin()).collect();
        let p = slow_part_between_lines(&x, &x, ts, (50.0, 0.1)).unwrap();
        let worst = x
            .iter()
            .zip(&p)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-12, "{worst}");
    }

    /// A record that holds no whole number of periods, unequal lengths and NaN are named.
    #[test]
    fn bad_input_is_named() {
        let x = vec![0.0; 1000];
        let err = slow_part_between_lines(&x, &x, 0.1, (33.0, 0.1)).unwrap_err();
        assert!(err.to_string().contains("whole number"), "{err}");
        let err = slow_part_between_lines(&x, &x[..10], 0.1, (50.0, 0.1)).unwrap_err();
        assert!(matches!(err, SignalsError::LengthMismatch { .. }), "{err}");
        let mut bad = x.clone();
        bad[3] = f64::NAN;
        let err = slow_part_between_lines(&bad, &x, 0.1, (50.0, 0.1)).unwrap_err();
        assert!(
            matches!(err, SignalsError::NonFinite { index: 3, .. }),
            "{err}"
        );
    }
}
