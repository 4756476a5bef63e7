//! The DFT of two real signals on a measured record's band: HWFET's 73 121 samples (a
//! prime) on the bins of [0.005, 0.5] Hz at 10 Hz (36..=3656), by the whole real
//! transforms and by `BandDft`'s chirp-z route; and US06's 45 189 (9 x 5021) on 23..=2259:
//! `cargo bench -p ltvid-signals --bench band_dft`.

#![allow(missing_docs)] // criterion_group! generates undocumented items

use criterion::{Criterion, criterion_group, criterion_main};
use ltvid_signals::{BandDft, RealDft};

fn record(n: usize, seed: f64) -> Vec<f64> {
    (0..n)
        .map(|i| (0.013 * i as f64 + seed).sin() + 0.3 * (1.7 * i as f64).cos())
        .collect()
}

fn band_dfts(c: &mut Criterion) {
    let mut group = c.benchmark_group("band_dft");
    group.sample_size(20);
    let records = [
        ("hwfet_73121", 73_121usize, 36isize..=3656isize),
        ("us06_45189", 45_189, 23..=2259),
    ];
    for (name, n, bins) in records {
        let (a, b) = (record(n, 0.1), record(n, 0.7));
        let whole = RealDft::new(n);
        group.bench_function(format!("{name}_two_whole_transforms"), |bench| {
            bench.iter(|| (whole.forward(&a), whole.forward(&b)))
        });
        let band = BandDft::new(n, bins);
        assert!(band.is_chirp());
        let mut workspace = band.workspace();
        group.bench_function(format!("{name}_one_chirp_pair"), |bench| {
            bench.iter(|| {
                let samples = a.iter().copied().zip(b.iter().copied());
                band.forward_pair_with(samples, &mut workspace)
            })
        });
    }
    group.finish();
}

criterion_group!(benches, band_dfts);
criterion_main!(benches);
