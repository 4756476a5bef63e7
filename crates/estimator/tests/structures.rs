//! Model structures beyond the paper's `orders(2, 0)` with `b0` fixed, each against an exact
//! LTV truth simulated by `ltvid_sim::simulate_general_ltv` (noiseless, open loop, 400 s at
//! 20 Hz, a 150-line multisine in [0.02, 4] Hz). The goals are in `docs/benchmarks.md`
//! next to the measured values.

use std::f64::consts::PI;

use crate::common::{middle_rms, multisine};
use ltvid_estimator::{Coefficient, LtvEstimate, LtvEstimator};
use ltvid_signals::LineSelection;
use ltvid_sim::{CoefficientFn, GeneralLtv, simulate_general_ltv};

const N: usize = 8000;
const TS: f64 = 0.05;
const RECORD_S: f64 = N as f64 * TS;

/// A slow coefficient `mean + amplitude sin(2 pi t / T + phase)` over the record.
fn slow(mean: f64, amplitude: f64, phase: f64) -> impl Fn(f64) -> f64 + Sync + Copy {
    move |t| mean + amplitude * (2.0 * PI * t / RECORD_S + phase).sin()
}

fn constant(value: f64) -> CoefficientFn<'static> {
    Box::new(move |_| value)
}

/// `(u, y)` of the exact ODE.
fn record(a: Vec<CoefficientFn<'static>>, b: Vec<CoefficientFn<'static>>) -> (Vec<f64>, Vec<f64>) {
    let ms = multisine(
        100.0,
        [0.02, 4.0],
        1.0,
        LineSelection::Random,
        Some(150),
        11,
    );
    simulate_general_ltv(&GeneralLtv { a, b }, &ms, N, TS, 4).unwrap()
}

fn fit(
    orders: (usize, usize),
    fixed: Coefficient,
    varying: &[Coefficient],
    (u, y): &(Vec<f64>, Vec<f64>),
) -> LtvEstimate {
    LtvEstimator::builder()
        .orders(orders.0, orders.1)
        .fixed(fixed)
        .varying(varying.iter().copied())
        .band_hz(0.02, 4.0)
        .length_scale_s(80.0)
        .build()
        .unwrap()
        .fit(u, y, TS)
        .unwrap()
}

/// RMS error of a varying coefficient over the middle 80 %, relative to its largest value.
fn trajectory_error(estimate: &LtvEstimate, name: Coefficient, truth: impl Fn(f64) -> f64) -> f64 {
    let scale = (0..N)
        .map(|i| truth(i as f64 * TS).abs())
        .fold(0.0, f64::max);
    middle_rms(
        N,
        TS,
        scale,
        |t| estimate.coefficient(name, t).unwrap(),
        truth,
    )
}

fn relative_error(estimate: &LtvEstimate, name: Coefficient, truth: f64) -> f64 {
    (estimate.coefficient(name, 0.0).unwrap() - truth).abs() / truth.abs()
}

