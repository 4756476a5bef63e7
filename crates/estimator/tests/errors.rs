//! Every reject branch of the estimator, with the message it gives.

use ltvid_estimator::{
    Coefficient, EstimatorError, HYPER_RANGE, LtvEstimator, MAX_IWLS_ITERATIONS,
    MAX_NOISE_WINDOW_BINS, MAX_ORDER, MAX_TRANSIENT_TERMS,
};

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
            .and_then(|e| e.fit(&u, &y, 0.01))
    };
    let err = fit(0.05, 60.0).unwrap_err();
    assert!(err.to_string().contains("exceeds Nyquist 50 Hz"), "{err}");
    // Refused by the builder, before any record (`a_band_that_is_not_a_band...`).
    for (lo, hi, reason) in [(4.0, 1.0, "below the upper edge"), (0.0, 1.0, "above 0 Hz")] {
        let err = fit(lo, hi).unwrap_err().to_string();
        assert!(err.contains(reason), "{err}");
    }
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
        .varying([Coefficient::a(3)])
        .band_hz(0.1, 1.0)
        .build()
        .unwrap_err();
    assert!(
        err.to_string().contains("unknown coefficient `a3`"),
        "{err}"
    );
    assert!(err.to_string().contains("a0, a1, a2, b0"), "{err}");
    // Names are parsed once, at the boundary (an experiment file, Python): a bad one is
    // an error naming it, before any builder.
    for bad in ["x1", "a", "a-1", "b0x", ""] {
        let err = Coefficient::try_from(bad).unwrap_err().to_string();
        assert!(
            err.contains(&format!("`{bad}` is not a coefficient name")),
            "{err}"
        );
    }
    assert_eq!(Coefficient::try_from("a12").unwrap(), Coefficient::a(12));
    assert_eq!("b3".parse::<Coefficient>().unwrap(), Coefficient::b(3));
    assert_eq!(Coefficient::b(3).to_string(), "b3");
    assert!(
        LtvEstimator::builder()
            .fixed(Coefficient::b(1))
            .band_hz(0.1, 1.0)
            .build()
            .is_err()
    );
    let err = LtvEstimator::builder()
        .varying([Coefficient::b(0)])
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
            .varying([Coefficient::a(0)])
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
        .fixed(Coefficient::a(0))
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
        .varying([Coefficient::a(0)])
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
    let err = build(LtvEstimator::builder().varying([
        Coefficient::a(0),
        Coefficient::a(1),
        Coefficient::a(0),
    ]));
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
        (
            "noise_window_bins",
            LtvEstimator::builder().noise_window_bins(0),
        ),
    ] {
        match build(builder) {
            EstimatorError::NotPositive { what: named, .. } => assert_eq!(named, what),
            other => panic!("{what}: {other}"),
        }
    }
    let err = build(LtvEstimator::builder().noise_window_bins(MAX_NOISE_WINDOW_BINS + 1));
    assert!(
        matches!(
            err,
            EstimatorError::TooLarge {
                what: "noise_window_bins",
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn a_band_that_is_not_a_band_is_refused_at_build() {
    for (f_min, f_max, reason) in [
        (4.0, 1.0, "below the upper edge"),
        (0.0, 1.0, "above 0 Hz"),
        (-1.0, 1.0, "above 0 Hz"),
        (1.0, f64::INFINITY, "finite"),
        (f64::NAN, 1.0, "finite"),
        (1.0, 1.0, "below the upper edge"),
    ] {
        let err = LtvEstimator::builder()
            .band_hz(f_min, f_max)
            .build()
            .unwrap_err()
            .to_string();
        assert!(err.contains(reason), "[{f_min}, {f_max}]: {err}");
    }
}

/// The accepted side of every limit: each setting at its bound builds, and fits.
#[test]
fn every_setting_at_its_limit_builds() {
    let band = |b: ltvid_estimator::LtvEstimatorBuilder| b.band_hz(0.05, 4.0).build();
    for (what, builder) in [
        ("iwls", LtvEstimator::builder().iwls(MAX_IWLS_ITERATIONS)),
        ("iwls 0", LtvEstimator::builder().iwls(0)),
        ("na", LtvEstimator::builder().orders(MAX_ORDER, 0)),
        ("nb", LtvEstimator::builder().orders(2, MAX_ORDER)),
        (
            "transient_terms",
            LtvEstimator::builder().transient_terms(MAX_TRANSIENT_TERMS),
        ),
        (
            "transient_terms 0",
            LtvEstimator::builder().transient_terms(0),
        ),
        (
            "noise_window_bins 1",
            LtvEstimator::builder().noise_window_bins(1),
        ),
        (
            "noise_window_bins",
            LtvEstimator::builder().noise_window_bins(MAX_NOISE_WINDOW_BINS),
        ),
        (
            "length_scale_s low",
            LtvEstimator::builder().length_scale_s(HYPER_RANGE[0]),
        ),
        (
            "length_scale_s high",
            LtvEstimator::builder().length_scale_s(HYPER_RANGE[1]),
        ),
        (
            "prior_std low",
            LtvEstimator::builder().prior_std(HYPER_RANGE[0]),
        ),
        (
            "prior_std high",
            LtvEstimator::builder().prior_std(HYPER_RANGE[1]),
        ),
        ("basis_count 1", LtvEstimator::builder().basis_count(1)),
        ("fixed default", LtvEstimator::builder().fixed(None)),
    ] {
        if let Err(e) = band(builder) {
            panic!("{what}: {e}");
        }
    }
    // And a narrow but valid band builds.
    assert!(
        LtvEstimator::builder()
            .band_hz(1.0, 1.0 + 1e-9)
            .build()
            .is_ok()
    );
    // The accepted noise window is used: IWLS with the narrowest one runs (a first-order
    // low-pass of a broadband input).
    let u: Vec<f64> = (0..2000)
        .map(|i| {
            (0..40)
                .map(|k| (0.013 * (k * k + 1) as f64 * i as f64).sin())
                .sum()
        })
        .collect();
    let mut y = vec![0.0; u.len()];
    for i in 1..u.len() {
        y[i] = 0.95 * y[i - 1] + 0.05 * u[i - 1];
    }
    let fit = LtvEstimator::builder()
        .orders(1, 0)
        .band_hz(0.05, 4.0)
        .iwls(3)
        .noise_window_bins(1)
        .build()
        .unwrap()
        .fit(&u, &y, 0.01);
    assert!(fit.is_ok(), "{:?}", fit.err());
}
