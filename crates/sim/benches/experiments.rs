//! The paper's two experiments, end to end in the simulator:
//! `cargo bench -p ltvid-sim --bench experiments`. The multisine is designed once outside
//! the timed loop (Schroeder phases), so the numbers are the simulation alone.
#![allow(missing_docs)] // criterion_group! generates undocumented items

use criterion::{Criterion, criterion_group, criterion_main};
use ltvid_signals::PhaseMethod;
use ltvid_sim::{JointExperiment, PendulumExperiment};

fn experiments(c: &mut Criterion) {
    let mut group = c.benchmark_group("simulate");
    group.sample_size(10);
    let mut pendulum = PendulumExperiment::default();
    pendulum.multisine.phases = PhaseMethod::Schroeder;
    group.bench_function("pendulum_400s_100Hz", |b| {
        b.iter(|| pendulum.simulate().expect("stable"))
    });
    let mut joint = JointExperiment::default();
    joint.multisine.phases = PhaseMethod::Schroeder;
    group.bench_function("joint_200s_1kHz", |b| {
        b.iter(|| joint.simulate().expect("stable"))
    });
    group.finish();
}

criterion_group!(benches, experiments);
criterion_main!(benches);
