//! Narrowband tones between a periodic excitation's lines: output the input does not
//! explain, such as a battery's open-circuit-voltage ripple swept through in time.
//!
//! With an excitation of period `P` over a record of `T = k P`, the excitation's response
//! sits on the DFT bins at multiples of `k`, and its modulation by slowly varying
//! coefficients spreads from those bins into the gaps between them, smoothly in frequency.
//! A tone at a frequency of its own shows as a peak in one gap only. So each bin `j` of the
//! band at least [`TONE_LINE_GUARD_BINS`] from every line is compared with the bins at the
//! same place in the [`TONE_REFERENCE_GAPS`] gaps on either side:
//!
//! ```text
//! q_j = P_j / median_{0 < |m| <= G} P_{j + m k},     P_j = |DFT{w x}_j|^2,
//! ```
//!
//! `w` the periodic Hann window (whose leakage from a line on its bin stops one bin away).
//! A tone is a local maximum of `P` with `q_j >` [`TONE_POWER_RATIO`]; weaker peaks within
//! [`TONE_SIDELOBE_BINS`] of a stronger tone are its side lobes and are dropped. Its
//! frequency is read from the Hann window's exact three-bin interpolation,
//! `delta = 2 (|X_{j+1}| - |X_{j-1}|) / (|X_{j-1}| + 2 |X_j| + |X_{j+1}|)`, and its amplitude
//! from the peak, `A = 4 |X_j| / (N |sinc(delta) / (1 - delta^2)|)` (both exact for a lone
//! tone).
//!
//! The ratio's threshold is set against the records the method is meant for: on every
//! shipped simulation (pendulum, joint, battery stand-in, noiseless or noisy) the largest
//! `q` is 5-95, while the stand-in's OCV ripple of 50 uV reads 5e4 (`docs/benchmarks.md`).

use std::f64::consts::PI;

use crate::between_lines::whole_periods;
use crate::dft::{RealDft, check_band_edges};
use crate::error::{Result, SignalsError, check_finite, check_positive};

/// A bin's power over its reference above which it is a tone.
pub const TONE_POWER_RATIO: f64 = 1000.0;
/// The gaps on either side whose bins at the same place are a bin's reference.
pub const TONE_REFERENCE_GAPS: usize = 10;
/// The fewest bins from every line a tone's peak may lie (a line's Hann leakage stops one
/// bin away).
pub const TONE_LINE_GUARD_BINS: usize = 2;
/// Peaks this close (in bins) to a stronger tone are its side lobes.
pub const TONE_SIDELOBE_BINS: usize = 8;
/// The most tones returned, the strongest (the estimator's `MAX_TONES` is this bound).
pub const MAX_NARROWBAND_TONES: usize = 16;

/// A narrowband tone found between the lines.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NarrowbandTone {
    /// Its frequency in Hz.
    pub hz: f64,
    /// Its amplitude in the signal's units (from the Hann window's peak).
    pub amplitude: f64,
    /// Its peak bin's power over the reference of the same place in the neighbouring gaps.
    pub power_ratio: f64,
}

