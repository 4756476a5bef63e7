//! The simulator against independent truths: RK4's order, energy conservation, the steady
//! start, the plant and PID equations, determinism, the joint's stability over the turn.

use std::f64::consts::PI;

use ltvid_signals::PhaseMethod;
use ltvid_sim::{
    DigitalPid, Experiment, JointExperiment, JointPlant, Noise, PendulumExperiment, PendulumPid,
    PidKind, Setpoint, SimError, joint_frozen_loop_poles,
};
use nalgebra::Vector2;
use ode_solvers::{Rk4, System};

fn quick_pendulum() -> PendulumExperiment {
    let mut e = PendulumExperiment::default();
    e.multisine.phases = PhaseMethod::Schroeder;
    e
}

struct DampedOscillator {
    zeta: f64,
    w0: f64,
}

impl System<f64, Vector2<f64>> for DampedOscillator {
    fn system(&self, _t: f64, y: &Vector2<f64>, dy: &mut Vector2<f64>) {
        dy[0] = y[1];
        dy[1] = -2.0 * self.zeta * self.w0 * y[1] - self.w0 * self.w0 * y[0];
    }
}

#[test]
fn rk4_global_error_falls_sixteenfold_when_the_step_halves() {
    let (zeta, w0) = (0.1, 2.0);
    let wd = w0 * (1.0f64 - zeta * zeta).sqrt();
    let exact = |t: f64| {
        // x(0) = 1, x'(0) = 0.
        (-zeta * w0 * t).exp() * ((wd * t).cos() + zeta * w0 / wd * (wd * t).sin())
    };
    let error = |h: f64| {
        let mut s = Rk4::new(
            DampedOscillator { zeta, w0 },
            0.0,
            Vector2::new(1.0, 0.0),
            10.0,
            h,
        );
        s.integrate().unwrap();
        let (t, y) = s.results().get();
        t.iter()
            .zip(y)
            .map(|(t, y)| (y[0] - exact(*t)).abs())
            .fold(0.0, f64::max)
    };
    let (e1, e2, e3) = (error(0.05), error(0.025), error(0.0125));
    // Order 4: ratio 2^4 = 16, within 10 % while the error is far above rounding.
    for ratio in [e1 / e2, e2 / e3] {
        assert!(
            (ratio - 16.0).abs() < 1.6,
            "error ratio {ratio} ({e1}, {e2}, {e3})"
        );
    }
}

#[test]
fn frictionless_uncontrolled_pendulum_conserves_energy() {
    let mut e = quick_pendulum();
    e.plant.damping_n_s_per_m = 0.0;
    e.controller = PendulumPid {
        p: 0.0,
        i: 0.0,
        d: 0.0,
        ..PendulumPid::default()
    };
    e.setpoint = Setpoint::Constant { value_rad: 1.0 };
    e.multisine.rms = 1e-12; // no drive (the controller is off anyway)
    e.preroll_s = Some(0.0);
    e.duration_s = 100.0;
    let rec = e.simulate().unwrap();
    let (m, l, g) = (10.0, 1.0, 9.81);
    // Only the angle is recorded: start at rest, so E0 = -m g l cos(1) is all potential.
    // Energy conservation means the potential never exceeds E0 and returns to it at the
    // turning points (|theta| = 1 again).
    let e0 = -m * g * l * 1.0f64.cos();
    let worst_excess = (0..rec.y.len())
        .map(|i| -m * g * l * rec.y[i].cos() - e0)
        .fold(f64::MIN, f64::max);
    // RK4 at h = 2.5 ms on a 3 rad/s oscillation: energy drift ~ (w h)^4 ~ 1e-8 relative.
    assert!(
        worst_excess < 1e-6 * e0.abs(),
        "energy excess {worst_excess}"
    );
    let max_angle = rec.y.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    assert!((max_angle - 1.0).abs() < 1e-6, "amplitude {max_angle}");
}

#[test]
fn steady_start_matches_a_run_with_twice_the_preroll() {
    let mut e = quick_pendulum();
    e.multisine.rms = 1e-12; // r~ = 0 in effect
    let a = e.simulate().unwrap();
    e.preroll_s = Some(200.0);
    let b = e.simulate().unwrap();
    let worst =
        a.y.iter()
            .zip(&b.y)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
    assert!(worst < 1e-3, "steady start differs by {worst} rad");
}

