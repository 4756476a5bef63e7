//! The controller's estimate from a closed-loop record (`estimate_digital_pid`) on the
//! noisy reproduce experiment (`configs/pendulum_noisy.toml`: the pendulum under a digital
//! PID, 20 dB sensor noise fed back; 400 s at 100 Hz), every bin up to Nyquist (20 000),
//! the grid of 131 corners and 3 delays and the golden search:
//! `cargo bench -p ltvid-estimator --bench controller`.

#![allow(missing_docs)] // criterion_group! generates undocumented items

use criterion::{Criterion, criterion_group, criterion_main};
use ltvid_estimator::estimate_digital_pid;
use ltvid_sim::PendulumExperiment;

fn controller(c: &mut Criterion) {
    let mut experiment = PendulumExperiment::default();
    experiment.controller.kind = ltvid_sim::PidKind::Digital;
    experiment.noise.output_std = 0.01207;
    let rec = experiment.simulate().expect("stable");
    let nyquist = 0.5 / rec.ts;
    let mut group = c.benchmark_group("controller");
    group.sample_size(10);
    group.bench_function("digital_pid_pendulum_noisy_40000", |bench| {
        bench.iter(|| estimate_digital_pid(&rec.r, &rec.u, &rec.y, rec.ts, nyquist).unwrap())
    });
    group.finish();
}

criterion_group!(benches, controller);
criterion_main!(benches);
