//! Crest-factor optimisation of the paper's pendulum multisine (150 random lines in
//! [0.01, 4] Hz, period 100 s, 100 Hz): `cargo bench -p ltvid-signals --bench crest_factor`.

#![allow(missing_docs)] // criterion_group! generates undocumented items

use criterion::{Criterion, criterion_group, criterion_main};
use ltvid_signals::{CrestOptions, LineSelection, MultisineSpec};

fn pendulum_multisine(c: &mut Criterion) {
    let mut spec = MultisineSpec::new(100.0, [0.01, 4.0], std::f64::consts::PI / 50.0);
    spec.selection = LineSelection::Random;
    spec.lines = Some(150);
    let mut group = c.benchmark_group("crest_factor");
    group.sample_size(10);
    group.bench_function("optimise_pendulum_150_lines", |b| {
        // `design_with`, not `design`: `design` remembers its last designs, so every
        // iteration after the first would time the memory, not the optimisation.
        b.iter(|| {
            spec.design_with(&CrestOptions::default())
                .expect("valid spec")
        })
    });
    group.finish();
}

criterion_group!(benches, pendulum_multisine);
criterion_main!(benches);
