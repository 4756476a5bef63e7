//! The frozen response `B/A` of an estimate against the exact one of the simulated truth.

use std::f64::consts::PI;

use ltvid_analysis::frozen_response;
use ltvid_estimator::{Coefficient, LtvEstimator};
use ltvid_signals::MultisineSpec;
use ltvid_sim::{GeneralLtv, simulate_general_ltv};
use num_complex::Complex64;

#[test]
fn the_frozen_response_is_b_over_a_of_the_truth_with_small_std() {
    // a1 v' + a0(t) v = b1 i' + b0(t) i, b1 = 1 fixed, 400 s at 20 Hz, noiseless.
    let (n, ts) = (8000, 0.05);
    let a0 = |t: f64| 2.0 + 0.5 * (2.0 * PI * t / 400.0).sin();
    let b0 = |t: f64| 1.5 + 0.4 * (2.0 * PI * t / 400.0 + 1.0).sin();
    let mut spec = MultisineSpec::new(100.0, [0.02, 4.0], 1.0);
    spec.lines = Some(150);
    spec.sample_rate_hz = 40.0;
    let ode = GeneralLtv {
        a: vec![Box::new(a0), Box::new(|_| 0.5)],
        b: vec![Box::new(b0), Box::new(|_| 1.0)],
    };
    let (u, y) = simulate_general_ltv(&ode, &spec.design().unwrap(), n, ts, 4).unwrap();
    let estimate = LtvEstimator::builder()
        .orders(1, 1)
        .fixed(Coefficient::b(1))
        .varying([Coefficient::a(0), Coefficient::b(0)])
        .band_hz(0.02, 4.0)
        .length_scale_s(80.0)
        .build()
        .unwrap()
        .fit(&u, &y, ts)
        .unwrap();
    let times = [100.0, 200.0, 300.0];
    let freqs = [0.05, 0.3, 2.0];
    for sign in [1.0, -1.0] {
        let values = frozen_response(&estimate, &times, &freqs, sign).unwrap();
        assert_eq!(values.len(), 9);
        for v in &values {
            let s = Complex64::new(0.0, 2.0 * PI * v.f_hz);
            let truth = sign * (s + b0(v.t_s)) / (0.5 * s + a0(v.t_s));
            let error = (v.value - truth).norm() / truth.norm();
            assert!(
                error < 1e-4,
                "t {} f {}: {} vs {truth}",
                v.t_s,
                v.f_hz,
                v.value
            );
            // Noiseless data: the posterior std is tiny against the value, but positive.
            assert!(v.std_re > 0.0 && v.std_re < 1e-3 * truth.norm(), "{v:?}");
        }
    }
    assert!(frozen_response(&estimate, &[], &freqs, 1.0).is_err());
    assert!(frozen_response(&estimate, &[f64::NAN], &freqs, 1.0).is_err());
}