/// The tones of `x` between the lines of an excitation of period `period_s`, inside
/// `band_hz`, by frequency (module docs): at most the [`MAX_NARROWBAND_TONES`] strongest. Empty when the lines are too close for a bin to
/// lie [`TONE_LINE_GUARD_BINS`] from both neighbours.
///
/// Errors: non-finite samples, a sample time or period that is not positive, a bad band,
/// and a record that does not hold a whole number of periods.
///
/// # Example
/// ```
/// use ltvid_signals::narrowband_tones;
///
/// // Lines every 0.01 Hz (period 100 s, 800 s), a tone at 0.0437 Hz between them.
/// let (ts, n) = (0.1, 8000);
/// let t = |k: usize| k as f64 * ts;
/// let x: Vec<f64> = (0..n)
///     .map(|k| {
///         let lines: f64 = (1..=20).map(|m| (2.0 * std::f64::consts::PI * 0.01 * m as f64 * t(k) + m as f64).cos()).sum();
///         lines + 0.01 * (2.0 * std::f64::consts::PI * 0.0437 * t(k)).sin()
///     })
///     .collect();
/// let tones = narrowband_tones(&x, ts, 100.0, [0.01, 0.2])?;
/// assert_eq!(tones.len(), 1);
/// assert!((tones[0].hz - 0.0437).abs() < 1e-5, "{}", tones[0].hz);
/// assert!((tones[0].amplitude - 0.01).abs() < 1e-3, "{}", tones[0].amplitude);
/// # Ok::<(), ltvid_signals::SignalsError>(())
/// ```
pub fn narrowband_tones(
    x: &[f64],
    ts: f64,
    period_s: f64,
    band_hz: [f64; 2],
) -> Result<Vec<NarrowbandTone>> {
    check_finite("signal", x)?;
    check_positive("sample time", ts)?;
    check_positive("excitation period", period_s)?;
    check_band_edges(band_hz)?;
    if x.is_empty() {
        return Err(SignalsError::Empty { what: "signal" });
    }
    let every = whole_periods(x.len(), ts, period_s)?;
    if every < 2 * TONE_LINE_GUARD_BINS + 1 {
        return Ok(Vec::new());
    }
    let n = x.len();
    let record_s = n as f64 * ts;
    let dft = RealDft::cached(n);
    let windowed: Vec<f64> = x
        .iter()
        .enumerate()
        .map(|(i, v)| v * 0.5 * (1.0 - (2.0 * PI * i as f64 / n as f64).cos()))
        .collect();
    let spectrum = dft.forward(&windowed);
    let power: Vec<f64> = spectrum.iter().map(|v| v.norm_sqr()).collect();
    let lo = ((band_hz[0] * record_s).ceil() as usize).max(1);
    let hi = ((band_hz[1] * record_s).floor() as usize).min(dft.bins().saturating_sub(2));
    let is_candidate = |j: usize| {
        let offset = j % every;
        (lo..=hi).contains(&j) && offset.min(every - offset) >= TONE_LINE_GUARD_BINS
    };
    let mut peaks: Vec<(usize, f64)> = (lo..=hi)
        .filter(|j| is_candidate(*j))
        .filter(|j| power[*j] >= power[j - 1] && power[*j] >= power[j + 1])
        .filter_map(|j| {
            let ratio = power[j] / reference_power(&power, j, every, &is_candidate)?;
            (ratio > TONE_POWER_RATIO).then_some((j, ratio))
        })
        .collect();
    peaks.sort_by(|a, b| power[b.0].total_cmp(&power[a.0]));
    let mut kept: Vec<(usize, f64)> = Vec::new();
    for (j, ratio) in peaks {
        if kept.len() < MAX_NARROWBAND_TONES
            && kept.iter().all(|(k, _)| k.abs_diff(j) > TONE_SIDELOBE_BINS)
        {
            kept.push((j, ratio));
        }
    }
    let mut tones: Vec<NarrowbandTone> = kept
        .into_iter()
        .map(|(j, power_ratio)| {
            let [below, at, above] = [j - 1, j, j + 1].map(|i| spectrum[i].norm());
            let delta = 2.0 * (above - below) / (below + 2.0 * at + above);
            NarrowbandTone {
                hz: (j as f64 + delta) / record_s,
                amplitude: 4.0 * at / (n as f64 * hann_response(delta)),
                power_ratio,
            }
        })
        .collect();
    tones.sort_by(|a, b| a.hz.total_cmp(&b.hz));
    Ok(tones)
}

/// The median power at bin `j`'s place in the neighbouring gaps, `None` when none is a
/// candidate or all are zero.
fn reference_power(
    power: &[f64],
    j: usize,
    every: usize,
    is_candidate: &dyn Fn(usize) -> bool,
) -> Option<f64> {
    let mut reference: Vec<f64> = (1..=TONE_REFERENCE_GAPS)
        .flat_map(|m| [j.checked_sub(m * every), Some(j + m * every)])
        .flatten()
        .filter(|i| is_candidate(*i))
        .map(|i| power[i])
        .collect();
    if reference.is_empty() {
        return None;
    }
    reference.sort_by(f64::total_cmp);
    let middle = reference.len() / 2;
    let median = if reference.len().is_multiple_of(2) {
        0.5 * (reference[middle - 1] + reference[middle])
    } else {
        reference[middle]
    };
    (median > 0.0).then_some(median)
}

