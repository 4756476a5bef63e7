//! The paper's nonlinear pendulum under the digital PID (the loop of
//! `configs/pendulum_noisy.toml`: filtered derivative, one sample of delay, held force),
//! with 20 dB white sensor noise on the angle fed back: a Monte Carlo over 12 seeds, each
//! fitted on its noiseless twin too, so that what the noise adds is separated from the
//! linearisation error of the nonlinear plant. Also the noise check: noiseless records
//! keep least squares, noisy ones are left alone. Numbers in docs/benchmarks.md.

use crate::common::detrended;
use ltvid_estimator::{
    Coefficient, Controller, Feedback, Intersample, LtvEstimate, LtvEstimator, Method, NoiseCheck,
};
use rayon::prelude::*;

/// m g of the paper's pendulum: the scale of a0's errors.
const MG: f64 = 98.1;
/// 20 dB: the RMS of the detrended noiseless angle (0.1207 rad) over 10.
const SENSOR_STD: f64 = 0.01207;
const SEEDS: u64 = 12;

/// The simulated record (detrended) and its truth, for noise seed `7 k` and multisine
/// seed `11 k` (k = 0: the reproduce experiment's seeds 1, 1).
struct Pendulum {
    u: Vec<f64>,
    y: Vec<f64>,
    ts: f64,
    truth: ltvid_sim::Truth,
}

fn pendulum(k: u64, output_std: f64) -> Pendulum {
    let mut experiment = ltvid_sim::PendulumExperiment::default();
    experiment.controller.kind = ltvid_sim::PidKind::Digital;
    experiment.noise.output_std = output_std;
    if k > 0 {
        experiment.seed = 7 * k;
        experiment.multisine.seed = 11 * k;
    }
    let rec = experiment.simulate().unwrap();
    let (u, y) = detrended(&rec, 4, 0.01);
    Pendulum {
        u,
        y,
        ts: rec.ts,
        truth: rec.truth,
    }
}

fn estimator(method: Method, check: NoiseCheck) -> LtvEstimator {
    LtvEstimator::builder()
        .orders(2, 0)
        .varying([Coefficient::a(0)])
        .band_hz(0.01, 4.0)
        .length_scale_s(80.0)
        .intersample(Intersample::Zoh)
        .method(method)
        .feedback(Feedback::Closed(Controller::DigitalPid {
            p: 300.0,
            i: 20.0,
            d: 10.0,
            derivative_filter_hz: 20.0,
            delay_samples: 1,
        }))
        .noise_check(check)
        .build()
        .unwrap()
}

fn fit(record: &Pendulum, method: Method, check: NoiseCheck) -> LtvEstimate {
    estimator(method, check)
        .fit(&record.u, &record.y, record.ts)
        .unwrap()
}

/// GTLS with the noise check and without it, and the out-of-band floor (std) it read.
fn checked_and_unchecked(record: &Pendulum) -> (LtvEstimate, LtvEstimate, f64) {
    let checked = fit(record, Method::Gtls, NoiseCheck::OutOfBand);
    let unchecked = fit(record, Method::Gtls, NoiseCheck::Off);
    let floor = checked
        .diagnostics
        .out_of_band_noise_variance
        .expect("bins above the band")
        .sqrt();
    (checked, unchecked, floor)
}

/// The largest difference of a2, a1, a0(t) between two fits, relative to the coefficient's
/// size (m g for a0, which crosses zero).
fn largest_difference(a: &LtvEstimate, b: &LtvEstimate) -> f64 {
    let mut largest: f64 = 0.0;
    for (name, size) in [
        (Coefficient::a(2), 10.0),
        (Coefficient::a(1), 1.0),
        (Coefficient::a(0), MG),
    ] {
        for t in [50.0, 150.0, 250.0, 350.0] {
            let (x, y) = (
                a.coefficient(name, t).unwrap(),
                b.coefficient(name, t).unwrap(),
            );
            largest = largest.max((x - y).abs() / size);
        }
    }
    largest
}

