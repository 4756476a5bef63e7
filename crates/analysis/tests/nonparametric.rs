//! The nonparametric baseline against closed forms: an LTI record (every line, every time)
//! and a record whose gain drifts linearly (the polynomial in time follows it).

use std::f64::consts::PI;

use num_complex::Complex64;
use rand::SeedableRng;
use rand_distr::Distribution;

use ltvid_analysis::nonparametric_response;
use ltvid_signals::{LineSelection, MultisineSpec, PhaseMethod};
use ltvid_sim::{CoefficientFn, GeneralLtv, simulate_general_ltv};

const TS: f64 = 0.05;
const PERIOD_S: f64 = 50.0;
const N: usize = 12_000; // 12 periods

/// `0.5 y' + a0(t) y = u` driven by a 50 s multisine with every line of [0.02, 2] Hz.
fn record(a0: impl Fn(f64) -> f64 + Sync + 'static, noise_share: f64) -> (Vec<f64>, Vec<f64>) {
    let mut spec = MultisineSpec::new(PERIOD_S, [0.02, 2.0], 1.0);
    spec.selection = LineSelection::All;
    spec.phases = PhaseMethod::Schroeder;
    spec.sample_rate_hz = 1.0 / TS;
    let ms = spec.design().unwrap();
    let ode = GeneralLtv {
        a: vec![Box::new(a0) as CoefficientFn<'static>, Box::new(|_| 0.5)],
        b: vec![Box::new(|_| 1.0)],
    };
    let (u, mut y) = simulate_general_ltv(&ode, &ms, N, TS, 4).unwrap();
    let rms = (y.iter().map(|v| v * v).sum::<f64>() / N as f64).sqrt();
    let noise = rand_distr::Normal::new(0.0, noise_share * rms).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    y.iter_mut().for_each(|v| *v += noise.sample(&mut rng));
    (u, y)
}

fn closed_form(a0: f64, f_hz: f64) -> Complex64 {
    1.0 / Complex64::new(a0, 0.5 * 2.0 * PI * f_hz)
}

#[test]
fn on_an_lti_record_the_response_holds_the_closed_form_within_its_bands() {
    let (u, y) = record(|_| 2.0, 0.01);
    let response = nonparametric_response(&u, &y, TS, PERIOD_S, [0.02, 2.0], 3, 1.0).unwrap();
    assert_eq!(response.lines_hz.len(), 100); // 0.02 to 2 Hz every 0.02 Hz
    assert_eq!(response.period_times_s.len(), 11); // the first period dropped
    let (mut held, mut total, mut worst) = (0usize, 0usize, 0.0f64);
    for t in [100.0, 300.0, 500.0] {
        for (line, f) in response.lines_hz.iter().enumerate() {
            let truth = closed_form(2.0, *f);
            let (value, std_re, std_im) = response.at(line, t);
            worst = worst.max((value - truth).norm() / truth.norm());
            for (error, std) in [((value - truth).re, std_re), ((value - truth).im, std_im)] {
                total += 1;
                held += usize::from(error.abs() <= 2.0 * std);
            }
        }
    }
    let share = held as f64 / total as f64;
    println!(
        "LTI: worst relative error {:.2} %, ±2σ hold {:.1} %",
        100.0 * worst,
        100.0 * share
    );
    assert!(worst < 0.05, "{worst}");
    assert!(share >= 0.9, "{share}");
}

#[test]
fn a_linear_drift_of_the_system_is_followed_in_time() {
    // a0 from 1.5 to 2.5 over the record: the response changes by a third at low lines.
    let duration = N as f64 * TS;
    let (u, y) = record(move |t| 1.5 + t / duration, 0.0);
    let worst = |degree: usize| {
        let response =
            nonparametric_response(&u, &y, TS, PERIOD_S, [0.02, 2.0], degree, 1.0).unwrap();
        let mut worst = 0.0f64;
        for t in [150.0, 300.0, 450.0] {
            for (line, f) in response.lines_hz.iter().enumerate() {
                let truth = closed_form(1.5 + t / duration, *f);
                let (value, _, _) = response.at(line, t);
                worst = worst.max((value - truth).norm() / truth.norm());
            }
        }
        worst
    };
    let (followed, constant) = (worst(3), worst(0));
    println!(
        "drifting a0: worst relative error {:.2} % (degree 3), {:.2} % (degree 0)",
        100.0 * followed,
        100.0 * constant
    );
    // Within a period the system moves by 1/12 of its range: the one-period estimate is
    // that of the period's mean system up to the leakage of the drift into the lines
    // (2.5 % at the worst line), which is the baseline's own limit; held constant, it is
    // off by the drift itself.
    assert!(followed < 0.04, "{followed}");
    assert!(constant > 0.1, "{constant}");
}

#[test]
fn a_period_that_is_not_whole_samples_is_refused() {
    let (u, y) = record(|_| 2.0, 0.0);
    let err = nonparametric_response(&u, &y, TS, 50.025, [0.02, 2.0], 3, 1.0).unwrap_err();
    assert!(err.to_string().contains("whole number"), "{err}");
}