#[test]
fn recorded_pendulum_signals_satisfy_plant_and_pid() {
    // Not the paper's values, so that a misplaced l (= 1 there) or m cannot pass.
    let (m, xi, l, g) = (3.0, 0.4, 0.7, 9.81);
    let (kp, ki, kd) = (200.0, 30.0, 8.0);
    let mut e = quick_pendulum();
    e.duration_s = 200.0;
    e.plant = ltvid_sim::PendulumPlant {
        mass_kg: m,
        damping_n_s_per_m: xi,
        length_m: l,
        gravity_m_per_s2: g,
    };
    e.controller.p = kp;
    e.controller.i = ki;
    e.controller.d = kd;
    let rec = e.simulate().unwrap();
    let ts = rec.ts;
    let n = rec.y.len();
    let u_rms = (rec.u.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    let d1 = |x: &[f64], i: usize| {
        (-x[i + 2] + 8.0 * x[i + 1] - 8.0 * x[i - 1] + x[i - 2]) / (12.0 * ts)
    };
    let d2 = |x: &[f64], i: usize| {
        (-x[i + 2] + 16.0 * x[i + 1] - 30.0 * x[i] + 16.0 * x[i - 1] - x[i - 2]) / (12.0 * ts * ts)
    };
    let mut worst = 0.0f64;
    for i in 2..n - 2 {
        let y = &rec.y;
        let residual = m * l * d2(y, i) + xi * l * d1(y, i) + m * g * y[i].sin() - rec.u[i];
        worst = worst.max(residual.abs());
    }
    // Difference error ~ ts^4 theta^(6) / 90: well below 1 % of RMS(u).
    assert!(
        worst < 0.01 * u_rms,
        "plant residual {worst} vs RMS(u) {u_rms}"
    );
    // The truth: a2 = m l, a1 = xi l, a0 = m g cos(theta_L).
    for i in (0..n).step_by(997) {
        let c = &rec.truth.coefficients;
        assert!((c[2][i] - m * l).abs() < 1e-12 && (c[1][i] - xi * l).abs() < 1e-12);
        assert!((c[0][i] - m * g * rec.truth.y_slow[i].cos()).abs() < 1e-9);
    }
    // The PID, term by term: u - P e - D e' - I int e is the integrator's start value, a
    // constant; each term varies far more than that residual, so a wrong or missing gain
    // fails. (e' from differences of e; int e by the trapezoid rule from the first sample.)
    let e_sig: Vec<f64> = rec.r.iter().zip(&rec.y).map(|(r, y)| r - y).collect();
    let mut integral = vec![0.0; n];
    for i in 1..n {
        integral[i] = integral[i - 1] + 0.5 * ts * (e_sig[i] + e_sig[i - 1]);
    }
    let std = |x: &[f64]| {
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / x.len() as f64).sqrt()
    };
    let range = 2..n - 2;
    let p_term: Vec<f64> = range.clone().map(|i| kp * e_sig[i]).collect();
    let i_term: Vec<f64> = range.clone().map(|i| ki * integral[i]).collect();
    let d_term: Vec<f64> = range.clone().map(|i| kd * d1(&e_sig, i)).collect();
    let residual: Vec<f64> = range
        .clone()
        .enumerate()
        .map(|(k, i)| rec.u[i] - p_term[k] - i_term[k] - d_term[k])
        .collect();
    let (rs, ps, is, ds) = (std(&residual), std(&p_term), std(&i_term), std(&d_term));
    println!("PID: residual std {rs:.3e}; P {ps:.3e}, I {is:.3e}, D {ds:.3e}");
    assert!(
        rs < 1e-3 * is.min(ps).min(ds),
        "residual {rs} vs P {ps}, I {is}, D {ds}"
    );
}

#[test]
fn same_seed_gives_bit_identical_records() {
    let mut e = quick_pendulum();
    e.duration_s = 50.0;
    e.noise = Noise {
        output_std: 1e-3,
        input_std: 0.1,
    };
    assert_eq!(e.simulate().unwrap(), e.simulate().unwrap());
    let mut j = JointExperiment::default();
    j.multisine.phases = PhaseMethod::Schroeder;
    j.duration_s = 10.0;
    j.noise.output_std = 1e-4;
    assert_eq!(j.simulate().unwrap(), j.simulate().unwrap());
}

