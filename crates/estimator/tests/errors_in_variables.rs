//! Monte Carlo of the errors-in-variables solver (`Method::Gtls`) with white sensor noise on
//! the measured output, in closed loop (the noise fed back through a digital PID) and in
//! open loop (a resonant LTV system), against exact LTV truths. Fixed seeds; each level has
//! its own 30 noise realisations. SNR = RMS of the noiseless output / RMS of the noise.
//!
//! Goals (docs/benchmarks.md records the measured values): mean bias of a2 and a1 within
//! +-0.5 posterior std at 40/30/20/10 dB; +-2 sigma coverage of a0(t) in [0.90, 0.99];
//! spread of the z-scores 0.8-1.25; and the controls that show what each part does
//! (least squares, and GTLS told the loop is open, are biased at 10 dB).

use std::f64::consts::PI;

use crate::common::{LtvOde, closed_loop_a0, digital_closed_loop_record, multisine, simulate};
use ltvid_estimator::{
    Coefficient, Controller, Feedback, Hyper, Intersample, LtvEstimator, Method,
};
use ltvid_signals::LineSelection;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;

const RUNS: u64 = 30;

fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt()
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len() as f64
}

fn std_dev(x: &[f64]) -> f64 {
    let m = mean(x);
    (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (x.len() - 1) as f64).sqrt()
}

/// One Monte Carlo level: mean bias in posterior std and z spread of a2 and a1, coverage
/// of a0(t), and the estimated over the true sensor noise std.
#[derive(Debug)]
struct Level {
    bias: [f64; 2],
    spread: [f64; 2],
    coverage: f64,
    sigma_ratio: f64,
    /// RMS over the runs of the a0(t) error, and the RMS posterior std of a0(t), both
    /// relative to the largest |a0|.
    a0_error: f64,
    a0_std: f64,
}

struct Run {
    z: [f64; 2],
    covered: f64,
    sigma_ratio: f64,
    a0_error2: f64,
    a0_var: f64,
}

fn level(runs: &[Run]) -> Level {
    let z = |i: usize| runs.iter().map(|r| r.z[i]).collect::<Vec<_>>();
    Level {
        bias: [mean(&z(0)), mean(&z(1))],
        spread: [std_dev(&z(0)), std_dev(&z(1))],
        coverage: mean(&runs.iter().map(|r| r.covered).collect::<Vec<_>>()),
        sigma_ratio: mean(&runs.iter().map(|r| r.sigma_ratio).collect::<Vec<_>>()),
        a0_error: mean(&runs.iter().map(|r| r.a0_error2).collect::<Vec<_>>()).sqrt(),
        a0_std: mean(&runs.iter().map(|r| r.a0_var).collect::<Vec<_>>()).sqrt(),
    }
}

/// z-scores of a2, a1 (truths given), coverage of a0 at `times`.
fn score(
    fit: &ltvid_estimator::LtvEstimate,
    truths: [f64; 2],
    a0: impl Fn(f64) -> f64,
    times: &[f64],
    noise_std: f64,
) -> Run {
    let z = |name: Coefficient, truth: f64| {
        (fit.coefficient(name, 0.0).unwrap() - truth) / fit.coefficient_std(name, 0.0).unwrap()
    };
    let covered = times
        .iter()
        .filter(|t| {
            (fit.coefficient(Coefficient::a(0), **t).unwrap() - a0(**t)).abs()
                <= 2.0 * fit.coefficient_std(Coefficient::a(0), **t).unwrap()
        })
        .count() as f64
        / times.len() as f64;
    let scale = times.iter().map(|t| a0(*t).abs()).fold(0.0, f64::max);
    let a0_error2 = mean(
        &times
            .iter()
            .map(|t| ((fit.coefficient(Coefficient::a(0), *t).unwrap() - a0(*t)) / scale).powi(2))
            .collect::<Vec<_>>(),
    );
    let a0_var = mean(
        &times
            .iter()
            .map(|t| (fit.coefficient_std(Coefficient::a(0), *t).unwrap() / scale).powi(2))
            .collect::<Vec<_>>(),
    );
    Run {
        z: [
            z(Coefficient::a(2), truths[0]),
            z(Coefficient::a(1), truths[1]),
        ],
        covered,
        a0_error2,
        a0_var,
        sigma_ratio: fit.diagnostics.sensor_noise_variance.unwrap_or(0.0).sqrt() / noise_std,
    }
}

// ---- closed loop: the paper-like exact LTV pendulum under a digital PID ----

const CL_TS: f64 = 0.01;
const CL_N: usize = 40_000;

fn cl_controller() -> Controller {
    Controller::DigitalPid {
        p: 300.0,
        i: 20.0,
        d: 10.0,
        derivative_filter_hz: 20.0,
        delay_samples: 1,
    }
}