#[test]
fn noiseless_nonlinear_records_keep_the_least_squares_estimate() {
    // Without sensor noise the residual of the nonlinear pendulum is linearisation error;
    // GTLS alone reads it as noise (sigma^ ~ 7e-5 rad) and moves the estimate in the 5th
    // digit. Above the band the output holds no noise: its floor, read where it is highest
    // (just above the band, where the loop's response still leaks: ~1.4e-6 rad), is 46
    // times below sigma^ (2 100 in variance, above the check's 100), so the check keeps
    // least squares.
    let record = pendulum(0, 0.0);
    let ls = fit(&record, Method::Ls, NoiseCheck::OutOfBand);
    let (checked, unchecked, floor) = checked_and_unchecked(&record);
    let (kept, moved) = (
        largest_difference(&checked, &ls),
        largest_difference(&unchecked, &ls),
    );
    println!(
        "noiseless nonlinear pendulum: out-of-band floor {floor:.1e}, GTLS sigma^ {:.1e}; difference from LS {kept:.1e} checked, {moved:.1e} unchecked",
        unchecked.diagnostics.sensor_noise_variance.unwrap().sqrt()
    );
    assert!(checked.diagnostics.gtls_skipped);
    let sigma = unchecked.diagnostics.sensor_noise_variance.unwrap().sqrt();
    assert!(floor < sigma / 20.0, "floor {floor} against sigma^ {sigma}");
    assert!(kept <= 1e-8, "checked GTLS moved LS by {kept}");
    // The check is what keeps it (this fails if the unchecked fit already equals LS).
    assert!(moved > 1e-6, "unchecked GTLS moved LS by only {moved}");
}

#[test]
fn the_noise_check_leaves_noisy_records_alone() {
    let record = pendulum(0, SENSOR_STD);
    let (checked, unchecked, floor) = checked_and_unchecked(&record);
    println!("noisy nonlinear pendulum: out-of-band floor {floor:.3e} for {SENSOR_STD:.3e}");
    assert!((floor / SENSOR_STD - 1.0).abs() < 0.03, "floor {floor}");
    assert!(!checked.diagnostics.gtls_skipped);
    assert_eq!(largest_difference(&checked, &unchecked), 0.0);
}

/// One fit scored against the truth: a2, a1 in posterior std, a0(t) error and std at the
/// times of the middle 80 % (relative to m g).
struct Scored {
    z: [f64; 2],
    a0_error: Vec<f64>,
    a0_std: Vec<f64>,
}

fn times() -> Vec<f64> {
    (0..=80).map(|i| 40.0 + 4.0 * i as f64).collect()
}

/// The true coefficient `a_i` at time `t` (the nearest sample).
fn truth_at(record: &Pendulum, i: usize, t: f64) -> f64 {
    record.truth.coefficients[i][(t / record.ts).round() as usize]
}

fn score(fit: &LtvEstimate, record: &Pendulum) -> Scored {
    let truth = |i: usize, t: f64| truth_at(record, i, t);
    let z = |name: Coefficient, i: usize| {
        (fit.coefficient(name, 0.0).unwrap() - truth(i, 0.0))
            / fit.coefficient_std(name, 0.0).unwrap()
    };
    Scored {
        z: [z(Coefficient::a(2), 2), z(Coefficient::a(1), 1)],
        a0_error: times()
            .iter()
            .map(|t| (fit.coefficient(Coefficient::a(0), *t).unwrap() - truth(0, *t)) / MG)
            .collect(),
        a0_std: times()
            .iter()
            .map(|t| fit.coefficient_std(Coefficient::a(0), *t).unwrap() / MG)
            .collect(),
    }
}

fn mean(x: impl IntoIterator<Item = f64>) -> f64 {
    let (s, n) = x
        .into_iter()
        .fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    s / n as f64
}

fn rms(x: impl IntoIterator<Item = f64>) -> f64 {
    mean(x.into_iter().map(|v| v * v)).sqrt()
}

/// Per seed: the noiseless fit, GTLS and LS on the noisy twin, and the noiseless record's
/// detrended-angle variance and a0 truths (for the describing function).
struct Seed {
    noiseless: Scored,
    gtls: Scored,
    ls: Scored,
    angle_variance: f64,
    a0_truth: Vec<f64>,
}

