//! A record from memory (`ltvid::pipeline::run::memory::run_record`, the Python package's
//! `run_record`): the same run as from the CSV it came from, and its refusals.

use crate::common;

use ltvid::pipeline::run::memory::{MemoryRecord, run_record};

#[test]
fn the_shipped_csv_in_memory_runs_as_the_csv() {
    let config =
        ltvid::pipeline::ExperimentConfig::read(&common::root().join("configs/example_csv.toml"))
            .unwrap();
    let from_file = ltvid::pipeline::run_experiment(&config, &mut |_| {}).unwrap();
    let data = config.data.as_ref().unwrap();
    let measured = ltvid::pipeline::data::read_csv(data, &config.base_dir).unwrap();
    let record = MemoryRecord {
        ts: measured.ts,
        u: measured.u.clone(),
        y: measured.y.clone(),
        reference: None,
        scheduling: None,
        scheduling_second: None,
    };
    let mut memory_config = config.clone();
    memory_config.data.as_mut().unwrap().scheduling = None;
    let from_memory = run_record(&memory_config, record.clone(), &mut |_| {}).unwrap();
    assert_eq!(from_memory.coefficients, from_file.coefficients);
    assert_eq!(from_memory.fit_estimation, from_file.fit_estimation);
    assert_eq!(
        from_memory
            .warnings
            .iter()
            .map(|w| w.code)
            .collect::<Vec<_>>(),
        from_file
            .warnings
            .iter()
            .map(|w| w.code)
            .collect::<Vec<_>>()
    );

    let short = MemoryRecord {
        y: record.y[..10].to_vec(),
        ..record.clone()
    };
    let err = run_record(&memory_config, short, &mut |_| {})
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("y has 10 samples"), "{err}");
    let with_reference = MemoryRecord {
        reference: Some(record.u.clone()),
        ..record.clone()
    };
    let err = run_record(&memory_config, with_reference, &mut |_| {})
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("[data] reference"), "{err}");
    let zero = MemoryRecord { ts: 0.0, ..record };
    let err = run_record(&memory_config, zero.clone(), &mut |_| {})
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("sample time"), "{err}");
    let (simulated, _) = common::shipped("pendulum.toml");
    let err = run_record(&simulated, MemoryRecord { ts: 0.05, ..zero }, &mut |_| {})
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("[data] table"), "{err}");
}