#[test]
fn joint_loop_is_stable_at_every_angle_with_a_bandwidth_of_a_few_hz() {
    let plant = JointPlant::default();
    let pid = DigitalPid::default();
    let mut worst = 0.0f64;
    for i in 0..360 {
        let theta = i as f64 * PI / 180.0;
        for velocity in [0.0, 2.0 * PI / 200.0] {
            let poles = joint_frozen_loop_poles(&plant, &pid, 1000.0, theta, velocity);
            worst = worst.max(poles.iter().map(|p| p.norm()).fold(0.0, f64::max));
        }
    }
    assert!(worst < 1.0, "largest closed-loop pole modulus {worst}");
    // Dominant mode (excluding the integrator's slow real pole): a few Hz at theta = 0.
    let poles = joint_frozen_loop_poles(&plant, &pid, 1000.0, 0.0, 0.0);
    let fastest_slow = poles
        .iter()
        .filter(|p| p.im.abs() > 1e-9)
        .map(|p| p.ln().norm() * 1000.0 / (2.0 * PI))
        .fold(f64::INFINITY, f64::min);
    assert!(
        (1.0..20.0).contains(&fastest_slow),
        "oscillatory closed-loop mode at {fastest_slow} Hz"
    );
}

#[test]
fn joint_experiment_tracks_the_turn_and_reports_saturation() {
    let mut j = JointExperiment::default();
    j.multisine.phases = PhaseMethod::Schroeder;
    let rec = j.simulate().unwrap();
    assert_eq!(rec.y.len(), 200_000);
    let worst_tracking = rec
        .truth
        .y_slow
        .iter()
        .zip(&rec.t)
        .map(|(y, t)| (y - 2.0 * PI * t / 200.0).abs())
        .fold(0.0, f64::max);
    assert!(
        worst_tracking < 0.05,
        "slow trajectory lags by {worst_tracking} rad"
    );
    println!(
        "joint: saturated {:.4} %, max |theta' - theta_L'| = {:.3} rad/s (v_s = {})",
        100.0 * rec.diagnostics.saturated_fraction,
        rec.diagnostics.max_velocity_deviation_rad_per_s,
        rec.diagnostics.coulomb_velocity_rad_per_s
    );
    assert!(rec.diagnostics.saturated_fraction < 0.01);
    // Truth with the suggested defaults: a1 ~ 0.6 + 0.2 cos(theta_L), a2 = 0.25.
    for i in (0..rec.y.len()).step_by(10_000) {
        let th = rec.truth.y_slow[i];
        assert!((rec.truth.coefficients[1][i] - (0.6 + 0.2 * th.cos())).abs() < 0.01);
        assert_eq!(rec.truth.coefficients[2][i], 0.25);
    }
    // Arm up (theta = pi): one unstable real frozen pole.
    let up = rec.truth.y_slow.iter().position(|y| *y > PI).unwrap();
    let p = rec.truth.poles[up];
    assert!(p[0].re > 0.0 && p[0].im == 0.0 && p[1].re < 0.0, "{p:?}");
}