fn cl_record(noise_std: f64, seed: u64) -> ltvid_sim::LoopRecord {
    digital_closed_loop_record(CL_N, noise_std, seed)
}

fn cl_estimator(method: Method, feedback: Feedback) -> LtvEstimator {
    LtvEstimator::builder()
        .orders(2, 0)
        .varying([Coefficient::a(0)])
        .band_hz(0.01, 4.0)
        .intersample(Intersample::Zoh)
        .length_scale_s(80.0)
        .method(method)
        .feedback(feedback)
        .build()
        .unwrap()
}

fn cl_level(estimator: &LtvEstimator, snr_db: f64, seed0: u64) -> Level {
    let signal = rms(&cl_record(0.0, 0).y);
    let noise_std = signal * 10f64.powf(-snr_db / 20.0);
    let times: Vec<f64> = (0..20).map(|i| 40.0 + 16.0 * i as f64).collect();
    let runs: Vec<Run> = (0..RUNS)
        .into_par_iter()
        .map(|i| {
            let rec = cl_record(noise_std, seed0 + i);
            let fit = estimator.fit(&rec.u, &rec.y, CL_TS).unwrap();
            score(&fit, [10.0, 1.0], closed_loop_a0, &times, noise_std)
        })
        .collect();
    level(&runs)
}

fn check(name: &str, snr: f64, l: &Level) {
    println!(
        "{name} {snr} dB: bias a2 {:+.2}, a1 {:+.2} posterior std; z spread {:.2}, {:.2}; a0 coverage {:.3}; sigma^/sigma {:.3}; a0 RMS error {:.2} %, RMS std {:.2} % of max |a0|",
        l.bias[0],
        l.bias[1],
        l.spread[0],
        l.spread[1],
        l.coverage,
        l.sigma_ratio,
        100.0 * l.a0_error,
        100.0 * l.a0_std
    );
    for (coefficient, (b, s)) in ["a2", "a1"].iter().zip(l.bias.iter().zip(&l.spread)) {
        assert!(b.abs() <= 0.5, "{name} {snr} dB: {coefficient} bias {b}");
        assert!(
            (0.8..=1.25).contains(s),
            "{name} {snr} dB: {coefficient} z spread {s}"
        );
    }
    assert!(
        (0.90..=0.99).contains(&l.coverage),
        "{name} {snr} dB: a0 coverage {}",
        l.coverage
    );
    // lambda estimates the sensor noise variance: its std within 10 %.
    assert!((l.sigma_ratio - 1.0).abs() < 0.1, "{name} {snr} dB: {l:?}");
}

#[test]
fn closed_loop_gtls_is_unbiased_with_honest_bands_at_every_snr() {
    let estimator = cl_estimator(Method::Gtls, Feedback::Closed(cl_controller()));
    for (i, snr) in [40.0, 30.0, 20.0, 10.0].into_iter().enumerate() {
        let l = cl_level(&estimator, snr, 1000 * (i as u64 + 1));
        check("closed loop GTLS", snr, &l);
    }
}

#[test]
fn closed_loop_controls_least_squares_and_the_open_loop_assumption_are_biased() {
    // lambda = 0 is least squares: measured a2 bias -8.9 posterior std at 10 dB with the
    // IWLS passes run to convergence (-23.8 after 3 passes), coverage of a0 0.03.
    let ls = cl_level(&cl_estimator(Method::Ls, Feedback::Open), 10.0, 5000);
    println!("closed loop LS 10 dB: {ls:?}");
    assert!(ls.bias[0] < -5.0 && ls.coverage < 0.5, "{ls:?}");
    // Without the closed-loop cross term (the noise fed back into u): measured a2 -2.4,
    // a1 -1.6 posterior std at 10 dB.
    let open = cl_level(&cl_estimator(Method::Gtls, Feedback::Open), 10.0, 5000);
    println!("closed loop GTLS told open 10 dB: {open:?}");
    assert!(open.bias[0] < -1.5 && open.bias[1] < -1.0, "{open:?}");
}

