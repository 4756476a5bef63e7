//! The smooth slow part against trajectories a line plus record harmonics cannot follow:
//! a sine whose period does not divide the record, smooth random paths, a ramp with
//! plateaus, a battery's discharge with open-circuit-voltage ripple; each with a multisine
//! on top (the small signal), against the true slow part.

use std::f64::consts::PI;

use ltvid_signals::{MultisineSpec, TrendTerms, detrend, smooth_trend};
use rand::{Rng, SeedableRng};

/// The cut-off: 0.8 of the band's lowest frequency (0.01 Hz), the pipeline's default.
const CUTOFF: f64 = 0.008;

/// 400 s at 20 Hz with a 100 s multisine of 150 lines in [0.01, 4] Hz, RMS `rms`.
fn with_excitation(slow: &dyn Fn(f64) -> f64, rms: f64, seed: u64) -> (Vec<f64>, Vec<f64>, f64) {
    let ts = 0.05;
    let n = 8000;
    let mut spec = MultisineSpec::new(100.0, [0.01, 4.0], rms);
    spec.lines = Some(150);
    spec.seed = seed;
    let excitation = spec.design().unwrap().sample(1.0 / ts, n);
    let truth: Vec<f64> = (0..n).map(|k| slow(k as f64 * ts)).collect();
    let x = truth.iter().zip(&excitation).map(|(a, b)| a + b).collect();
    (x, truth, ts)
}

/// RMS of `a - b` over the middle 80 % and over the whole record.
fn errors(a: &[f64], b: &[f64]) -> (f64, f64) {
    let rms = |range: std::ops::Range<usize>| {
        let len = range.len() as f64;
        (range.map(|k| (a[k] - b[k]).powi(2)).sum::<f64>() / len).sqrt()
    };
    let n = a.len();
    (rms(n / 10..n - n / 10), rms(0..n))
}

/// `(smooth, harmonics)`: the RMS error of each slow part over the middle 80 % and the whole
/// record, relative to the excitation's RMS (the small signal the error lands in).
fn compare(slow: &dyn Fn(f64) -> f64, seed: u64) -> ((f64, f64), (f64, f64)) {
    let rms = 0.06;
    let (x, truth, ts) = with_excitation(slow, rms, seed);
    let smooth = smooth_trend(&x, ts, CUTOFF).unwrap();
    let harmonics = detrend(&x, ts, TrendTerms::Auto { max: 10 }, Some(0.01)).unwrap();
    let relative = |(a, b): (f64, f64)| (a / rms, b / rms);
    (
        relative(errors(&smooth.trend, &truth)),
        relative(errors(&harmonics.trend, &truth)),
    )
}

#[test]
fn a_sine_whose_period_does_not_divide_the_record_is_followed() {
    let results: Vec<_> = [(300.0, 1), (170.0, 2), (530.0, 3), (230.0, 4)]
        .into_iter()
        .map(|(period, seed)| {
            let slow = move |t: f64| 0.3 + 1.2 * (2.0 * PI * t / period).sin();
            let (smooth, harmonics) = compare(&slow, seed);
            println!("sine of {period} s: smooth {smooth:.4?}, harmonics {harmonics:.4?}");
            (period, smooth, harmonics)
        })
        .collect();
    for (period, smooth, harmonics) in results {
        // Within 5 % of the small signal (6 % with the record's ends); never worse than the
        // harmonics by more than 5 %, and better where the period is far from a record
        // harmonic (530 s, 230 s: measured 0.35 and 0.8 of the harmonics' error).
        assert!(smooth.0 < 0.05 && smooth.1 < 0.06, "{period}: {smooth:?}");
        assert!(
            smooth.1 < 1.05 * harmonics.1,
            "{period}: {smooth:?} vs {harmonics:?}"
        );
        if period == 530.0 || period == 230.0 {
            assert!(
                smooth.1 < 0.85 * harmonics.1,
                "{period}: {smooth:?} vs {harmonics:?}"
            );
        }
    }
}

