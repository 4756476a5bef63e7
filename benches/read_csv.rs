//! Reading a measured record: `[data]`'s CSV of 10^6 rows (`t, u, y` in `{:.12e}`, as
//! ltvid writes them) into columns, checked. Run:
//! `cargo bench --bench read_csv -- --warm-up-time 1 --measurement-time 8`.
#![allow(missing_docs)] // criterion_group! generates undocumented items

use criterion::{Criterion, criterion_group, criterion_main};

use ltvid::pipeline::config::DataConfig;
use ltvid::pipeline::data::read_csv;

fn read_million_rows(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("ltvid-bench-read-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("record.csv");
    let mut text = String::from("t,u,y\n");
    for i in 0..1_000_000 {
        let t = i as f64 * 1e-3;
        let u = (0.37 * t).sin() + 0.1 * (13.0 * t).cos();
        let y = (0.37 * t + 0.2).sin();
        text.push_str(&format!("{t:.12e},{u:.12e},{y:.12e}\n"));
    }
    std::fs::write(&path, text).unwrap();
    let config: DataConfig = toml::from_str("csv = \"record.csv\"").unwrap();
    let mut group = c.benchmark_group("read_csv");
    group.sample_size(10);
    group.bench_function("rows_1e6", |b| {
        b.iter(|| read_csv(&config, &dir).unwrap());
    });
    group.finish();
    std::fs::remove_dir_all(&dir).unwrap();
}

criterion_group!(benches, read_million_rows);
criterion_main!(benches);