#[test]
fn noiseless_records_keep_the_least_squares_estimate() {
    let rec = cl_record(0.0, 0);
    let closed = cl_estimator(Method::Gtls, Feedback::Closed(cl_controller()))
        .fit(&rec.u, &rec.y, CL_TS)
        .unwrap();
    let ls = cl_estimator(Method::Ls, Feedback::Open)
        .fit(&rec.u, &rec.y, CL_TS)
        .unwrap();
    let (u, y) = ol_record();
    let ol_gtls = ol_estimator(Method::Gtls).fit(&u, &y, OL_TS).unwrap();
    let ol_ls = ol_estimator(Method::Ls).fit(&u, &y, OL_TS).unwrap();
    for (gtls, ls) in [(&closed, &ls), (&ol_gtls, &ol_ls)] {
        // Relative to the coefficient's size (a0 crosses zero).
        for (name, size) in [
            (Coefficient::a(2), 1.0),
            (Coefficient::a(1), 1.0),
            (Coefficient::a(0), 100.0),
        ] {
            for t in [50.0, 75.0, 90.0] {
                let (a, b) = (
                    gtls.coefficient(name, t).unwrap(),
                    ls.coefficient(name, t).unwrap(),
                );
                assert!(
                    (a - b).abs() <= 1e-8 * b.abs().max(size),
                    "{name}({t}): {a} vs {b}"
                );
            }
        }
        // lambda ~ 0: far below any noise a record could hold (1e-12 of the output's RMS).
        let sigma = gtls.diagnostics.sensor_noise_variance.unwrap().sqrt();
        assert!(sigma < 1e-6, "sigma^ = {sigma}");
    }
}

// ---- open loop: a resonant LTV system (damping ratio 0.1 at 10 rad/s) ----

const OL_TS: f64 = 0.02;
const OL_N: usize = 5000;

fn ol_a0(t: f64) -> f64 {
    100.0 + 30.0 * (2.0 * PI * t / 80.0).cos()
}

fn ol_a1(_t: f64) -> f64 {
    2.0
}

fn ol_record() -> (Vec<f64>, Vec<f64>) {
    let ms = multisine(100.0, [0.05, 10.0], 1.0, LineSelection::All, None, 21);
    simulate(
        LtvOde {
            a2: 1.0,
            a1: &ol_a1,
            a0: &ol_a0,
            pid: None,
        },
        &ms,
        OL_N,
        OL_TS,
        8,
    )
}

fn ol_estimator(method: Method) -> LtvEstimator {
    LtvEstimator::builder()
        .orders(2, 0)
        .varying([Coefficient::a(0)])
        .band_hz(0.05, 10.0)
        .length_scale_s(20.0)
        .method(method)
        .build()
        .unwrap()
}

#[test]
fn open_loop_gtls_is_unbiased_with_honest_bands_at_every_snr() {
    let (u, y) = ol_record();
    let noise_free = rms(&y);
    let estimator = ol_estimator(Method::Gtls);
    let times: Vec<f64> = (0..20).map(|i| 10.0 + 4.0 * i as f64).collect();
    for (i, snr) in [40.0, 30.0, 20.0, 10.0].into_iter().enumerate() {
        let noise_std = noise_free * 10f64.powf(-snr / 20.0);
        let runs: Vec<Run> = (0..RUNS)
            .into_par_iter()
            .map(|r| {
                let mut rng = ChaCha8Rng::seed_from_u64(7000 + 100 * i as u64 + r);
                let normal = Normal::new(0.0, noise_std).unwrap();
                let noisy: Vec<f64> = y.iter().map(|v| v + normal.sample(&mut rng)).collect();
                let fit = estimator.fit(&u, &noisy, OL_TS).unwrap();
                score(&fit, [1.0, 2.0], ol_a0, &times, noise_std)
            })
            .collect();
        check("open loop GTLS", snr, &level(&runs));
    }
}

#[test]
fn the_same_noisy_record_gives_the_same_numbers_to_the_bit() {
    let (u, y) = ol_record();
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let normal = Normal::new(0.0, 0.1 * rms(&y)).unwrap();
    let noisy: Vec<f64> = y.iter().map(|v| v + normal.sample(&mut rng)).collect();
    let estimator = ol_estimator(Method::Gtls);
    let first = estimator.fit(&u, &noisy, OL_TS).unwrap();
    // Repeated fits while the other core is busy too: the parallel parts must not change
    // the order of any sum.
    let again: Vec<[u64; 3]> = (0..16)
        .into_par_iter()
        .map(|_| {
            let fit = estimator.fit(&u, &noisy, OL_TS).unwrap();
            [
                fit.coefficient(Coefficient::a(2), 0.0).unwrap().to_bits(),
                fit.coefficient_std(Coefficient::a(1), 0.0)
                    .unwrap()
                    .to_bits(),
                fit.diagnostics.sensor_noise_variance.unwrap().to_bits(),
            ]
        })
        .collect();
    let expected = [
        first.coefficient(Coefficient::a(2), 0.0).unwrap().to_bits(),
        first
            .coefficient_std(Coefficient::a(1), 0.0)
            .unwrap()
            .to_bits(),
        first.diagnostics.sensor_noise_variance.unwrap().to_bits(),
    ];
    assert!(
        again.iter().all(|a| *a == expected),
        "{again:?} vs {expected:?}"
    );
}

