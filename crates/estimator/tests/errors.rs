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
    for (l, s, named) in [
        (0.0, 1.0, "length_scale_s"),
        (-5.0, 1.0, "length_scale_s"),
        (10.0, 0.0, "prior_std"),
        (10.0, f64::NAN, "prior_std"),
    ] {
        let err = LtvEstimator::builder()
            .varying(["a0"])
            .band_hz(0.1, 1.0)
            .length_scale_s(l)
            .prior_std(s)
            .build()
            .unwrap_err();
        assert!(
            matches!(err, EstimatorError::NotPositive { what, .. } if what == named),
            "{err}"
        );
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

#[test]
fn a_tiny_length_scale_is_refused_before_the_columns_are_built() {
    // 100 s at 100 Hz, a0 varying with a 0.01-s length scale: thousands of basis functions.
    let (u, y) = data(10_000);
    let start = std::time::Instant::now();
    let err = LtvEstimator::builder()
        .band_hz(0.05, 4.0)
        .varying(["a0"])
        .length_scale_s(0.01)
        .build()
        .unwrap()
        .fit(&u, &y, 0.01)
        .unwrap_err();
    match &err {
        EstimatorError::BasisTooLarge {
            length_scale_s,
            basis_count,
            equations,
            unknowns,
        } => {
            assert_eq!(*length_scale_s, 0.01);
            assert!(*basis_count > 1000 && unknowns > equations, "{err}");
        }
        other => panic!("{other}"),
    }
    assert!(
        err.to_string().contains("the length scale 0.01 s needs"),
        "{err}"
    );
    // Refused from the count, not after assembling (which takes tens of seconds).
    assert!(start.elapsed().as_secs_f64() < 2.0);
}

#[test]
fn builder_limits_name_the_setting() {
    let build = |b: ltvid_estimator::LtvEstimatorBuilder| b.band_hz(0.05, 4.0).build().unwrap_err();
    let err = build(LtvEstimator::builder().iwls(101));
    assert_eq!(
        err,
        EstimatorError::TooLarge {
            what: "iwls_iterations",
            value: 101,
            limit: 100
        }
    );
    let err = build(LtvEstimator::builder().orders(21, 0));
    assert_eq!(
        err,
        EstimatorError::TooLarge {
            what: "na",
            value: 21,
            limit: 20
        }
    );
    let err = build(LtvEstimator::builder().transient_terms(51));
    assert_eq!(
        err,
        EstimatorError::TooLarge {
            what: "transient_terms",
            value: 51,
            limit: 50
        }
    );
    let err = build(LtvEstimator::builder().prior_std(1e300));
    assert!(
        matches!(
            err,
            EstimatorError::OutOfRange {
                what: "prior_std",
                ..
            }
        ),
        "{err}"
    );
    let err = build(LtvEstimator::builder().length_scale_s(1e-200));
    assert!(
        matches!(
            err,
            EstimatorError::OutOfRange {
                what: "length_scale_s",
                ..
            }
        ),
        "{err}"
    );
    let err = build(LtvEstimator::builder().varying(["a0", "a1", "a0"]));
    assert_eq!(err, EstimatorError::DuplicateVarying("a0".into()));
    for (what, builder) in [
        ("tolerance", LtvEstimator::builder().tolerance(0.0)),
        (
            "padding_factor",
            LtvEstimator::builder().padding_factor(-1.0),
        ),
        ("basis_count", LtvEstimator::builder().basis_count(0)),
        (
            "length_scale_s",
            LtvEstimator::builder().length_scale_s(f64::NAN),
        ),
        ("prior_std", LtvEstimator::builder().prior_std(-2.0)),
    ] {
        match build(builder) {
            EstimatorError::NotPositive { what: named, .. } => assert_eq!(named, what),
            other => panic!("{what}: {other}"),
        }
    }
}
