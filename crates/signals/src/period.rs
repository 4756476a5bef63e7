//! The period an excitation repeats with, read from the record, against the period it was
//! designed with.
//!
//! A periodic multisine of period `P` sampled every `Ts` repeats after `L0 = P / Ts`
//! samples. When the logger's clock runs at another rate than the generator's, or samples
//! were dropped and the time column rebuilt as uniform, the record repeats after `L != L0`
//! samples: the record is then the experiment in a time scaled by `L0 / L`, which fits a
//! model with every derivative's coefficient scaled (`a_n` by `(L0 / L)^n`) as exactly as
//! the true one fits the true record. No residual test can see this; the period can.
//!
//! The signal `x` (the reference, or the input of an open loop) has its least-squares line
//! removed and is band-limited to the excitation band (DFT bins outside it set to zero),
//! giving `x_b`. Its normalised autocorrelation
//!
//! ```text
//! rho(L) = sum_t x_b(t) x_b(t + L) / sqrt(sum_t x_b(t)^2 * sum_t x_b(t + L)^2),
//! ```
//!
//! the sums over the overlap `t = 0 .. m - L - 1`, is 1 at `L = L0` for a periodic `x_b`
//! and peaks at the repetition lag otherwise. The peak is searched within
//! `L0 (1 +- PERIOD_SEARCH_FRACTION)` and refined by a parabola through its neighbours. The
//! slow part of `x` left after the line removal leaks into the band's lowest bins, is not
//! periodic and lowers the peak's height, not its place. At most `MAX_PERIODS_READ`
//! periods are read from the record's start, so the cost stays `O(P / Ts)` on long records.
//! The correlation is computed with one zero-padded real FFT (Wiener-Khinchin).

use crate::dft::{RealDft, band_bins};
use crate::error::{Result, SignalsError, check_finite, check_positive};

/// The lags searched: within this fraction of the declared period (a clock 5 % off, or one
/// sample in 20 dropped).
pub const PERIOD_SEARCH_FRACTION: f64 = 0.05;

/// The most periods read from the start of the record.
pub const MAX_PERIODS_READ: f64 = 8.0;

/// A measured repetition lag differs from the declared one when it is off by more than this
/// fraction of the period (100 ppm) and by more than one sample.
pub const PERIOD_TOLERANCE: f64 = 1e-4;

/// What [`read_period`] found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeriodReading {
    /// The declared period in samples, `P / Ts`.
    pub declared_samples: f64,
    /// The lag (samples, refined between samples) at which the band-limited signal repeats
    /// best within the searched range.
    pub measured_samples: f64,
    /// `rho` at that lag: near 1 for a periodic signal, low when nothing repeats.
    pub correlation: f64,
    /// `rho` at the declared period (rounded to a sample).
    pub correlation_at_declared: f64,
    /// Samples read from the start of the record.
    pub samples_read: usize,
}

impl PeriodReading {
    /// The record's time scale against the generator's, `declared / measured`: 1.01 when
    /// one sample in 100 is missing.
    pub fn rate_ratio(&self) -> f64 {
        self.declared_samples / self.measured_samples
    }

    /// True when the measured lag is off the declared one by more than
    /// [`PERIOD_TOLERANCE`] of the period and more than one sample.
    pub fn differs(&self) -> bool {
        let off = (self.measured_samples - self.declared_samples).abs();
        off > 1.0 && off > PERIOD_TOLERANCE * self.declared_samples
    }
}