/// `LtvEstimator::log_evidence` is the fit's `diagnostics.log_evidence` to the bit, with the
/// errors-in-variables refinement it skips and with least squares under output-error
/// weights (its sandwich skipped), and on the closed loop; and it refuses what the fit does.
#[test]
fn the_evidence_alone_is_the_fits_to_the_bit() {
    let (u, y) = ol_record();
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let normal = Normal::new(0.0, 0.05 * rms(&y)).unwrap();
    let noisy: Vec<f64> = y.iter().map(|v| v + normal.sample(&mut rng)).collect();
    let output_error = LtvEstimator::builder()
        .orders(2, 0)
        .varying([Coefficient::a(0)])
        .band_hz(0.05, 10.0)
        .method(Method::Ls)
        .weighting(ltvid_estimator::BinWeighting::OutputError)
        .build()
        .unwrap();
    for estimator in [ol_estimator(Method::Gtls), output_error] {
        let fit = estimator.fit(&u, &noisy, OL_TS).unwrap();
        let evidence = estimator.log_evidence(&u, &noisy, OL_TS).unwrap();
        assert_eq!(evidence.to_bits(), fit.diagnostics.log_evidence.to_bits());
        assert!(estimator.log_evidence(&u[1..], &noisy, OL_TS).is_err());
    }
    let record = cl_record(0.01, 3);
    let closed = cl_estimator(Method::Gtls, Feedback::Closed(cl_controller()));
    let fit = closed.fit(&record.u, &record.y, CL_TS).unwrap();
    let evidence = closed.log_evidence(&record.u, &record.y, CL_TS).unwrap();
    assert_eq!(evidence.to_bits(), fit.diagnostics.log_evidence.to_bits());
}

/// `LtvEstimator::evidence_against` gives each input's `log_evidence` against one output
/// to the bit: varying coefficients on both sides (a derivative order on the input's),
/// the smooth and transient terms, output-error weights, one length scale and the five of
/// `Hyper::Auto` (scored side by side); inputs moved as a delay search moves them; and the
/// same errors (an input of another length, a non-finite input or output).
#[test]
fn the_evidence_against_one_output_is_each_inputs_alone_to_the_bit() {
    let (u, y) = ol_record();
    let mut rng = ChaCha8Rng::seed_from_u64(29);
    let normal = Normal::new(0.0, 0.05 * rms(&y)).unwrap();
    let noisy: Vec<f64> = y.iter().map(|v| v + normal.sample(&mut rng)).collect();
    let builder = || {
        LtvEstimator::builder()
            .orders(2, 1)
            .fixed(Coefficient::a(2))
            .varying([Coefficient::a(0), Coefficient::b(0), Coefficient::b(1)])
            .band_hz(0.05, 10.0)
            .smooth_term(true)
            .method(Method::Ls)
            .weighting(ltvid_estimator::BinWeighting::OutputError)
    };
    let one = builder().length_scale_s(20.0).build().unwrap();
    let auto = builder().length_scale_s(Hyper::Auto).build().unwrap();
    for estimator in [one, auto] {
        let against = estimator.evidence_against(&noisy, OL_TS);
        for shift in [0.0, 0.3, -1.7] {
            // The input a fraction of a sample later, by linear interpolation.
            let moved: Vec<f64> = (0..u.len())
                .map(|k| {
                    let at = (k as f64 - shift).clamp(0.0, (u.len() - 1) as f64);
                    let (i, w) = (at.floor() as usize, at.fract());
                    u[i] * (1.0 - w) + u[(i + 1).min(u.len() - 1)] * w
                })
                .collect();
            let alone = estimator.log_evidence(&moved, &noisy, OL_TS).unwrap();
            let built = against.log_evidence(&moved).unwrap();
            assert_eq!(
                built.to_bits(),
                alone.to_bits(),
                "shift {shift}: {built} {alone}"
            );
        }
        let short = against.log_evidence(&u[1..]).unwrap_err();
        assert_eq!(
            short,
            estimator.log_evidence(&u[1..], &noisy, OL_TS).unwrap_err()
        );
        let mut broken = u.clone();
        broken[7] = f64::NAN;
        // (Compared as text: the error holds the NaN, which equals nothing.)
        let nan = against.log_evidence(&broken).unwrap_err().to_string();
        let nan_alone = estimator.log_evidence(&broken, &noisy, OL_TS).unwrap_err();
        assert_eq!(nan, nan_alone.to_string());
        let mut bad_output = noisy.clone();
        bad_output[3] = f64::INFINITY;
        let refused = estimator
            .evidence_against(&bad_output, OL_TS)
            .log_evidence(&u);
        assert_eq!(
            refused.unwrap_err(),
            estimator.log_evidence(&u, &bad_output, OL_TS).unwrap_err()
        );
    }
}
