//! Multisine design against independent truths: FFT line content, exact RMS, Schroeder's
//! known crest factor, the optimiser's goals, analytic derivative vs finite differences.

use std::f64::consts::PI;

use ltvid_signals::{
    LineSelection, MultisineSpec, PhaseMethod, RealDft, SignalsError, crest_factor, select_lines,
};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The closed form `sum_l A_l cos(2 pi f_l t + phi_l)` from the designed lines: an oracle
/// independent of the tabulation that `sample` and `value` read.
fn closed_form(ms: &ltvid_signals::Multisine, t: f64) -> f64 {
    ms.lines()
        .iter()
        .map(|l| l.amplitude * (2.0 * PI * l.f_hz * t + l.phase_rad).cos())
        .sum()
}

fn spec(selection: LineSelection, phases: PhaseMethod) -> MultisineSpec {
    let mut s = MultisineSpec::new(100.0, [0.01, 4.0], PI / 50.0);
    s.selection = selection;
    s.phases = phases;
    s.lines = Some(150);
    s
}

#[test]
fn sampled_multisine_has_energy_only_on_its_lines_and_exact_rms() {
    let ms = spec(LineSelection::Random, PhaseMethod::Random)
        .design()
        .unwrap();
    // Two periods at 100 Hz: lines on bins 2 k_l.
    let n = 20_000;
    let x = ms.sample(100.0, n);
    let spectrum = RealDft::new(n).forward(&x);
    let mut on = 0.0;
    let mut off = 0.0;
    let lines: Vec<usize> = ms.harmonics().iter().map(|k| 2 * k).collect();
    for (k, c) in spectrum.iter().enumerate() {
        if lines.contains(&k) {
            on += c.norm_sqr();
        } else {
            off += c.norm_sqr();
        }
    }
    assert!(off / on < 1e-20, "leakage {}", off / on); // goal 1e-10 on amplitude: 1e-20 on power
    let rms = (x.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    assert!((rms - PI / 50.0).abs() < 1e-12 * rms, "rms {rms}");
    // Every sample is the closed-form sum of cosines at its time.
    for (i, v) in x.iter().enumerate().step_by(7) {
        let truth = closed_form(&ms, i as f64 / 100.0);
        assert!((v - truth).abs() < 1e-12, "sample {i}: {v} vs {truth}");
    }
}

#[test]
fn schroeder_crest_factor_on_a_flat_full_band_is_near_its_known_value() {
    // Known: about 1.66 for 400 flat lines (sqrt(2) * ~1.17 asymptotically).
    let ms = spec(LineSelection::All, PhaseMethod::Schroeder)
        .design()
        .unwrap();
    assert_eq!(ms.lines().len(), 400);
    let cf = ms.crest_factor(100.0);
    assert!((cf - 1.66).abs() < 0.02, "Schroeder crest factor {cf}");
}

#[test]
fn optimiser_reaches_the_crest_factor_goals() {
    let dense = spec(LineSelection::All, PhaseMethod::Optimised)
        .design()
        .unwrap();
    let odd = spec(LineSelection::Odd, PhaseMethod::Optimised)
        .design()
        .unwrap();
    let paper = spec(LineSelection::Random, PhaseMethod::Optimised)
        .design()
        .unwrap();
    let random = spec(LineSelection::Random, PhaseMethod::Random)
        .design()
        .unwrap();
    assert_eq!(odd.lines().len(), 200);
    assert!(
        dense.crest_factor(100.0) <= 1.40,
        "dense {}",
        dense.crest_factor(100.0)
    );
    assert!(
        odd.crest_factor(100.0) <= 1.40,
        "odd {}",
        odd.crest_factor(100.0)
    );
    assert!(
        paper.crest_factor(100.0) <= 1.65,
        "paper {}",
        paper.crest_factor(100.0)
    );
    assert!(
        random.crest_factor(100.0) > 2.5,
        "random {}",
        random.crest_factor(100.0)
    );
    // Optimisation changes only phases: same lines, same RMS.
    assert_eq!(paper.harmonics(), random.harmonics());
    assert!((paper.rms() - PI / 50.0).abs() < 1e-12);
}

#[test]
fn analytic_derivative_matches_central_differences() {
    let ms = spec(LineSelection::Random, PhaseMethod::Random)
        .design()
        .unwrap();
    let h = 1e-5;
    for t in [0.0, 3.3, 57.123, 99.99] {
        let fd = (ms.value(t + h) - ms.value(t - h)) / (2.0 * h);
        // Central difference error ~ h^2 r'''/6 with |r'''| <= sum A (2 pi f)^3 ~ 1e2.
        assert!((fd - ms.derivative(t)).abs() < 1e-6, "t = {t}");
    }
    let (values, slopes) = ms.tabulate_period(20_000);
    for i in [0usize, 5, 19_999] {
        let t = i as f64 * 100.0 / 20_000.0;
        assert!((values[i] - ms.value(t)).abs() < 1e-12);
        assert!((slopes[i] - ms.derivative(t)).abs() < 1e-10);
    }
}

#[test]
fn derivatives_of_every_order_match_central_differences_of_the_order_below() {
    let ms = spec(LineSelection::Random, PhaseMethod::Random)
        .design()
        .unwrap();
    let h = 1e-5;
    for t in [0.0, 3.3, 57.123] {
        assert!((ms.derivative_of_order(0, t) - ms.value(t)).abs() < 1e-14);
        assert!((ms.derivative_of_order(1, t) - ms.derivative(t)).abs() < 1e-14);
        for m in 1..=3 {
            let below = |s: f64| ms.derivative_of_order(m - 1, s);
            let fd = (below(t + h) - below(t - h)) / (2.0 * h);
            let exact = ms.derivative_of_order(m, t);
            // The scale of order m: sum_k A_k w_k^m.
            let scale: f64 = ms
                .lines()
                .iter()
                .map(|l| l.amplitude * (2.0 * PI * l.f_hz).powi(m as i32))
                .sum();
            assert!(
                (fd - exact).abs() < 1e-6 * scale,
                "order {m}, t = {t}: {fd} vs {exact}"
            );
        }
    }
}

#[test]
fn the_signal_repeats_over_periods() {
    let ms = spec(LineSelection::Odd, PhaseMethod::Schroeder)
        .design()
        .unwrap();
    // At off-grid times, one and three periods apart: the value is the closed form there.
    for t in [0.123_456_7, 12.5, 47.777_7, 99.999_9] {
        for shift in [0.0, 100.0, 300.0] {
            let truth = closed_form(&ms, t);
            let v = ms.value(t + shift);
            assert!(
                (v - truth).abs() < 1e-11,
                "t = {t} + {shift}: {v} vs {truth}"
            );
        }
    }
    let x = ms.sample(100.0, 30_000);
    assert!((crest_factor(&x) - ms.crest_factor(100.0)).abs() < 1e-12);
}

#[test]
fn bad_specs_give_errors_naming_the_problem() {
    let mut s = spec(LineSelection::Random, PhaseMethod::Random);
    s.lines = Some(401);
    assert_eq!(
        s.design().unwrap_err(),
        SignalsError::TooManyLines {
            requested: 401,
            available: 400
        }
    );
    let mut s = spec(LineSelection::All, PhaseMethod::Random);
    s.rms = 0.0;
    assert!(
        s.design()
            .unwrap_err()
            .to_string()
            .contains("RMS must be positive")
    );
    let mut s = spec(LineSelection::All, PhaseMethod::Random);
    s.band_hz = [4.0, 1.0];
    assert!(matches!(s.design(), Err(SignalsError::InvalidBand { .. })));
    let mut s = spec(LineSelection::All, PhaseMethod::Random);
    s.band_hz = [0.01, 60.0];
    assert!(s.design().unwrap_err().to_string().contains("Nyquist"));
    let mut s = spec(LineSelection::All, PhaseMethod::Random);
    s.band_hz = [0.011, 0.019];
    assert!(matches!(s.design(), Err(SignalsError::NoLineInBand { .. })));
    let mut s = spec(LineSelection::All, PhaseMethod::Random);
    s.amplitudes = Some(vec![1.0; 3]);
    assert!(matches!(
        s.design(),
        Err(SignalsError::AmplitudeCount { .. })
    ));
    let parsed: Result<MultisineSpec, _> =
        toml::from_str("period_s = 1.0\nband_hz = [1.0, 2.0]\nrms = 1.0\nbogus = 3\n");
    assert!(parsed.unwrap_err().to_string().contains("bogus"));
}

#[test]
fn same_seed_same_multisine() {
    let a = spec(LineSelection::RandomOdd, PhaseMethod::Random)
        .design()
        .unwrap();
    let b = spec(LineSelection::RandomOdd, PhaseMethod::Random)
        .design()
        .unwrap();
    assert_eq!(a, b);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn line_selection_stays_in_band_and_on_the_grid(
        period in 1.0f64..200.0,
        f_lo in 0.01f64..2.0,
        width in 0.5f64..5.0,
        seed in 0u64..1000,
        which in 0usize..4,
    ) {
        let band = [f_lo, f_lo + width];
        let selection = [LineSelection::All, LineSelection::Odd, LineSelection::RandomOdd, LineSelection::Random][which];
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let all = select_lines(period, band, LineSelection::All, None, &mut rng);
        prop_assume!(all.is_ok());
        let all = all.unwrap();
        let count = all.len().div_ceil(2);
        match select_lines(period, band, selection, Some(count), &mut rng) {
            Ok(lines) => {
                prop_assert!(lines.windows(2).all(|w| w[0] < w[1]), "sorted, distinct");
                for k in &lines {
                    let f = *k as f64 / period;
                    prop_assert!(f >= band[0] - 1e-9 && f <= band[1] + 1e-9);
                    prop_assert!(all.contains(k));
                }
                match selection {
                    LineSelection::All => prop_assert_eq!(lines.len(), all.len()),
                    LineSelection::Odd => prop_assert!(lines.iter().all(|k| k % 2 == 1)),
                    LineSelection::RandomOdd => {
                        let odd = all.iter().filter(|k| *k % 2 == 1).count();
                        prop_assert!(lines.iter().all(|k| k % 2 == 1));
                        prop_assert_eq!(lines.len(), odd - odd / 3);
                    }
                    LineSelection::Random => prop_assert_eq!(lines.len(), count),
                }
            }
            Err(e) => prop_assert!(matches!(e, SignalsError::NoLineInBand { .. }), "{e}"),
        }
    }
}

/// `design()` remembers its designs: what it returns, the first time, again, on several
/// threads at once and after the memory has been filled past its size, is
/// `design_with(&CrestOptions::default())` of the same spec, to the bit; specs that differ
/// in one field only get their own designs.
#[test]
fn remembered_designs_are_the_designs_of_their_own_spec() {
    use ltvid_signals::{CrestOptions, MultisineSpec};
    let spec = |seed: u64, rms: f64| {
        let mut s = MultisineSpec::new(20.0, [0.05, 10.0], rms);
        s.selection = ltvid_signals::LineSelection::Random;
        s.lines = Some(40);
        s.seed = seed;
        s
    };
    let direct = |s: &MultisineSpec| s.design_with(&CrestOptions::default()).unwrap();
    let first = spec(7, 0.1);
    let expected = direct(&first);
    assert_eq!(first.design().unwrap(), expected);
    assert_eq!(first.design().unwrap(), expected);
    let at_once: Vec<_> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..4)
            .map(|_| scope.spawn(|| first.design().unwrap()))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert!(at_once.iter().all(|m| *m == expected));
    // One field changed: another design (the seed moves the lines and phases; the RMS
    // scales the amplitudes).
    for other in [spec(8, 0.1), spec(7, 0.2)] {
        let designed = other.design().unwrap();
        assert_eq!(designed, direct(&other));
        assert_ne!(designed, expected);
    }
    for seed in 100..100 + ltvid_signals::multisine::REMEMBERED_DESIGNS as u64 {
        let s = spec(seed, 0.1);
        assert_eq!(s.design().unwrap(), direct(&s));
    }
    assert_eq!(first.design().unwrap(), expected);
    // A spec that fails still fails, each time.
    let bad = spec(7, -1.0);
    assert!(bad.design().is_err() && bad.design().is_err());
}
