//! Every reject branch of the estimator, with the message it gives.

use ltvid_estimator::{EstimatorError, LtvEstimator};

fn data(n: usize) -> (Vec<f64>, Vec<f64>) {
    let u: Vec<f64> = (0..n)
        .map(|i| (0.37 * i as f64).sin() + (1.3 * i as f64).cos())
        .collect();
    let y: Vec<f64> = (0..n).map(|i| (0.37 * i as f64 + 0.2).sin()).collect();
    (u, y)
}

fn basic() -> LtvEstimator {
    LtvEstimator::builder()
        .orders(2, 0)
        .band_hz(0.05, 4.0)
        .iwls(0)
        .build()
        .unwrap()
}

#[test]
fn unequal_lengths() {
    let (u, y) = data(1000);
    let err = basic().fit(&u, &y[..999], 0.01).unwrap_err();
    assert_eq!(err, EstimatorError::LengthMismatch { u: 1000, y: 999 });
    assert!(err.to_string().contains("u has 1000 samples, y has 999"));
}

#[test]
fn non_finite_samples() {
    let (mut u, y) = data(1000);
    u[42] = f64::NAN;
    let err = basic().fit(&u, &y, 0.01).unwrap_err();
    assert!(
        matches!(
            err,
            EstimatorError::NonFinite {
                signal: "u",
                index: 42,
                ..
            }
        ),
        "{err}"
    );
    let (u, mut y) = data(1000);
    y[7] = f64::INFINITY;
    assert!(matches!(
        basic().fit(&u, &y, 0.01),
        Err(EstimatorError::NonFinite {
            signal: "y",
            index: 7,
            ..
        })
    ));
}

#[test]
fn too_few_samples() {
    let (u, y) = data(10);
    assert!(matches!(
        basic().fit(&u, &y, 0.01),
        Err(EstimatorError::TooFewSamples { samples: 10, .. })
    ));
}

#[test]
fn non_positive_sample_time() {
    let (u, y) = data(1000);
    for ts in [0.0, -0.01, f64::NAN] {
        let err = basic().fit(&u, &y, ts).unwrap_err();
        assert!(err.to_string().contains("sample time"), "{err}");
    }
}

#[test]
fn bad_bands() {
    let (u, y) = data(1000);
    let fit = |lo: f64, hi: f64| {
        LtvEstimator::builder()
            .band_hz(lo, hi)
            .build()
            .unwrap()
            .fit(&u, &y, 0.01)
    };
    let err = fit(0.05, 60.0).unwrap_err();
    assert!(err.to_string().contains("exceeds Nyquist 50 Hz"), "{err}");
    assert!(
        fit(4.0, 1.0)
            .unwrap_err()
            .to_string()
            .contains("below the upper edge")
    );
    assert!(
        fit(0.0, 1.0)
            .unwrap_err()
            .to_string()
            .contains("above 0 Hz")
    );
    // Empty: between two bins of a 10 s record (spacing 0.1 Hz).
    assert!(
        fit(1.01, 1.09)
            .unwrap_err()
            .to_string()
            .contains("no DFT bin")
    );
    // Not set at all.
    assert_eq!(
        LtvEstimator::builder().build().unwrap_err(),
        EstimatorError::MissingBand
    );
}

#[test]
fn fewer_equations_than_unknowns() {
    let (u, y) = data(1000);
    // Band of 3 bins (6 real equations) for 3 constants + 4 transient terms.
    let err = LtvEstimator::builder()
        .band_hz(1.0, 1.2)
        .smooth_term(false)
        .build()
        .unwrap()
        .fit(&u, &y, 0.01)
        .unwrap_err();
    assert!(
        matches!(
            err,
            EstimatorError::TooFewEquations {
                bins: 3,
                equations: 6,
                unknowns: 7
            }
        ),
        "{err}"
    );
}

#[test]
fn unknown_and_conflicting_coefficient_names() {
    let err = LtvEstimator::builder()
        .orders(2, 0)
        .varying(["a3"])
        .band_hz(0.1, 1.0)
        .build()
        .unwrap_err();
    assert!(
        err.to_string().contains("unknown coefficient `a3`"),
        "{err}"
    );
    assert!(err.to_string().contains("a0, a1, a2, b0"), "{err}");
    assert!(
        LtvEstimator::builder()
            .varying(["x1"])
            .band_hz(0.1, 1.0)
            .build()
            .is_err()
    );
    assert!(
        LtvEstimator::builder()
            .fixed("b1")
            .band_hz(0.1, 1.0)
            .build()
            .is_err()
    );
    let err = LtvEstimator::builder()
        .varying(["b0"])
        .band_hz(0.1, 1.0)
        .build()
        .unwrap_err();
    assert_eq!(err, EstimatorError::FixedAndVarying("b0".into()));
}

#[test]
fn non_positive_hyperparameters() {
    for (l, s) in [(0.0, 1.0), (-5.0, 1.0), (10.0, 0.0), (10.0, f64::NAN)] {
        let err = LtvEstimator::builder()
            .varying(["a0"])
            .band_hz(0.1, 1.0)
            .length_scale_s(l)
            .prior_std(s)
            .build()
            .unwrap_err();
        assert!(matches!(err, EstimatorError::NotPositive { .. }), "{err}");
    }
}

#[test]
fn singular_problem_is_an_error_not_nan() {
    // No excitation at all: zero signals.
    let u = vec![0.0; 1000];
    let y = vec![0.0; 1000];
    let err = basic().fit(&u, &y, 0.01).unwrap_err();
    assert!(matches!(err, EstimatorError::Singular { .. }), "{err}");
    // One coefficient the data cannot see: y = b0 u with u = 0 and y not.
    let (_, y) = data(1000);
    let err = LtvEstimator::builder()
        .orders(0, 0)
        .fixed("a0")
        .band_hz(0.05, 4.0)
        .iwls(0)
        .smooth_term(false)
        .build()
        .unwrap()
        .fit(&u, &y, 0.01)
        .unwrap_err();
    assert!(
        err.to_string().contains("regressor column is zero"),
        "{err}"
    );
}
