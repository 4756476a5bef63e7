//! The misfit map against independent truths: an under-modelled system whose relative
//! error is known in closed form, and an exactly modelled noisy one, where the map must
//! see the noise only when it is not told of it.

use std::f64::consts::PI;

use ltvid_analysis::{AnalysisError, frozen_response, misfit_map};
use ltvid_estimator::{Coefficient, LtvEstimate, LtvEstimator, Method};
use ltvid_signals::MultisineSpec;
use ltvid_sim::{GeneralLtv, simulate_general_ltv};
use num_complex::Complex64;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const N: usize = 16000;
const TS: f64 = 0.05;

fn record(ode: &GeneralLtv<'_>) -> (Vec<f64>, Vec<f64>) {
    let mut spec = MultisineSpec::new(100.0, [0.02, 4.0], 1.0);
    spec.sample_rate_hz = 20.0;
    simulate_general_ltv(ode, &spec.design().unwrap(), N, TS, 4).unwrap()
}

fn fit(u: &[f64], y: &[f64], na: usize, method: Method) -> LtvEstimate {
    LtvEstimator::builder()
        .orders(na, 0)
        .fixed(Coefficient::b(0))
        .varying([Coefficient::a(0)])
        .band_hz(0.02, 4.0)
        .length_scale_s(160.0)
        .method(method)
        .build()
        .unwrap()
        .fit(u, y, TS)
        .unwrap()
}

#[test]
fn the_map_of_an_under_modelled_system_is_its_relative_error() {
    // y'' + 11 y' + 10 y = 10 u (poles -1 and -10) fitted with order 1: the frozen response
    // misfits by a few to ~30 % towards 4 Hz. Noiseless, so the map is the whole residual.
    let ode = GeneralLtv {
        a: vec![Box::new(|_| 10.0), Box::new(|_| 11.0), Box::new(|_| 1.0)],
        b: vec![Box::new(|_| 10.0)],
    };
    let (u, y) = record(&ode);
    let estimate = fit(&u, &y, 1, Method::Ls);
    let freqs = [0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 3.0];
    let map = misfit_map(&estimate, &y, 0.0, 100.0, &freqs).unwrap();
    assert_eq!(map.times_s.len(), 8);
    // The reference, in closed form: for an LTI record `E / A{y} = 1 - Z^/Z` at every bin,
    // so the map is the RMS of the relative error over the half octave around f, weighted
    // by `|A^ Z|^2` (a flat multisine).
    let a_hat: Vec<f64> = (0..=1)
        .map(|n| estimate.coefficient(Coefficient::a(n), 400.0).unwrap())
        .collect();
    let response = |f: f64| -> (Complex64, Complex64) {
        let s = Complex64::new(0.0, 2.0 * PI * f);
        let truth = 10.0 / (s * s + 11.0 * s + 10.0);
        let value = frozen_response(&estimate, &[400.0], &[f], 1.0).unwrap()[0].value;
        (value, truth * (a_hat[0] + a_hat[1] * s))
    };
    for (i, f) in freqs.iter().enumerate() {
        let (mut num, mut den) = (0.0, 0.0);
        for k in 0..200 {
            let g = f * 2f64.powf((k as f64 + 0.5) / 200.0 - 0.5);
            if !(0.02..=4.0).contains(&g) {
                continue;
            }
            let (value, weight) = response(g);
            let s = Complex64::new(0.0, 2.0 * PI * g);
            let truth = 10.0 / (s * s + 11.0 * s + 10.0);
            num += (1.0 - value / truth).norm_sqr() * weight.norm_sqr() * g;
            den += weight.norm_sqr() * g;
        }
        let reference = (num / den).sqrt();
        let delta = map.relative_at(400.0, i);
        println!("f {f:.2} Hz: reference {reference:.4}, misfit map {delta:.4}");
        assert!(
            (0.8..=1.25).contains(&(delta / reference)),
            "f {f}: {delta} vs {reference}"
        );
    }
}

#[test]
fn the_map_subtracts_the_noise_it_is_told_of() {
    // a2 y'' + a1 y' + a0(t) y = u, the model's own class, with white output noise at about
    // 30 dB: told of the noise (GTLS's lambda), the map is a fraction of what it reads
    // without, which is the noise's own relative level.
    let a0 = |t: f64| 4.0 + 1.0 * (2.0 * PI * t / 800.0).sin();
    let ode = GeneralLtv {
        a: vec![Box::new(a0), Box::new(|_| 0.8), Box::new(|_| 1.0)],
        b: vec![Box::new(|_| 1.0)],
    };
    let (u, clean) = record(&ode);
    let rms = (clean.iter().map(|v| v * v).sum::<f64>() / N as f64).sqrt();
    let noise = Normal::new(0.0, 0.03 * rms).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let y: Vec<f64> = clean.iter().map(|v| v + noise.sample(&mut rng)).collect();
    let estimate = fit(&u, &y, 2, Method::Gtls);
    let lambda = estimate.diagnostics.sensor_noise_variance.unwrap();
    assert!((lambda.sqrt() / (0.03 * rms) - 1.0).abs() < 0.1, "{lambda}");
    let freqs = [0.05, 0.1, 0.2, 0.3, 0.5, 1.0, 2.0];
    let told = misfit_map(&estimate, &y, lambda, 100.0, &freqs).unwrap();
    let blind = misfit_map(&estimate, &y, 0.0, 100.0, &freqs).unwrap();
    let flatten = |m: &ltvid_analysis::MisfitMap| -> Vec<f64> { m.relative.concat() };
    let (told, blind) = (flatten(&told), flatten(&blind));
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    println!(
        "mean misfit: told of the noise {:.2e}, blind {:.2e}",
        mean(&told),
        mean(&blind)
    );
    assert!(told.iter().zip(&blind).all(|(a, b)| a <= b));
    assert!(mean(&told) < 0.4 * mean(&blind));
}

