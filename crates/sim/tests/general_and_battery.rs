//! The exact LTV simulator of any orders against a closed form, and the battery stand-in's
//! frozen impedance against a small-signal simulation.

use std::f64::consts::PI;

#[test]
fn the_general_ltv_simulator_matches_the_closed_form_of_a_first_order_system() {
    // a1 y' + a0 y = b1 u' + b0 u from rest, constant coefficients: the response to each line
    // A cos(w t + phi) is Re(A e^{j(w t + phi)} H(jw)), H = (b1 jw + b0)/(a1 jw + a0), plus
    // C e^{-a0 t / a1} with C fixed by y(0) = 0. RK4 error falls 16-fold per halved step.
    use num_complex::Complex64;
    let mut spec = ltvid_signals::MultisineSpec::new(10.0, [0.1, 2.0], 1.0);
    spec.lines = Some(5);
    spec.sample_rate_hz = 20.0;
    let ms = spec.design().unwrap();
    let (a1, a0, b1, b0) = (0.5, 2.0, 0.3, 1.5);
    let exact = |t: f64| {
        let mut y = 0.0;
        let mut y0 = 0.0;
        for l in ms.lines() {
            let w = 2.0 * std::f64::consts::PI * l.f_hz;
            let h = Complex64::new(b0, b1 * w) / Complex64::new(a0, a1 * w);
            let phasor = Complex64::from_polar(l.amplitude, l.phase_rad) * h;
            y += (phasor * Complex64::from_polar(1.0, w * t)).re;
            y0 += phasor.re;
        }
        y - y0 * (-a0 * t / a1).exp()
    };
    let ode = ltvid_sim::GeneralLtv {
        a: vec![Box::new(move |_| a0), Box::new(move |_| a1)],
        b: vec![Box::new(move |_| b0), Box::new(move |_| b1)],
    };
    let error = |steps: usize| {
        let (u, y) = ltvid_sim::simulate_general_ltv(&ode, &ms, 400, 0.05, steps).unwrap();
        assert!((u[37] - ms.value(37.0 * 0.05)).abs() < 1e-12);
        y.iter()
            .enumerate()
            .map(|(i, v)| (v - exact(i as f64 * 0.05)).abs())
            .fold(0.0, f64::max)
    };
    let (coarse, fine) = (error(2), error(4));
    assert!(fine < 1e-6, "error {fine}");
    let ratio = coarse / fine;
    assert!((12.0..20.0).contains(&ratio), "RK4 order: ratio {ratio}");
}

#[test]
fn the_battery_frozen_impedance_matches_a_small_signal_simulation() {
    // The DC run and the run with a small multisine differ by the small-signal response:
    // over one period late in the discharge (the slow branches' start-up transients gone),
    // -DFT(v - v_dc) / DFT(i - i_dc) at the lines is the frozen impedance there.
    use ltvid_sim::BatteryExperiment;
    let mut spec = ltvid_signals::MultisineSpec::new(20.0, [0.1, 2.0], 0.15);
    spec.lines = Some(30);
    spec.sample_rate_hz = 20.0;
    let mut e = BatteryExperiment::new(spec);
    e.duration_s = 1600.0;
    let rec = e.simulate().unwrap();
    let mut dc_only = e.clone();
    dc_only.multisine.rms = 1e-12;
    let dc = dc_only.simulate().unwrap();
    let ms = {
        let mut s = e.multisine.clone();
        s.seed = e.seed;
        s.design().unwrap()
    };
    let per = 400; // one 20-s period at 20 Hz
    for start in [20_000usize, 31_000] {
        let window = start..start + per;
        let dv: Vec<f64> = window
            .clone()
            .map(|i| rec.voltage[i] - dc.voltage[i])
            .collect();
        let di: Vec<f64> = window
            .clone()
            .map(|i| rec.current[i] - dc.current[i])
            .collect();
        let dft = |x: &[f64], k: usize| -> num_complex::Complex64 {
            x.iter()
                .enumerate()
                .map(|(n, v)| {
                    num_complex::Complex64::from_polar(*v, -2.0 * PI * (k * n) as f64 / per as f64)
                })
                .sum()
        };
        let lines: Vec<f64> = ms.lines().iter().map(|l| l.f_hz).collect();
        let truth = rec.frozen_impedance(start + per / 2, &lines).unwrap();
        let mut errors: Vec<f64> = ms
            .harmonics()
            .iter()
            .zip(&truth)
            .map(|(k, z)| {
                let measured = -dft(&dv, *k) / dft(&di, *k);
                (measured - z).norm() / z.norm()
            })
            .collect();
        errors.sort_by(f64::total_cmp);
        let (median, worst) = (errors[errors.len() / 2], errors[errors.len() - 1]);
        println!(
            "battery at SOC {:.3}: |Z| {:.4}..{:.4} ohm, small-signal error median {median:.2e}, max {worst:.2e}",
            rec.soc_slow[start],
            truth.iter().map(|z| z.norm()).fold(f64::INFINITY, f64::min),
            truth.iter().map(|z| z.norm()).fold(0.0, f64::max)
        );
        // Measured: median 1.9e-4 and 2.4e-4, max 4.9e-4 and 6.5e-4.
        assert!(
            median < 2e-3 && worst < 5e-3,
            "median {median}, max {worst}"
        );
    }
}

/// The open-circuit voltage's ripple (`ocv_ripple_v`, `ocv_ripple_period_soc`): the
/// voltage moves by `A sin(2 pi z / dz)`, and the slope the frozen impedance takes is the
/// ripple's derivative too (central differences).
#[test]
fn the_ocv_ripple_adds_its_sine_and_its_slope() {
    let plain = ltvid_sim::BatteryCell::default();
    let rippled = ltvid_sim::BatteryCell {
        ocv_ripple_v: 2e-4,
        ocv_ripple_period_soc: 0.02,
        ..plain
    };
    rippled.validate().unwrap();
    for z in [0.2, 0.505, 0.83] {
        let added = rippled.ocv(z).0 - plain.ocv(z).0;
        let expected = 2e-4 * (std::f64::consts::TAU * z / 0.02).sin();
        assert!((added - expected).abs() < 1e-15, "{added} {expected}");
        let h = 1e-6;
        let numeric = (rippled.ocv(z + h).0 - rippled.ocv(z - h).0) / (2.0 * h);
        assert!((numeric - rippled.ocv(z).1).abs() < 1e-5, "{numeric}");
    }
    let negative = ltvid_sim::BatteryCell {
        ocv_ripple_v: -1e-4,
        ..plain
    };
    assert!(negative.validate().is_err());
}
