//! Monte Carlo of least squares (`Method::Ls`): calibration of the posterior with input
//! noise (unbiased case), and the measured bias with output noise (the regressors are noisy
//! there; `errors_in_variables.rs` tests the GTLS that removes it).

use crate::common;

use ltvid_estimator::{Coefficient, LtvEstimator, Method};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;

const TS: f64 = common::OPEN_LOOP_TS;

fn a0_true(t: f64) -> f64 {
    common::open_loop_a0(t)
}

fn record() -> (Vec<f64>, Vec<f64>) {
    common::open_loop_record()
}

fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

fn noisy(x: &[f64], snr_db: f64, seed: u64) -> Vec<f64> {
    let std = rms(x) * 10f64.powf(-snr_db / 20.0);
    let normal = Normal::new(0.0, std).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    x.iter().map(|v| v + normal.sample(&mut rng)).collect()
}

fn estimator() -> LtvEstimator {
    LtvEstimator::builder()
        .orders(2, 0)
        .varying([Coefficient::a(0)])
        .band_hz(0.05, 10.0)
        .length_scale_s(20.0)
        .iwls(3)
        .method(Method::Ls)
        .build()
        .unwrap()
}

fn std_dev(x: &[f64]) -> f64 {
    let m = x.iter().sum::<f64>() / x.len() as f64;
    (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (x.len() - 1) as f64).sqrt()
}

#[test]
fn posterior_is_calibrated_with_input_noise() {
    let (u, y) = record();
    let est = estimator();
    let times: Vec<f64> = (0..20).map(|i| 10.0 + 4.0 * i as f64).collect();
    let runs: Vec<(f64, f64, usize)> = (0..100u64)
        .into_par_iter()
        .map(|seed| {
            let fit = est.fit(&noisy(&u, 26.0, seed), &y, TS).unwrap();
            let z = |name: Coefficient, truth: f64| {
                (fit.coefficient(name, 0.0).unwrap() - truth)
                    / fit.coefficient_std(name, 0.0).unwrap()
            };
            let covered = times
                .iter()
                .filter(|t| {
                    (fit.coefficient(Coefficient::a(0), **t).unwrap() - a0_true(**t)).abs()
                        <= 2.0 * fit.coefficient_std(Coefficient::a(0), **t).unwrap()
                })
                .count();
            (
                z(Coefficient::a(2), 1.0),
                z(Coefficient::a(1), 2.0),
                covered,
            )
        })
        .collect();
    let z2: Vec<f64> = runs.iter().map(|r| r.0).collect();
    let z1: Vec<f64> = runs.iter().map(|r| r.1).collect();
    let coverage = runs.iter().map(|r| r.2).sum::<usize>() as f64 / (100 * times.len()) as f64;
    println!(
        "input noise 26 dB: coverage of a0(t) +-2 sigma {:.1} %, std of z(a2) {:.3}, z(a1) {:.3}",
        100.0 * coverage,
        std_dev(&z2),
        std_dev(&z1)
    );
    assert!((0.90..=0.99).contains(&coverage), "coverage {coverage}");
    for (name, z) in [(Coefficient::a(2), &z2), (Coefficient::a(1), &z1)] {
        let s = std_dev(z);
        assert!((0.8..=1.2).contains(&s), "std of z({name}) = {s}");
    }
}

#[test]
fn output_noise_bias_is_measured() {
    let (u, y) = record();
    let est = estimator();
    let mut biases = Vec::new();
    for snr in [40.0, 20.0] {
        let runs: Vec<(f64, f64, f64)> = (0..30u64)
            .into_par_iter()
            .map(|seed| {
                let fit = est.fit(&u, &noisy(&y, snr, 1000 + seed), TS).unwrap();
                (
                    fit.coefficient(Coefficient::a(2), 0.0).unwrap(),
                    fit.coefficient_std(Coefficient::a(2), 0.0).unwrap(),
                    fit.coefficient(Coefficient::a(1), 0.0).unwrap(),
                )
            })
            .collect();
        let a2: Vec<f64> = runs.iter().map(|r| r.0).collect();
        let sigma = runs.iter().map(|r| r.1).sum::<f64>() / runs.len() as f64;
        let a1: Vec<f64> = runs.iter().map(|r| r.2).collect();
        let bias2 = a2.iter().sum::<f64>() / a2.len() as f64 - 1.0;
        let bias1 = a1.iter().sum::<f64>() / a1.len() as f64 - 2.0;
        println!(
            "output noise {snr} dB: a2 bias {bias2:.3e} ({:.2} posterior std), spread {:.3e}; a1 bias {bias1:.3e}, spread {:.3e}",
            bias2 / sigma,
            std_dev(&a2),
            std_dev(&a1)
        );
        assert!(bias2.is_finite() && bias1.is_finite());
        biases.push((bias2 / sigma).abs());
    }
    // The bias grows with the noise (in units of the posterior std): errors-in-variables.
    // Measured: 0.42 std at 40 dB, 23.6 std at 20 dB.
    assert!(biases[1] > biases[0], "bias in std units: {biases:?}");
    assert!(biases[1] > 10.0, "least squares at 20 dB: {biases:?}");
}
