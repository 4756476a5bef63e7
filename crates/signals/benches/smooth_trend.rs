//! The smooth slow part on a measured record's size: US06's 45 190 samples at 10 Hz with
//! the pipeline's cut-off 0.8 x 0.005 Hz (72 functions), of a signal with a slow part (a
//! slow sine, a faster ripple and noise) and of a small signal with none (what the
//! separation's reading fits): `cargo bench -p ltvid-signals --bench smooth_trend`.

#![allow(missing_docs)] // criterion_group! generates undocumented items

use criterion::{Criterion, criterion_group, criterion_main};
use ltvid_signals::smooth_trend;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

fn smooth_trends(c: &mut Criterion) {
    let (n, ts, cutoff) = (45_190, 0.1, 0.004);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let noise = Normal::new(0.0, 0.003).unwrap();
    let x: Vec<f64> = (0..n)
        .map(|k| {
            let t = k as f64 * ts;
            3.5 + 0.5 * (t / 900.0).sin() + 0.01 * (0.7 * t).sin() + noise.sample(&mut rng)
        })
        .collect();
    let small = smooth_trend(&x, ts, cutoff).unwrap().detrended;
    let mut group = c.benchmark_group("smooth_trend");
    group.sample_size(10);
    group.bench_function("us06_45190_slow_part", |bench| {
        bench.iter(|| smooth_trend(&x, ts, cutoff).unwrap())
    });
    group.bench_function("us06_45190_small_signal", |bench| {
        bench.iter(|| smooth_trend(&small, ts, cutoff).unwrap())
    });
    group.finish();
}

criterion_group!(benches, smooth_trends);
criterion_main!(benches);