#[test]
fn bad_parameters_are_refused_with_their_key() {
    let mut e = quick_pendulum();
    e.plant.mass_kg = -1.0;
    let err = e.simulate().unwrap_err();
    assert!(err.to_string().contains("simulate.plant.mass_kg"), "{err}");
    let mut e = quick_pendulum();
    e.sample_rate_hz = 5.0;
    assert!(matches!(
        e.simulate(),
        Err(SimError::SampleRateTooLow { .. })
    ));
    let mut e = quick_pendulum();
    e.steps_per_sample = 0;
    assert_eq!(e.simulate().unwrap_err(), SimError::ZeroSteps);
    let mut e = quick_pendulum();
    e.duration_s = 0.0;
    assert!(matches!(
        e.simulate(),
        Err(SimError::NotPositive {
            what: "simulate.duration_s",
            ..
        })
    ));
    // The rate must be above twice the band edge (equal to it panicked in the tables), and
    // the period must be a whole number of samples (the joint rounded it silently).
    let mut j = JointExperiment::default();
    j.sample_rate_hz = 2.0 * j.multisine.band_hz[1];
    assert!(matches!(
        j.simulate(),
        Err(SimError::SampleRateTooLow { .. })
    ));
    let mut j = JointExperiment::default();
    j.multisine.period_s += 0.0004;
    assert!(
        matches!(j.simulate(), Err(SimError::PeriodOffGrid { .. })),
        "{:?}",
        j.simulate()
    );
    // A duration x rate that rounds to one sample or none.
    let mut e = quick_pendulum();
    e.duration_s = 0.01;
    assert!(
        e.simulate()
            .unwrap_err()
            .to_string()
            .contains("at least two samples")
    );
    let mut j = JointExperiment::default();
    j.controller.ki = -500.0;
    let err = j.simulate().unwrap_err();
    assert!(err.to_string().contains("simulate.controller.ki"), "{err}");
    // A digitally unstable loop (gain far beyond what the 1 ms delay allows, no
    // saturation): the state explodes and the error names the time, no NaN is written.
    let mut j = JointExperiment::default();
    j.multisine.phases = PhaseMethod::Schroeder;
    j.controller.kp = 1e5;
    j.plant.saturation_v = 1e12;
    match Experiment::RrrJoint(j).simulate().unwrap_err() {
        SimError::Diverged { t_s } => assert!(t_s > -20.0 && t_s < 0.0, "diverged at {t_s}"),
        other => panic!("expected divergence, got {other}"),
    }
    // The experiment parses from TOML with unknown keys refused.
    let parsed: Result<Experiment, _> =
        toml::from_str("system = \"pendulum\"\nduration_s = 1.0\nbogus = 2\n");
    assert!(parsed.unwrap_err().to_string().contains("bogus"));
    let parsed: Experiment =
        toml::from_str("system = \"rrr_joint\"\n[plant]\ngravity_torque_nm = 10.0\n").unwrap();
    assert!(matches!(parsed, Experiment::RrrJoint(j) if j.plant.gravity_torque_nm == 10.0));
}

#[test]
fn digital_pendulum_feeds_the_sensor_noise_back_and_keeps_its_truth() {
    let mut e = quick_pendulum();
    e.controller.kind = PidKind::Digital;
    let clean = e.clone().simulate().unwrap();
    e.noise.output_std = 1e-3;
    let noisy = e.clone().simulate().unwrap();
    // The truth (slow trajectory) does not depend on the noise.
    assert_eq!(clean.truth.coefficients[0], noisy.truth.coefficients[0]);
    // The noise reaches the input through the PID: at least P * sigma in RMS.
    let du = (clean
        .u
        .iter()
        .zip(&noisy.u)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        / clean.u.len() as f64)
        .sqrt();
    assert!(du > 300.0 * 1e-3, "RMS input change {du}");
    // With the continuous PID the noise is added after the loop: the input is unchanged.
    e.controller.kind = PidKind::Continuous;
    let (c0, c1) = {
        let mut quiet = e.clone();
        quiet.noise.output_std = 0.0;
        (quiet.simulate().unwrap(), e.simulate().unwrap())
    };
    assert_eq!(c0.u, c1.u);
    // The digital loop tracks the reference as the continuous one does (same gains): the
    // slow angles agree within 1 % of the ramp's span.
    let span = 2.0 * std::f64::consts::PI * e.duration_s / 400.0;
    let gap = clean
        .truth
        .y_slow
        .iter()
        .zip(&c0.truth.y_slow)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(gap < 0.01 * span.max(0.1), "slow angles differ by {gap}");
}

#[test]
fn a_joint_driven_into_saturation_reports_its_saturated_fraction() {
    // A 7-V limit (10 V by default) against the gravity and friction torques of the turn: the recorded
    // (held, clipped) voltage sits at the limit on a fraction of the samples, which the
    // diagnostics must report.
    let mut j = JointExperiment::default();
    j.multisine.phases = PhaseMethod::Schroeder;
    j.duration_s = 60.0;
    j.plant.saturation_v = 7.0;
    let rec = j.simulate().unwrap();
    let at_limit = rec
        .u
        .iter()
        .filter(|u| u.abs() >= j.plant.saturation_v)
        .count() as f64
        / rec.u.len() as f64;
    let reported = rec.diagnostics.saturated_fraction;
    println!("saturated fraction: reported {reported:.4}, counted {at_limit:.4}");
    assert!(rec.u.iter().all(|u| u.abs() <= j.plant.saturation_v));
    // Measured 0.133.
    assert!(
        (0.05..0.3).contains(&reported),
        "driven into saturation: {reported}"
    );
    assert!(
        (reported - at_limit).abs() < 1e-12,
        "{reported} vs {at_limit}"
    );
}
