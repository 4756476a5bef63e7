//! The controller's estimate from a closed-loop record (`estimate_digital_pid`), against
//! the digital PID that made the record (`ltvid_sim::simulate_ltv_digital`).

use crate::common::digital_closed_loop_record;
use ltvid_estimator::{Controller, estimate_digital_pid};

#[test]
fn the_digital_pid_is_recovered_from_reference_input_and_noisy_output() {
    let rec = digital_closed_loop_record(20_000, 6e-3, 9);
    let fit = estimate_digital_pid(&rec.r, &rec.u, &rec.y, 0.01, 50.0).unwrap();
    println!("{fit:?}");
    let Controller::DigitalPid {
        p,
        i,
        d,
        derivative_filter_hz,
        delay_samples,
    } = fit.controller
    else {
        panic!("a digital PID");
    };
    // u = C (r - y_meas) holds exactly (the noise is inside e): the gains come back to
    // rounding (measured: gains within 1e-8, relative residual 5.8e-12).
    assert_eq!(delay_samples, 1);
    assert!(
        (derivative_filter_hz / 20.0 - 1.0).abs() < 0.025,
        "{derivative_filter_hz}"
    );
    assert!((p - 300.0).abs() < 3.0, "p {p}");
    assert!((i - 20.0).abs() < 0.2, "i {i}");
    assert!((d - 10.0).abs() < 0.3, "d {d}");
    // A record that is not under this law (u unrelated to r - y) has a large residual.
    let shuffled: Vec<f64> = rec.u.iter().rev().copied().collect();
    let bad = estimate_digital_pid(&rec.r, &shuffled, &rec.y, 0.01, 50.0).unwrap();
    assert!(bad.relative_residual > 0.5, "{bad:?}");
    assert!(fit.relative_residual < 1e-6, "{fit:?}");
}

#[test]
fn bad_controller_inputs_are_named() {
    let r = vec![0.0; 100];
    let err = estimate_digital_pid(&r, &r[..50], &r, 0.01, 50.0).unwrap_err();
    assert!(err.to_string().contains("lengths differ"), "{err}");
    let mut y = vec![0.0; 100];
    y[7] = f64::NAN;
    let err = estimate_digital_pid(&r, &r, &y, 0.01, 50.0).unwrap_err();
    assert!(err.to_string().contains("sample 7"), "{err}");
    let err = estimate_digital_pid(&r, &r, &r, 0.01, 50.0).unwrap_err();
    assert!(err.to_string().contains("input is zero"), "{err}");
}