#[test]
fn an_impedance_like_first_order_model_with_a_varying_input_coefficient() {
    // a1 v' + a0(t) v = b1 i' + b0(t) i, b1 = 1 fixed: the battery and circuit structure.
    let (a0, b0) = (slow(2.0, 0.5, 0.0), slow(1.5, 0.4, 1.0));
    let data = record(
        vec![Box::new(a0), constant(0.5)],
        vec![Box::new(b0), constant(1.0)],
    );
    let estimate = fit(
        (1, 1),
        Coefficient::b(1),
        &[Coefficient::a(0), Coefficient::b(0)],
        &data,
    );
    let errors = [
        relative_error(&estimate, Coefficient::a(1), 0.5),
        trajectory_error(&estimate, Coefficient::a(0), a0),
        trajectory_error(&estimate, Coefficient::b(0), b0),
    ];
    println!(
        "nb = 1: a1 {:.2e}, a0(t) {:.2e}, b0(t) {:.2e}",
        errors[0], errors[1], errors[2]
    );
    assert!(
        errors[0] < 2e-5 && errors[1] < 2e-4 && errors[2] < 2e-4,
        "{errors:?}"
    );
    // The sampled coefficients (the simulation's operator) equal the pointwise ones: varying
    // a0 and b0, constant a1, fixed b1, up to the second derivative.
    for name in estimate.coefficients() {
        for order in 0..3 {
            let sampled = estimate.sampled_coefficient(name, order).unwrap();
            assert_eq!(sampled.len(), N);
            let scale = sampled.iter().fold(1e-300f64, |m, v| m.max(v.abs()));
            for i in (0..N).step_by(397) {
                let pointwise = estimate
                    .coefficient_derivative(name, i as f64 * TS, order)
                    .unwrap();
                assert!(
                    (sampled[i] - pointwise).abs() <= 1e-12 * scale.max(1.0),
                    "{name}^({order}) at sample {i}: {} against {pointwise}",
                    sampled[i]
                );
            }
        }
    }
}

#[test]
fn a_monic_output_with_a_free_varying_input_gain() {
    // y'' + a1 y' + a0(t) y = b0(t) u with a2 = 1 fixed.
    let (a0, b0) = (slow(4.0, 1.0, 0.0), slow(2.0, 0.5, 2.0));
    let data = record(
        vec![Box::new(a0), constant(0.8), constant(1.0)],
        vec![Box::new(b0)],
    );
    let estimate = fit(
        (2, 0),
        Coefficient::a(2),
        &[Coefficient::a(0), Coefficient::b(0)],
        &data,
    );
    let errors = [
        relative_error(&estimate, Coefficient::a(1), 0.8),
        trajectory_error(&estimate, Coefficient::a(0), a0),
        trajectory_error(&estimate, Coefficient::b(0), b0),
    ];
    println!(
        "monic: a1 {:.2e}, a0(t) {:.2e}, b0(t) {:.2e}",
        errors[0], errors[1], errors[2]
    );
    assert!(
        errors[0] < 2e-5 && errors[1] < 2e-4 && errors[2] < 2e-4,
        "{errors:?}"
    );
}

#[test]
fn a_first_order_output() {
    // a1 y' + a0(t) y = u.
    let a0 = slow(2.0, 0.5, 0.5);
    let data = record(vec![Box::new(a0), constant(0.5)], vec![constant(1.0)]);
    let estimate = fit((1, 0), Coefficient::b(0), &[Coefficient::a(0)], &data);
    let errors = [
        relative_error(&estimate, Coefficient::a(1), 0.5),
        trajectory_error(&estimate, Coefficient::a(0), a0),
    ];
    println!("na = 1: a1 {:.2e}, a0(t) {:.2e}", errors[0], errors[1]);
    assert!(errors[0] < 2e-5 && errors[1] < 2e-4, "{errors:?}");
}

#[test]
fn a_third_order_output() {
    // y''' + 3 y'' + 3.5 y' + a0(t) y = u, stable for a0 in (0, 10.5).
    let a0 = slow(1.5, 0.3, 0.0);
    let data = record(
        vec![Box::new(a0), constant(3.5), constant(3.0), constant(1.0)],
        vec![constant(1.0)],
    );
    let estimate = fit((3, 0), Coefficient::b(0), &[Coefficient::a(0)], &data);
    let errors = [
        relative_error(&estimate, Coefficient::a(3), 1.0),
        relative_error(&estimate, Coefficient::a(2), 3.0),
        relative_error(&estimate, Coefficient::a(1), 3.5),
        trajectory_error(&estimate, Coefficient::a(0), a0),
    ];
    println!(
        "na = 3: a3 {:.2e}, a2 {:.2e}, a1 {:.2e}, a0(t) {:.2e}",
        errors[0], errors[1], errors[2], errors[3]
    );
    assert!(
        errors[..3].iter().all(|e| *e < 2e-5) && errors[3] < 2e-4,
        "{errors:?}"
    );
}

