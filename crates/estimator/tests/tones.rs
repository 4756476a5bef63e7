//! An output tone the input does not explain (`LtvEstimatorBuilder::tones_hz`): fitted
//! beside the model it leaves an LTI system's coefficients exact and a fast-varying one's
//! within a tenth of the bias it gives when left out.

use std::f64::consts::PI;

use crate::common::{
    LtvOde, OPEN_LOOP_N, OPEN_LOOP_TS, middle_rms, multisine, open_loop_a0, simulate,
};
use ltvid_estimator::{Coefficient, LtvEstimator};
use ltvid_signals::LineSelection;

/// An output tone at 0.4537 Hz (between the record's bins 45 and 46) of `amplitude`.
fn with_tone(y: &[f64], amplitude: f64) -> Vec<f64> {
    y.iter()
        .enumerate()
        .map(|(i, v)| v + amplitude * (2.0 * PI * 0.4537 * i as f64 * OPEN_LOOP_TS + 0.4).sin())
        .collect()
}

fn fit_a0(u: &[f64], y: &[f64], varying: bool, tones: Vec<f64>) -> Vec<f64> {
    let mut builder = LtvEstimator::builder()
        .orders(2, 0)
        .band_hz(0.05, 10.0)
        .iwls(0)
        .tones_hz(tones);
    if varying {
        builder = builder.varying([Coefficient::a(0)]).length_scale_s(40.0);
    }
    let fit = builder.build().unwrap().fit(u, y, OPEN_LOOP_TS).unwrap();
    (0..OPEN_LOOP_N)
        .map(|i| {
            fit.coefficient(Coefficient::a(0), i as f64 * OPEN_LOOP_TS)
                .unwrap()
        })
        .collect()
}

#[test]
fn an_lti_systems_output_tone_fitted_beside_it_leaves_its_coefficients_exact() {
    let ms = multisine(100.0, [0.05, 10.0], 1.0, LineSelection::All, None, 21);
    let (a1, a0) = (|_t: f64| 2.0, |_t: f64| 100.0);
    let (u, y) = simulate(
        LtvOde {
            a2: 1.0,
            a1: &a1,
            a0: &a0,
            pid: None,
        },
        &ms,
        OPEN_LOOP_N,
        OPEN_LOOP_TS,
        8,
    );
    let y = with_tone(&y, 0.003);
    let with = fit_a0(&u, &y, false, vec![0.4537])[0];
    let without = fit_a0(&u, &y, false, Vec::new())[0];
    // Measured: 2.7e-6 relative fitted beside the model, 5.9 % left out.
    assert!((with / 100.0 - 1.0).abs() < 1e-5, "{with}");
    assert!((without / 100.0 - 1.0).abs() > 1e-3, "{without}");
}

#[test]
fn an_ltv_systems_output_tone_fitted_beside_it_takes_most_of_its_bias_away() {
    let (u, y) = crate::common::open_loop_record();
    let error = |a0: &[f64]| {
        let at = |t: f64| a0[((t / OPEN_LOOP_TS).round() as usize).min(OPEN_LOOP_N - 1)];
        middle_rms(OPEN_LOOP_N, OPEN_LOOP_TS, 130.0, at, open_loop_a0)
    };
    let clean = error(&fit_a0(&u, &y, true, Vec::new()));
    let y_tone = with_tone(&y, 0.003);
    let with = error(&fit_a0(&u, &y_tone, true, vec![0.4537]));
    let without = error(&fit_a0(&u, &y_tone, true, Vec::new()));
    // Measured: 8.4e-6 of the scale without a tone, 5.0e-2 with it left out, 3.2e-3 fitted
    // beside the model. Not back to 8.4e-6: here a0 moves by 30 % over 1.25 cycles of the
    // record, and the tone's equation term a0(t) r(t) with it, faster than the tone's three
    // Legendre modulators follow (narrow on purpose: they leave the lines to the model).
    assert!(clean < 1e-4, "{clean}");
    assert!(with < 5e-3, "{with}");
    assert!(without > 10.0 * with, "{without} against {with}");
}

#[test]
fn a_tone_frequency_that_is_not_positive_is_refused_by_name() {
    for bad in [0.0, -0.3, f64::NAN] {
        let error = LtvEstimator::builder()
            .band_hz(0.05, 10.0)
            .tones_hz(vec![0.2, bad])
            .build()
            .unwrap_err();
        assert!(error.to_string().contains("tone frequency"), "{error}");
    }
}

#[test]
fn more_tones_than_the_limit_are_refused_by_name() {
    let many: Vec<f64> = (0..=ltvid_estimator::MAX_TONES)
        .map(|m| 0.1 + 0.1 * m as f64)
        .collect();
    let error = LtvEstimator::builder()
        .band_hz(0.05, 10.0)
        .tones_hz(many)
        .build()
        .unwrap_err();
    assert!(error.to_string().contains("tones_hz"), "{error}");
}