/// The periodic Hann window's amplitude response `|sinc(d) / (1 - d^2)|` at `d` bins off
/// a tone (1 at `d = 0`, 1/2 at `d = 1`).
fn hann_response(d: f64) -> f64 {
    if d.abs() < 1e-12 {
        return 1.0;
    }
    if (d.abs() - 1.0).abs() < 1e-12 {
        return 0.5;
    }
    ((PI * d).sin() / (PI * d) / (1.0 - d * d)).abs()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Lines every 8 bins (800 s of 100-s periods at 0.05 s), each amplitude-modulated by a
    /// slow cosine (sidebands spreading into the gaps, as a time-varying system's), and
    /// optional tones.
    fn record(tones: &[(f64, f64)]) -> (Vec<f64>, f64) {
        let (ts, n) = (0.05, 16_000);
        let x = (0..n)
            .map(|i| {
                let t = i as f64 * ts;
                let modulation = 1.0 + 0.3 * (2.0 * PI * t / 1300.0).cos();
                let lines: f64 = (1..=60)
                    .map(|m| (2.0 * PI * 0.01 * m as f64 * t + 0.7 * (m * m) as f64).cos())
                    .sum();
                let tone: f64 = tones
                    .iter()
                    .map(|(hz, a)| a * (2.0 * PI * hz * t + 0.3).sin())
                    .sum();
                modulation * lines + tone
            })
            .collect();
        (x, ts)
    }

    #[test]
    fn a_modulated_multisine_alone_has_no_tone() {
        let (x, ts) = record(&[]);
        assert!(
            narrowband_tones(&x, ts, 100.0, [0.01, 0.6])
                .unwrap()
                .is_empty()
        );
    }

    /// Two tones in different gaps are both found, at their frequencies
    /// and amplitudes (each a fraction of one line's amplitude, 1).
    #[test]
    fn tones_between_the_lines_are_found_with_their_frequency_and_amplitude() {
        let truth = [(0.1337, 0.3), (0.3051, 0.2)];
        let (x, ts) = record(&truth);
        let tones = narrowband_tones(&x, ts, 100.0, [0.01, 0.6]).unwrap();
        assert_eq!(tones.len(), 2, "{tones:?}");
        for (tone, (hz, amplitude)) in tones.iter().zip(truth) {
            assert!((tone.hz - hz).abs() < 1e-4, "{tone:?}");
            assert!((tone.amplitude / amplitude - 1.0).abs() < 0.05, "{tone:?}");
            assert!(tone.power_ratio > TONE_POWER_RATIO, "{tone:?}");
        }
    }

    /// A strong tone's side lobes are not tones of their own; outside the band nothing is
    /// looked for.
    #[test]
    fn a_strong_tones_side_lobes_are_one_tone_and_the_band_bounds_the_search() {
        let (x, ts) = record(&[(0.2237, 3.0)]);
        let tones = narrowband_tones(&x, ts, 100.0, [0.01, 0.6]).unwrap();
        assert_eq!(tones.len(), 1, "{tones:?}");
        assert!(
            narrowband_tones(&x, ts, 100.0, [0.3, 0.6])
                .unwrap()
                .is_empty()
        );
    }

    /// Forty tones, each in the middle of every fourth gap (so that the same place in most
    /// neighbouring gaps holds none): the sixteen strongest are kept.
    #[test]
    fn at_most_the_strongest_tones_are_kept() {
        let many: Vec<(f64, f64)> = (0..40)
            .map(|m| ((12 + 32 * m) as f64 / 800.0, 0.2 + 0.01 * m as f64))
            .collect();
        let (x, ts) = record(&many);
        let tones = narrowband_tones(&x, ts, 100.0, [0.01, 1.7]).unwrap();
        assert_eq!(tones.len(), MAX_NARROWBAND_TONES, "{tones:?}");
        assert!(
            tones.iter().all(|t| t.amplitude > 0.2 + 0.01 * 23.5),
            "{tones:?}"
        );
    }

    #[test]
    fn a_record_of_no_whole_periods_and_a_bad_sample_are_refused() {
        let (mut x, ts) = record(&[]);
        assert!(matches!(
            narrowband_tones(&x, ts, 70.0, [0.01, 0.6]),
            Err(SignalsError::PeriodNotDividingRecord { .. })
        ));
        x[10] = f64::NAN;
        assert!(narrowband_tones(&x, ts, 100.0, [0.01, 0.6]).is_err());
    }

    /// Lines closer than two guard bins on either side leave no bin to look at.
    #[test]
    fn lines_too_close_leave_nothing_to_look_at() {
        let (ts, n) = (0.1, 4000);
        let x: Vec<f64> = (0..n).map(|i| (0.05 * i as f64).sin()).collect();
        assert!(
            narrowband_tones(&x, ts, 100.0, [0.01, 1.0])
                .unwrap()
                .is_empty()
        );
    }
}
