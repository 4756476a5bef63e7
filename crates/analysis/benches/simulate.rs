//! `cargo bench -p ltvid-analysis --bench simulate`: the frequency-domain simulation of the
//! estimated pendulum model (40 000 samples, 1597 band bins: a 3194 x 3194 real system),
//! dense LU and preconditioned GMRES, preparation included.
#![allow(missing_docs)]

use criterion::{Criterion, criterion_group, criterion_main};
use ltvid_analysis::{Boundary, Method, Simulator};
use ltvid_estimator::{Coefficient, LtvEstimator};
use ltvid_signals::{PhaseMethod, TrendTerms, detrend};
use ltvid_sim::PendulumExperiment;

fn bench(c: &mut Criterion) {
    let mut e = PendulumExperiment::default();
    e.multisine.phases = PhaseMethod::Schroeder;
    let rec = e.simulate().unwrap();
    let u = detrend(&rec.u, rec.ts, TrendTerms::Fixed(4), Some(0.01))
        .unwrap()
        .detrended;
    let y = detrend(&rec.y, rec.ts, TrendTerms::Fixed(4), Some(0.01))
        .unwrap()
        .detrended;
    let fit = LtvEstimator::builder()
        .orders(2, 0)
        .varying([Coefficient::a(0)])
        .band_hz(0.01, 4.0)
        .length_scale_s(80.0)
        .iwls(3)
        .build()
        .unwrap()
        .fit(&u, &y, rec.ts)
        .unwrap();
    let mut group = c.benchmark_group("simulate");
    group.sample_size(10);
    group.bench_function("pendulum_dense", |b| {
        b.iter(|| {
            Simulator::with_method(&fit, Method::Dense)
                .unwrap()
                .simulate(&u, Boundary::FromEstimate)
                .unwrap()
        })
    });
    group.bench_function("pendulum_gmres", |b| {
        b.iter(|| {
            Simulator::new(&fit)
                .unwrap()
                .simulate(&u, Boundary::FromEstimate)
                .unwrap()
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
