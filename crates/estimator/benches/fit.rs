//! Estimator benchmarks: `cargo bench -p ltvid-estimator --bench fit`.
//!
//! - `pendulum_40k`: the paper's pendulum record (40 000 samples), a0 varying, l = 80 s,
//!   prior std tuned by the evidence, 3 IWLS passes.
//! - `pendulum_40k_auto`: the same with the length scale tuned too.
//! - `pendulum_40k_gtls`: `pendulum_40k` followed by the errors-in-variables passes
//!   (`Method::Gtls`, open loop). The others use `Method::Ls`.
//! - `pendulum_40k_noisy_ls` / `pendulum_40k_noisy_gtls`: the noisy reproduce experiment
//!   (digital PID, 20 dB sensor noise fed back, held force), least squares against GTLS
//!   with the closed-loop noise Gram (`Feedback::Closed`).
//! - `battery_52k_order3`: the battery stand-in of `configs/battery.toml` (2600 s at 20 Hz,
//!   detrended with 4 terms), order 3, `a3 = 1`, the other seven coefficients varying,
//!   output-error weighting, GTLS with its noise check (noiseless: least squares kept).
//! - `scaling/N`: N = 1e4, 1e5, 1e6 samples of the same experiment at 100 Hz with
//!   `l = T / 5`, so the basis size (and the number of FFTs) is the same for every N.
#![allow(missing_docs)] // criterion_group! generates undocumented items

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use ltvid_estimator::{
    Coefficient, Controller, Feedback, Hyper, Intersample, LtvEstimator, Method,
};
use ltvid_signals::{PhaseMethod, TrendTerms, detrend};
use ltvid_sim::PendulumExperiment;

fn record(duration_s: f64) -> (Vec<f64>, Vec<f64>, f64) {
    let mut experiment = PendulumExperiment {
        duration_s,
        ..PendulumExperiment::default()
    };
    experiment.multisine.phases = PhaseMethod::Schroeder;
    if let ltvid_sim::Setpoint::Ramp { rate_rad_per_s, .. } = &mut experiment.setpoint {
        *rate_rad_per_s = std::f64::consts::TAU / duration_s;
    }
    let rec = experiment.simulate().expect("stable");
    let u = detrend(&rec.u, rec.ts, TrendTerms::Fixed(4), None)
        .unwrap()
        .detrended;
    let y = detrend(&rec.y, rec.ts, TrendTerms::Fixed(4), None)
        .unwrap()
        .detrended;
    (u, y, rec.ts)
}

/// The noisy reproduce experiment: digital PID, 20 dB sensor noise fed back.
fn noisy_record() -> (Vec<f64>, Vec<f64>, f64) {
    let mut experiment = PendulumExperiment::default();
    experiment.controller.kind = ltvid_sim::PidKind::Digital;
    experiment.noise.output_std = 0.01207;
    let rec = experiment.simulate().expect("stable");
    let d = |x: &[f64]| {
        detrend(x, rec.ts, TrendTerms::Fixed(4), Some(0.01))
            .unwrap()
            .detrended
    };
    (d(&rec.u), d(&rec.y), rec.ts)
}

fn closed_loop_estimator(method: Method) -> LtvEstimator {
    LtvEstimator::builder()
        .method(method)
        .orders(2, 0)
        .varying([Coefficient::a(0)])
        .band_hz(0.01, 4.0)
        .length_scale_s(80.0)
        .intersample(Intersample::Zoh)
        .feedback(Feedback::Closed(Controller::DigitalPid {
            p: 300.0,
            i: 20.0,
            d: 10.0,
            derivative_filter_hz: 20.0,
            delay_samples: 1,
        }))
        .build()
        .unwrap()
}

fn estimator(length_scale: Hyper, method: Method) -> LtvEstimator {
    LtvEstimator::builder()
        .method(method)
        .orders(2, 0)
        .varying([Coefficient::a(0)])
        .band_hz(0.01, 4.0)
        .length_scale_s(length_scale)
        .iwls(3)
        .build()
        .unwrap()
}

/// The battery stand-in's record, detrended as the pipeline does.
fn battery_record() -> (Vec<f64>, Vec<f64>, f64) {
    let mut spec = ltvid_signals::MultisineSpec::new(200.0, [0.005, 2.0], 0.15);
    spec.sample_rate_hz = 20.0;
    let rec = ltvid_sim::BatteryExperiment::new(spec)
        .simulate()
        .expect("valid");
    let d = |x: &[f64]| {
        detrend(x, rec.ts, TrendTerms::Fixed(4), Some(0.005))
            .unwrap()
            .detrended
    };
    (d(&rec.current), d(&rec.voltage), rec.ts)
}

fn battery(c: &mut Criterion) {
    let (u, y, ts) = battery_record();
    let estimator = LtvEstimator::builder()
        .orders(3, 3)
        .fixed(Coefficient::a(3))
        .varying(Coefficient::all(3, 3).filter(|c| *c != Coefficient::a(3)))
        .band_hz(0.005, 2.0)
        .length_scale_s(260.0)
        .build()
        .unwrap();
    let mut group = c.benchmark_group("fit");
    group.sample_size(10);
    group.bench_function("battery_52k_order3", |b| {
        b.iter(|| estimator.fit(&u, &y, ts).unwrap())
    });
    group.finish();
}

fn fit(c: &mut Criterion) {
    let (u, y, ts) = record(400.0);
    let mut group = c.benchmark_group("fit");
    group.sample_size(20);
    let fixed = estimator(Hyper::Fixed(80.0), Method::Ls);
    group.bench_function("pendulum_40k", |b| {
        b.iter(|| fixed.fit(&u, &y, ts).unwrap())
    });
    let gtls = estimator(Hyper::Fixed(80.0), Method::Gtls);
    group.bench_function("pendulum_40k_gtls", |b| {
        b.iter(|| gtls.fit(&u, &y, ts).unwrap())
    });
    let auto = estimator(Hyper::Auto, Method::Ls);
    group.bench_function("pendulum_40k_auto", |b| {
        b.iter(|| auto.fit(&u, &y, ts).unwrap())
    });
    let (nu, ny, nts) = noisy_record();
    for (name, method) in [
        ("pendulum_40k_noisy_ls", Method::Ls),
        ("pendulum_40k_noisy_gtls", Method::Gtls),
    ] {
        let est = closed_loop_estimator(method);
        group.bench_function(name, |b| b.iter(|| est.fit(&nu, &ny, nts).unwrap()));
    }
    group.finish();

    let mut scaling = c.benchmark_group("scaling");
    scaling.sample_size(10);
    for n in [10_000usize, 100_000, 1_000_000] {
        let duration = n as f64 / 100.0;
        let (u, y, ts) = record(duration);
        let est = estimator(Hyper::Fixed(duration / 5.0), Method::Ls);
        scaling.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| est.fit(&u, &y, ts).unwrap())
        });
    }
    scaling.finish();
}

criterion_group!(benches, fit, battery);
criterion_main!(benches);