#[test]
fn smooth_random_paths_are_followed() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut results = Vec::new();
    for seed in 0..5 {
        // Eight sines below 0.004 Hz with random frequencies, amplitudes and phases.
        let parts: Vec<(f64, f64, f64)> = (0..8)
            .map(|_| {
                (
                    rng.random_range(0.0003..0.004),
                    rng.random_range(0.05..0.4),
                    rng.random_range(0.0..2.0 * PI),
                )
            })
            .collect();
        let slow = move |t: f64| {
            parts
                .iter()
                .map(|(f, a, phase)| a * (2.0 * PI * f * t + phase).sin())
                .sum::<f64>()
        };
        let (smooth, harmonics) = compare(&slow, 10 + seed);
        println!("random path {seed}: smooth {smooth:.4?}, harmonics {harmonics:.4?}");
        results.push((seed, smooth, harmonics));
    }
    for (seed, smooth, harmonics) in results {
        assert!(smooth.0 < 0.03 && smooth.1 < 0.06, "{seed}: {smooth:?}");
        // As good as the harmonics within 20 % (measured 0.92-1.16 of theirs).
        assert!(
            smooth.1 < 1.2 * harmonics.1,
            "{seed}: {smooth:?} vs {harmonics:?}"
        );
    }
}

#[test]
fn a_ramp_with_plateaus_is_followed_where_it_is_slow() {
    // Up by 1 rad over 100 s (a smoothstep), a plateau, up again, a plateau.
    let step = |t: f64, start: f64| {
        let s = ((t - start) / 100.0).clamp(0.0, 1.0);
        s * s * (3.0 - 2.0 * s)
    };
    let slow = move |t: f64| step(t, 20.0) + step(t, 220.0);
    let (smooth, harmonics) = compare(&slow, 7);
    println!("ramps with plateaus: smooth {smooth:.4?}, harmonics {harmonics:.4?}");
    // The 100 s transitions reach into the band's lowest decade: neither follows them
    // exactly, the smooth part with half the harmonics' error (measured 0.12 against 0.23).
    assert!(smooth.0 < 0.15, "{smooth:?}");
    assert!(smooth.0 < 0.6 * harmonics.0, "{smooth:?} vs {harmonics:?}");
}

#[test]
fn a_discharge_with_ocv_ripple_below_the_band_is_followed() {
    // 3.9 V falling by 0.4 V with a slow ripple of 2 mV (staging plateaus), excitation
    // 1 mV RMS: the ripple is twice the small signal.
    let slow = |t: f64| 3.9 - 0.4 * t / 400.0 + 0.002 * (2.0 * PI * t / 150.0).sin();
    let rms = 0.001;
    let (x, truth, ts) = with_excitation(&slow, rms, 4);
    let smooth = smooth_trend(&x, ts, CUTOFF).unwrap();
    let harmonics = detrend(&x, ts, TrendTerms::Auto { max: 10 }, Some(0.01)).unwrap();
    let (s, h) = (
        errors(&smooth.trend, &truth),
        errors(&harmonics.trend, &truth),
    );
    println!(
        "OCV ripple: smooth {:.4?}, harmonics {:.4?} (relative to the small signal)",
        (s.0 / rms, s.1 / rms),
        (h.0 / rms, h.1 / rms)
    );
    assert!(s.0 < 0.04 * rms && s.1 < 0.06 * rms, "{s:?}");
    assert!(s.1 < 0.85 * h.1, "{s:?} vs {h:?}");
}

#[test]
fn the_excitation_is_not_taken_into_the_slow_part() {
    // No slow part at all: the trend of a bare multisine stays far below its RMS.
    let (x, _, ts) = with_excitation(&|_| 0.0, 0.06, 9);
    let smooth = smooth_trend(&x, ts, CUTOFF).unwrap();
    let rms = (smooth.trend.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt();
    assert!(rms < 0.01 * 0.06, "{rms}");
    // The residual is the excitation: its std is the multisine's RMS.
    assert!(
        (smooth.residual_std / 0.06 - 1.0).abs() < 0.01,
        "{}",
        smooth.residual_std
    );
}

#[test]
fn bad_input_is_refused_by_name() {
    assert!(smooth_trend(&[1.0, f64::NAN, 2.0], 0.1, 0.01).is_err());
    assert!(smooth_trend(&[], 0.1, 0.01).is_err());
    assert!(smooth_trend(&[1.0; 100], 0.1, 0.0).is_err());
    let err = smooth_trend(&vec![1.0; 100_000], 0.1, 10.0)
        .unwrap_err()
        .to_string();
    assert!(err.contains("above the limit"), "{err}");
}