/// Fit seed `k`'s noiseless and noisy records.
fn run_seed(k: u64) -> Seed {
    let clean = pendulum(k, 0.0);
    let noisy = pendulum(k, SENSOR_STD);
    let n = clean.y.len();
    let middle = &clean.y[n / 10..n - n / 10];
    Seed {
        noiseless: score(&fit(&clean, Method::Gtls, NoiseCheck::OutOfBand), &clean),
        gtls: score(&fit(&noisy, Method::Gtls, NoiseCheck::OutOfBand), &noisy),
        ls: score(&fit(&noisy, Method::Ls, NoiseCheck::OutOfBand), &noisy),
        angle_variance: mean(middle.iter().map(|v| v * v)),
        a0_truth: times()
            .iter()
            .map(|t| truth_at(&clean, 0, *t) / MG)
            .collect(),
    }
}

/// Mean and spread over the seeds of the z-score `i` (0: a2, 1: a1) of one fit.
fn z_over_seeds(seeds: &[Seed], pick: fn(&Seed) -> &Scored, i: usize) -> (f64, f64) {
    let v: Vec<f64> = seeds.iter().map(|s| pick(s).z[i]).collect();
    let m = mean(v.iter().copied());
    (m, rms(v.iter().map(|x| x - m)))
}

/// RMS over seeds and times of one fit's a0 error (relative to m g).
fn a0_rms(seeds: &[Seed], pick: fn(&Seed) -> &Scored) -> f64 {
    rms(seeds.iter().flat_map(|s| pick(s).a0_error.iter().copied()))
}

/// What the noise adds to a0: the noisy fit's error minus its noiseless twin's, per seed
/// and time.
fn added_by_noise(seeds: &[Seed], pick: fn(&Seed) -> &Scored) -> Vec<Vec<f64>> {
    seeds
        .iter()
        .map(|s| {
            pick(s)
                .a0_error
                .iter()
                .zip(&s.noiseless.a0_error)
                .map(|(a, b)| a - b)
                .collect()
        })
        .collect()
}

/// RMS over the times of the mean over the seeds: the bias of `added`.
fn bias_over_seeds(added: &[Vec<f64>]) -> f64 {
    rms((0..times().len()).map(|i| mean(added.iter().map(|d| d[i]))))
}

/// The noiseless error is the statistical linearisation of the sine under the small
/// signal: `E[m g cos(theta + d)] = m g cos(theta) exp(-s^2 / 2)`, a scale of `-s^2 / 2`.
/// Returns the least-squares scale of the noiseless a0 error on the truth (over all seeds)
/// and the predicted `-s^2 / 2`.
fn describing_function_scale(seeds: &[Seed]) -> (f64, f64) {
    let (num, den) = seeds.iter().fold((0.0, 0.0), |(num, den), s| {
        s.noiseless
            .a0_error
            .iter()
            .zip(&s.a0_truth)
            .fold((num, den), |(n, d), (e, a)| (n + e * a, d + a * a))
    });
    (
        num / den,
        -mean(seeds.iter().map(|s| s.angle_variance)) / 2.0,
    )
}