#[test]
fn bad_settings_are_named() {
    let ode = GeneralLtv {
        a: vec![Box::new(|_| 4.0), Box::new(|_| 1.0)],
        b: vec![Box::new(|_| 1.0)],
    };
    let (u, y) = record(&ode);
    let estimate = fit(&u, &y, 1, Method::Ls);
    let freqs = [0.1, 1.0];
    for window in [0.5, 500.0, f64::NAN] {
        let err = misfit_map(&estimate, &y, 0.0, window, &freqs).unwrap_err();
        assert!(matches!(err, AnalysisError::InvalidSetting { .. }), "{err}");
    }
    let err = misfit_map(&estimate, &y, -1.0, 100.0, &freqs).unwrap_err();
    assert!(err.to_string().contains("noise variance"), "{err}");
    let err = misfit_map(&estimate, &y[1..], 0.0, 100.0, &freqs).unwrap_err();
    assert!(matches!(err, AnalysisError::LengthMismatch { .. }), "{err}");
    assert!(misfit_map(&estimate, &y, 0.0, 100.0, &[]).is_err());
    assert!(misfit_map(&estimate, &y, 0.0, 100.0, &[f64::NAN]).is_err());
}

#[test]
fn the_battery_bands_of_noise_and_misfit_cover_its_impedance() {
    // The battery stand-in (order 3, a3 = 1, the rest varying, output-error weights, GTLS),
    // voltage noise 3e-5 V (40 dB), 3 noise seeds: the frozen impedance at 7 times x 40
    // frequencies, real and imaginary parts, against the cell's Jacobian truth. The noise
    // bands leave out order 3's misfit (measured 0.71 over these 3 seeds); with the map's
    // misfit on windows of the length scale, 0.955.
    let mut spec = MultisineSpec::new(200.0, [0.005, 2.0], 0.15);
    spec.sample_rate_hz = 20.0;
    let freqs: Vec<f64> = (0..40)
        .map(|k| 0.005 * 400f64.powf(k as f64 / 39.0))
        .collect();
    let times: Vec<f64> = (0..7)
        .map(|k| 2600.0 * (0.1 + 0.8 * k as f64 / 6.0))
        .collect();
    let (mut noise_only, mut with_misfit, mut points) = (0, 0, 0);
    for seed in 0..3 {
        let mut experiment = ltvid_sim::BatteryExperiment::new(spec.clone());
        experiment.voltage_noise_std = 3e-5;
        experiment.seed = 100 + seed;
        let record = experiment.simulate().unwrap();
        let estimate = LtvEstimator::builder()
            .orders(3, 3)
            .fixed(Coefficient::a(3))
            .varying(Coefficient::all(3, 3).filter(|c| *c != Coefficient::a(3)))
            .band_hz(0.005, 2.0)
            .length_scale_s(260.0)
            .build()
            .unwrap()
            .fit(&record.current, &record.voltage, record.ts)
            .unwrap();
        let lambda = ltvid_analysis::misfit_noise_variance(&estimate);
        let map = misfit_map(&estimate, &record.voltage, lambda, 260.0, &freqs).unwrap();
        let values = frozen_response(&estimate, &times, &freqs, -1.0).unwrap();
        for (i, v) in values.iter().enumerate() {
            let index = (v.t_s / record.ts).round() as usize;
            let truth = record.frozen_impedance(index, &[v.f_hz]).unwrap()[0];
            let misfit = map.relative_at(v.t_s, i % freqs.len()) * v.value.norm() / 2f64.sqrt();
            for (error, std) in [
                (v.value.re - truth.re, v.std_re),
                (v.value.im - truth.im, v.std_im),
            ] {
                points += 1;
                noise_only += usize::from(error.abs() <= 2.0 * std);
                with_misfit += usize::from(error.abs() <= 2.0 * std.hypot(misfit));
            }
        }
    }
    let (noise_only, with_misfit) = (
        noise_only as f64 / points as f64,
        with_misfit as f64 / points as f64,
    );
    println!(
        "coverage of the truth: noise bands {noise_only:.3}, noise and misfit {with_misfit:.3}"
    );
    assert!(noise_only < 0.8, "{noise_only}");
    assert!((0.90..=0.99).contains(&with_misfit), "{with_misfit}");
}
