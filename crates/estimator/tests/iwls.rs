//! What IWLS's reweighting buys, measured: with input noise whose spectrum rises with
//! frequency (a first difference of white noise: power `∝ sin^2(w Ts / 2)`, 100x larger at
//! the band's top than at its bottom), least squares stays unbiased, but the equal weights
//! of the first solve let the noisy top bins dominate. The IWLS weights `1 / sigma_k^2`
//! (the residual's local mean) should cut the spread of the estimates: measured over 24
//! seeds against the same estimator stopped after the first solve (`iwls(0)`), on the
//! noise tests' record (`common::open_loop_record`).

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

/// `u` plus the first difference of white noise of std `std` (ChaCha8, `seed`).
fn with_rising_noise(u: &[f64], std: f64, seed: u64) -> Vec<f64> {
    let normal = Normal::new(0.0, std).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let white: Vec<f64> = (0..=u.len()).map(|_| normal.sample(&mut rng)).collect();
    u.iter()
        .zip(white.windows(2))
        .map(|(v, w)| v + w[1] - w[0])
        .collect()
}

fn estimator(passes: usize) -> LtvEstimator {
    LtvEstimator::builder()
        .orders(2, 0)
        .varying([Coefficient::a(0)])
        .band_hz(0.05, 10.0)
        .length_scale_s(20.0)
        .iwls(passes)
        .method(Method::Ls)
        .build()
        .unwrap()
}

#[test]
fn iwls_cuts_the_spread_under_coloured_noise() {
    let (u, y) = common::open_loop_record();
    let times: Vec<f64> = (0..20).map(|i| 10.0 + 4.0 * i as f64).collect();
    // Squared errors of a2, a1 and a0(t) (RMS over the times) per seed, per estimator.
    let errors = |passes: usize| -> [f64; 3] {
        let est = estimator(passes);
        let runs: Vec<[f64; 3]> = (0..24u64)
            .into_par_iter()
            .map(|seed| {
                let fit = est.fit(&with_rising_noise(&u, 0.1, seed), &y, TS).unwrap();
                let a0: f64 = times
                    .iter()
                    .map(|t| {
                        (fit.coefficient(Coefficient::a(0), *t).unwrap() - a0_true(*t)).powi(2)
                    })
                    .sum::<f64>()
                    / times.len() as f64;
                [
                    (fit.coefficient(Coefficient::a(2), 0.0).unwrap() - 1.0).powi(2),
                    (fit.coefficient(Coefficient::a(1), 0.0).unwrap() - 2.0).powi(2),
                    a0,
                ]
            })
            .collect();
        let mean = |i: usize| (runs.iter().map(|r| r[i]).sum::<f64>() / runs.len() as f64).sqrt();
        [mean(0), mean(1), mean(2)]
    };
    let (first, reweighted) = (errors(0), errors(10));
    for (i, name) in ["a2", "a1", "a0(t)"].iter().enumerate() {
        println!(
            "{name}: RMS error first solve {:.3e}, IWLS {:.3e} (ratio {:.2})",
            first[i],
            reweighted[i],
            first[i] / reweighted[i]
        );
    }
    // Measured: 3.35, 1.34, 3.01 (a1's derivative column weighs the top bins least).
    for (i, ratio) in [2.0, 1.2, 2.0].iter().enumerate() {
        assert!(
            first[i] > ratio * reweighted[i],
            "{first:?} vs {reweighted:?}"
        );
    }
}
