//! The controller's estimate from a closed-loop record (`estimate_digital_pid`) on the
//! shipped pendulum's size: 400 s at 100 Hz, every bin up to Nyquist (20 000), a digital
//! PID with a filtered derivative and jitter on its output, the grid of 131 corners and 3
//! delays and the golden search: `cargo bench -p ltvid-estimator --bench controller`.

#![allow(missing_docs)] // criterion_group! generates undocumented items

use std::f64::consts::PI;

use criterion::{Criterion, criterion_group, criterion_main};
use ltvid_estimator::estimate_digital_pid;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

fn controller(c: &mut Criterion) {
    let (n, ts) = (40_000, 0.01);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let noise = Normal::new(0.0, 1.0).unwrap();
    let mut signal = |phase: f64, amplitude: f64, spread: f64| -> Vec<f64> {
        (0..n)
            .map(|i| {
                amplitude * (2.0 * PI * 0.3 * i as f64 * ts - phase).sin()
                    + spread * noise.sample(&mut rng)
            })
            .collect()
    };
    let (r, y, jitter) = (
        signal(0.0, 1.0, 0.1),
        signal(0.4, 0.8, 0.2),
        signal(0.0, 0.0, 0.05),
    );
    let (mut integral, mut filtered, mut previous) = (0.0, 0.0, 0.0);
    let u: Vec<f64> = (0..n)
        .map(|k| {
            let e = r[k] - y[k];
            integral += ts * e;
            filtered = 0.7 * filtered + 0.3 * (e - previous) / ts;
            previous = e;
            5.0 * e + 2.0 * integral + 0.1 * filtered + jitter[k]
        })
        .collect();
    let mut group = c.benchmark_group("controller");
    group.sample_size(10);
    group.bench_function("digital_pid_40000", |bench| {
        bench.iter(|| estimate_digital_pid(&r, &u, &y, ts, 50.0).unwrap())
    });
    group.finish();
}

criterion_group!(benches, controller);
criterion_main!(benches);