#[test]
fn noise_fed_back_adds_no_bias_and_the_rest_is_the_describing_function() {
    let seeds: Vec<Seed> = (1..=SEEDS).into_par_iter().map(run_seed).collect();
    let (gtls_a2, gtls_a1) = (
        z_over_seeds(&seeds, |s| &s.gtls, 0),
        z_over_seeds(&seeds, |s| &s.gtls, 1),
    );
    let ls_a2 = z_over_seeds(&seeds, |s| &s.ls, 0);
    let gtls_added = added_by_noise(&seeds, |s| &s.gtls);
    let bias = bias_over_seeds(&gtls_added);
    let std_rms = rms(seeds.iter().flat_map(|s| s.gtls.a0_std.iter().copied()));
    let chance = std_rms / (SEEDS as f64).sqrt();
    let covered = mean(seeds.iter().zip(&gtls_added).flat_map(|(s, d)| {
        d.iter()
            .zip(&s.gtls.a0_std)
            .map(|(d, sd)| f64::from(u8::from(d.abs() <= 2.0 * sd)))
    }));
    let (scale, predicted) = describing_function_scale(&seeds);
    println!(
        "nonlinear pendulum, 20 dB fed back, {SEEDS} seeds: GTLS a2 {:+.2} ± {:.2}, a1 {:+.2} ± {:.2} posterior std; LS a2 {:+.2} ± {:.2}, a1 {:+.2}",
        gtls_a2.0,
        gtls_a2.1,
        gtls_a1.0,
        gtls_a1.1,
        ls_a2.0,
        ls_a2.1,
        z_over_seeds(&seeds, |s| &s.ls, 1).0
    );
    println!(
        "  a0 RMS error / m g: GTLS {:.2} %, LS {:.2} %, noiseless twins {:.2} %; added by the noise (GTLS): RMS {:.2} %, mean over seeds {:.3} % (chance {:.3} %), within 2 sigma {:.3}; LS added mean over seeds {:.2} %",
        100.0 * a0_rms(&seeds, |s| &s.gtls),
        100.0 * a0_rms(&seeds, |s| &s.ls),
        100.0 * a0_rms(&seeds, |s| &s.noiseless),
        100.0 * rms(gtls_added.iter().flatten().copied()),
        100.0 * bias,
        100.0 * chance,
        covered,
        100.0 * bias_over_seeds(&added_by_noise(&seeds, |s| &s.ls)),
    );
    println!(
        "  noiseless a0 error as a scale of the truth: {scale:+.4} (describing function -s^2/2 = {predicted:+.4})"
    );
    assert!(
        gtls_a2.0.abs() <= 0.5 && gtls_a1.0.abs() <= 0.5,
        "GTLS bias"
    );
    assert!(ls_a2.0 < -3.0, "least squares should be biased: {ls_a2:?}");
    assert!(bias <= 2.0 * chance, "noise-added a0 bias");
    assert!(
        covered >= 0.9,
        "noise-added a0 error within 2 sigma: {covered}"
    );
    assert!(
        (scale / predicted - 1.0).abs() < 0.25,
        "scale {scale} vs {predicted}"
    );
}

/// `NoiseCheck::GivenInput` (issue 37, item 8): a random-step input (power above the band,
/// as a drive cycle's) through `y' + 0.5 y = 0.5 u` sampled at 20 Hz with 1e-3 of output
/// noise. The plain floor above the band reads the response (several times the noise);
/// given the input it reads the noise within 15 %, in open loop; a closed loop (where the
/// input carries the output's noise) reads as the plain check.
#[test]
fn the_floor_given_the_input_reads_the_noise_under_a_broadband_input() {
    let (n, ts, sigma): (usize, f64, f64) = (16_000, 0.05, 1e-3);
    let mut state = 11u64;
    let mut uniform = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    let mut u = Vec::with_capacity(n);
    while u.len() < n {
        let level = uniform() - 0.5;
        let hold = 1 + (uniform() * 8.0) as usize;
        u.extend(std::iter::repeat_n(level, hold));
    }
    u.truncate(n);
    let alpha = (-0.5 * ts).exp();
    let mut x = 0.0;
    let y: Vec<f64> = u
        .iter()
        .map(|v| {
            let out = x;
            x = alpha * x + (1.0 - alpha) * v;
            out + sigma * 12f64.sqrt() * (uniform() - 0.5)
        })
        .collect();
    let floor = |check: NoiseCheck, feedback: Feedback| {
        LtvEstimator::builder()
            .orders(1, 0)
            .band_hz(0.02, 2.0)
            .length_scale_s(200.0)
            .method(Method::Gtls)
            .noise_check(check)
            .feedback(feedback)
            .build()
            .unwrap()
            .fit(&u, &y, ts)
            .unwrap()
            .diagnostics
            .out_of_band_noise_variance
            .unwrap()
            .sqrt()
    };
    let plain = floor(NoiseCheck::OutOfBand, Feedback::Open);
    let given = floor(NoiseCheck::GivenInput, Feedback::Open);
    println!("floor: plain {plain:.3e}, given the input {given:.3e} (noise {sigma:.1e})");
    assert!(plain > 2.0 * sigma, "{plain}");
    assert!((given / sigma - 1.0).abs() < 0.15, "{given}");
    let pid = Feedback::Closed(Controller::ContinuousPid {
        p: 1.0,
        i: 0.0,
        d: 0.0,
        derivative_filter_hz: None,
    });
    assert_eq!(
        floor(NoiseCheck::GivenInput, pid.clone()),
        floor(NoiseCheck::OutOfBand, pid)
    );
}
