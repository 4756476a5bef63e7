//! Detrending against exactly representable trends, a multisine's in-band power, and BIC.

use std::f64::consts::PI;

use ltvid_signals::{
    MultisineSpec, PhaseMethod, RealDft, SignalsError, TrendTerms, band_bins, detrend,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// A trend in the model class with K = 4: line + cos/sin(pi tau) + cos/sin(2 pi tau).
fn exact_trend(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| {
            let tau = i as f64 / n as f64;
            3.0 - 2.0 * tau + 0.7 * (PI * tau).cos() - 0.4 * (PI * tau).sin()
                + 0.25 * (2.0 * PI * tau).cos()
                + 0.1 * (2.0 * PI * tau).sin()
        })
        .collect()
}

#[test]
fn recovers_an_exactly_representable_trend() {
    let x = exact_trend(40_000);
    let out = detrend(&x, 0.01, TrendTerms::Fixed(4), Some(0.01)).unwrap();
    let worst = out
        .trend
        .iter()
        .zip(&x)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "trend error {worst}");
    assert!(out.detrended.iter().all(|v| v.abs() < 1e-9));
}

#[test]
fn removes_under_one_percent_of_a_multisines_in_band_power() {
    let mut spec = MultisineSpec::new(100.0, [0.01, 4.0], PI / 50.0);
    spec.phases = PhaseMethod::Random;
    let ms = spec.design().unwrap();
    let n = 40_000;
    let r = ms.sample(100.0, n);
    let trend = exact_trend(n);
    let x: Vec<f64> = r.iter().zip(&trend).map(|(a, b)| a + b).collect();
    let out = detrend(&x, 0.01, TrendTerms::Fixed(4), Some(0.01)).unwrap();
    let plan = RealDft::new(n);
    let band = band_bins(n, 0.01, [0.01, 4.0]).unwrap();
    let power = |s: &[f64]| -> f64 {
        let spec = plan.forward(s);
        band.clone().map(|k| spec[k].norm_sqr()).sum()
    };
    let removed: Vec<f64> = out.detrended.iter().zip(&r).map(|(a, b)| b - a).collect();
    let ratio = power(&removed) / power(&r);
    assert!(ratio < 0.01, "removed {ratio} of the in-band power");
}

#[test]
fn bic_recovers_the_true_number_of_terms() {
    let n = 20_000;
    let noise = Normal::new(0.0, 0.05).unwrap();
    for seed in 0..5u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let x: Vec<f64> = exact_trend(n)
            .iter()
            .map(|v| v + noise.sample(&mut rng))
            .collect();
        let out = detrend(&x, 0.01, TrendTerms::Auto { max: 10 }, None).unwrap();
        assert_eq!(out.terms, 4, "seed {seed}: criterion {:?}", out.criterion);
        assert_eq!(out.criterion.len(), 11);
    }
}

#[test]
fn bad_input_is_refused_with_a_reason() {
    let x = exact_trend(1000);
    let err = detrend(&x, 0.01, TrendTerms::Fixed(4), Some(0.05)).unwrap_err(); // fastest term at 0.1 Hz
    assert!(
        matches!(err, SignalsError::TooManyTrendTerms { .. }),
        "{err}"
    );
    assert!(err.to_string().contains("lowest excited frequency"));
    assert!(matches!(
        detrend(&x[..10], 0.01, TrendTerms::Fixed(6), None),
        Err(SignalsError::TooManyTrendTerms { .. })
    ));
    let mut bad = x.clone();
    bad[17] = f64::NAN;
    assert!(matches!(
        detrend(&bad, 0.01, TrendTerms::Fixed(2), None),
        Err(SignalsError::NonFinite { index: 17, .. })
    ));
    assert!(matches!(
        detrend(&[], 0.01, TrendTerms::Fixed(0), None),
        Err(SignalsError::Empty { .. })
    ));
    assert!(matches!(
        detrend(&x, -1.0, TrendTerms::Fixed(0), None),
        Err(SignalsError::NotPositive {
            what: "sample time",
            ..
        })
    ));
}