#[test]
fn with_input_dynamics_the_default_normalisation_is_a_monic_output() {
    // nb >= 1 without `fixed`: a1 = 1 is fixed (not b0), and B/A is the truth's.
    let (a0, b0) = (slow(2.0, 0.5, 0.0), slow(1.5, 0.4, 1.0));
    let data = record(
        vec![Box::new(a0), constant(0.5)],
        vec![Box::new(b0), constant(1.0)],
    );
    let estimate = LtvEstimator::builder()
        .orders(1, 1)
        .varying([Coefficient::a(0), Coefficient::b(0)])
        .band_hz(0.02, 4.0)
        .length_scale_s(80.0)
        .build()
        .unwrap()
        .fit(&data.0, &data.1, TS)
        .unwrap();
    assert_eq!(estimate.fixed(), Coefficient::a(1));
    for t in [100.0, 200.0, 300.0] {
        // B/A at s = j: (j + b0) / (0.5 j + a0).
        let s = num_complex::Complex64::new(0.0, 1.0);
        let c = |name: Coefficient| estimate.coefficient(name, t).unwrap();
        let ours = (c(Coefficient::b(1)) * s + c(Coefficient::b(0)))
            / (c(Coefficient::a(1)) * s + c(Coefficient::a(0)));
        let truth = (s + b0(t)) / (0.5 * s + a0(t));
        assert!(
            (ours - truth).norm() < 1e-4 * truth.norm(),
            "{ours} vs {truth}"
        );
    }
}

#[test]
fn projected_covariance_agrees_with_the_pointwise_std() {
    // a1 y' + a0(t) y = u with a0 varying: the covariance of linear functionals of the
    // trajectory against the pointwise posterior std (a naive oracle).
    let a0 = slow(2.0, 0.5, 0.5);
    let data = record(vec![Box::new(a0), constant(0.5)], vec![constant(1.0)]);
    let estimate = fit((1, 0), Coefficient::b(0), &[Coefficient::a(0)], &data);
    let times = [40.0, 200.0, 360.0];
    let identity: Vec<Vec<f64>> = (0..3)
        .map(|i| (0..3).map(|j| if i == j { 1.0 } else { 0.0 }).collect())
        .collect();
    let cov = estimate
        .projected_covariance(Coefficient::a(0), &times, &identity)
        .unwrap();
    for (i, t) in times.iter().enumerate() {
        let std = estimate.coefficient_std(Coefficient::a(0), *t).unwrap();
        assert!((cov[i][i] - std * std).abs() <= 1e-12 * std * std, "{i}");
        for j in 0..3 {
            let scale = (cov[i][i] * cov[j][j]).sqrt();
            assert!(
                (cov[i][j] - cov[j][i]).abs() <= 1e-6 * scale,
                "{i} {j}: {} {} {scale}",
                cov[i][j],
                cov[j][i]
            );
        }
    }
    // Linear: the variance of 2 a0(t1) - a0(t2) from the same covariance.
    let combined = estimate
        .projected_covariance(Coefficient::a(0), &times, &[vec![2.0, -1.0, 0.0]])
        .unwrap()[0][0];
    // (the posterior covariance of a noiseless fit is symmetric to about 1e-7 only)
    let expected = 4.0 * cov[0][0] + cov[1][1] - 2.0 * (cov[0][1] + cov[1][0]);
    assert!(
        (combined - expected).abs() <= 1e-6 * expected.abs(),
        "{combined} {expected}"
    );
    // The fixed coefficient has none; a row of the wrong length is an error.
    assert_eq!(
        estimate
            .projected_covariance(Coefficient::b(0), &times, &identity)
            .unwrap(),
        vec![vec![0.0; 3]; 3]
    );
    assert!(
        estimate
            .projected_covariance(Coefficient::a(0), &times, &[vec![1.0]])
            .is_err()
    );
}