/// Read the repetition lag of `x` (sampled every `ts` s) near the declared `period_s`,
/// band-limited to `band_hz` (see the module doc). Errors: a non-finite `x`, a period or
/// sample time that is not positive, a record shorter than two periods (plus the search
/// range), an invalid band or one without bins, and a signal without power in the band.
///
/// ```
/// use ltvid_signals::{MultisineSpec, read_period};
///
/// // A 10 s multisine over 6 periods at 100 Hz, then the same with one sample in 100
/// // dropped: the second repeats after 990 samples, not 1000.
/// let ms = MultisineSpec::new(10.0, [0.1, 20.0], 1.0).design()?;
/// let x = ms.sample(100.0, 6000);
/// let reading = read_period(&x, 0.01, 10.0, [0.1, 20.0])?;
/// assert!(!reading.differs() && reading.correlation > 0.99);
/// let dropped: Vec<f64> = x.iter().enumerate().filter(|(i, _)| i % 100 != 50).map(|(_, v)| *v).collect();
/// let reading = read_period(&dropped, 0.01, 10.0, [0.1, 20.0])?;
/// assert!(reading.differs() && (reading.measured_samples - 990.0).abs() < 1.0);
/// # Ok::<(), ltvid_signals::SignalsError>(())
/// ```
pub fn read_period(x: &[f64], ts: f64, period_s: f64, band_hz: [f64; 2]) -> Result<PeriodReading> {
    check_finite("signal", x)?;
    check_positive("sample time", ts)?;
    check_positive("period", period_s)?;
    let declared = period_s / ts;
    let lag_max = (declared * (1.0 + PERIOD_SEARCH_FRACTION)).floor() as usize;
    let lag_min = ((declared * (1.0 - PERIOD_SEARCH_FRACTION)).ceil() as usize).max(1);
    let needed = lag_max + declared.ceil() as usize;
    if x.len() < needed {
        return Err(SignalsError::TooShortForPeriod {
            samples: x.len(),
            needed,
            period_s,
        });
    }
    let read = x
        .len()
        .min(lag_max + (MAX_PERIODS_READ * declared).ceil() as usize);
    let band_limited = band_limit(&without_line(&x[..read]), ts, band_hz)?;
    let correlation = normalised_autocorrelation(&band_limited, lag_max + 1);
    let (peak, rho) = (lag_min..=lag_max).map(|lag| (lag, correlation[lag])).fold(
        (lag_min, f64::NEG_INFINITY),
        |best, c| {
            if c.1 > best.1 { c } else { best }
        },
    );
    if !rho.is_finite() {
        return Err(SignalsError::NoPowerInBand {
            f_min: band_hz[0],
            f_max: band_hz[1],
        });
    }
    let measured = if peak > lag_min && peak < lag_max {
        let (left, right) = (correlation[peak - 1], correlation[peak + 1]);
        let curvature = left - 2.0 * rho + right;
        if curvature < 0.0 {
            peak as f64 + 0.5 * (left - right) / curvature
        } else {
            peak as f64
        }
    } else {
        peak as f64
    };
    let at_declared = correlation[(declared.round() as usize).min(lag_max)];
    Ok(PeriodReading {
        declared_samples: declared,
        measured_samples: measured,
        correlation: rho,
        correlation_at_declared: at_declared,
        samples_read: read,
    })
}

/// `x` minus its least-squares line in the sample index.
fn without_line(x: &[f64]) -> Vec<f64> {
    let n = x.len() as f64;
    let t_mean = (n - 1.0) / 2.0;
    let x_mean = x.iter().sum::<f64>() / n;
    let (mut sxt, mut stt) = (0.0, 0.0);
    for (i, v) in x.iter().enumerate() {
        let dt = i as f64 - t_mean;
        sxt += dt * (v - x_mean);
        stt += dt * dt;
    }
    let slope = if stt > 0.0 { sxt / stt } else { 0.0 };
    x.iter()
        .enumerate()
        .map(|(i, v)| v - x_mean - slope * (i as f64 - t_mean))
        .collect()
}

/// `x` with its DFT bins outside `band_hz` set to zero.
fn band_limit(x: &[f64], ts: f64, band_hz: [f64; 2]) -> Result<Vec<f64>> {
    let bins = band_bins(x.len(), ts, band_hz)?;
    let plan = RealDft::new(x.len());
    let mut spectrum = plan.forward(x);
    for (k, value) in spectrum.iter_mut().enumerate() {
        if !bins.contains(&k) {
            *value = num_complex::Complex64::new(0.0, 0.0);
        }
    }
    Ok(plan.inverse(&spectrum))
}

/// `rho(L)` for `L = 0..lags` (NaN where an overlap has no power).
fn normalised_autocorrelation(x: &[f64], lags: usize) -> Vec<f64> {
    let m = x.len();
    let plan = RealDft::new(2 * m);
    let mut padded = x.to_vec();
    padded.resize(2 * m, 0.0);
    let power: Vec<_> = plan
        .forward(&padded)
        .iter()
        .map(|v| num_complex::Complex64::new(v.norm_sqr(), 0.0))
        .collect();
    let sums = plan.inverse(&power);
    // energy[i] = sum of x^2 over 0..i.
    let mut energy = Vec::with_capacity(m + 1);
    energy.push(0.0);
    for v in x {
        energy.push(energy.last().copied().unwrap_or(0.0) + v * v);
    }
    (0..lags.min(m))
        .map(|lag| {
            let head = energy[m - lag];
            let tail = energy[m] - energy[lag];
            let norm = (head * tail).sqrt();
            if norm > 0.0 {
                sums[lag] / norm
            } else {
                f64::NAN
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::MultisineSpec;

    /// A slow ramp plus a 20 s multisine at 50 Hz; `drop_every` samples one is dropped.
    fn record(drop_every: Option<usize>, periods: usize) -> Vec<f64> {
        let ms = MultisineSpec::new(20.0, [0.05, 5.0], 0.1).design().unwrap();
        let n = periods * 1000;
        let x: Vec<f64> = ms
            .sample(50.0, n)
            .iter()
            .enumerate()
            .map(|(i, v)| v + 2.0 * i as f64 / n as f64 + (0.002 * i as f64).sin())
            .collect();
        match drop_every {
            None => x,
            Some(every) => x
                .iter()
                .enumerate()
                .filter(|(i, _)| i % every != every / 2)
                .map(|(_, v)| *v)
                .collect(),
        }
    }

    #[test]
    fn a_periodic_record_repeats_at_its_period_and_a_thinned_one_early() {
        let clean = read_period(&record(None, 10), 0.02, 20.0, [0.05, 5.0]).unwrap();
        assert!(!clean.differs(), "{clean:?}");
        assert!((clean.measured_samples - 1000.0).abs() < 0.05, "{clean:?}");
        assert!(clean.correlation > 0.9, "{clean:?}");
        for (every, expected) in [(100, 990.0), (1000, 999.0), (40, 975.0)] {
            let reading = read_period(&record(Some(every), 10), 0.02, 20.0, [0.05, 5.0]).unwrap();
            assert!(reading.differs(), "1 in {every}: {reading:?}");
            assert!(
                (reading.measured_samples - expected).abs() < 0.5,
                "1 in {every}: {reading:?}"
            );
            assert!(
                (reading.rate_ratio() - 1000.0 / expected).abs() < 1e-3,
                "{reading:?}"
            );
        }
    }

    /// The parabola through the peak's neighbours reads a period between samples: a
    /// 20 s multisine sampled so that it repeats every `1000 + f` samples is read within
    /// 0.1 sample of it for fractions on either side (the whole-sample peak alone is off
    /// by up to 0.5, and a parabola of the wrong sign by twice the fraction).
    #[test]
    fn the_refinement_reads_a_fractional_period_on_either_side_of_the_peak() {
        let ms = MultisineSpec::new(20.0, [0.05, 5.0], 0.1).design().unwrap();
        for fraction in [-0.35, -0.2, 0.2, 0.3, 0.45] {
            let samples_per_period = 1000.0 + fraction;
            let x = ms.sample(samples_per_period / 20.0, 10_000);
            let reading = read_period(&x, 0.02, 20.0, [0.05, 5.0]).unwrap();
            let error = reading.measured_samples - samples_per_period;
            assert!(error.abs() < 0.1, "{fraction}: {reading:?}");
        }
    }

    #[test]
    fn white_noise_does_not_repeat() {
        let mut state = 3u64;
        let x: Vec<f64> = (0..5000)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect();
        let reading = read_period(&x, 0.02, 20.0, [0.05, 5.0]).unwrap();
        assert!(reading.correlation < 0.2, "{reading:?}");
    }

    #[test]
    fn a_record_of_less_than_two_periods_is_refused_by_name() {
        let error = read_period(&record(None, 2)[..1900], 0.02, 20.0, [0.05, 5.0]).unwrap_err();
        assert!(
            matches!(error, SignalsError::TooShortForPeriod { needed: 2050, .. }),
            "{error}"
        );
    }
}
