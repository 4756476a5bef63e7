//! Several records, one model (`[data] csv = [...]`, `ltvid::pipeline::pool`): two records
//! of a cell of known circuit over different ranges of the state of charge, each from rest,
//! give one model over both; a third record over the whole range, seen by none, is
//! predicted by it better than by the model of either record alone (which must extrapolate
//! beyond its own range), and its circuit is fitted on both.

use ltvid::pipeline::pool::{pool, record_experiments};
use ltvid::pipeline::predict::predict;
use ltvid::pipeline::run_experiment;

use crate::common;
use crate::whole_output::{NOISE_V, experiment, record_from};

#[test]
fn two_records_over_two_ranges_give_one_model_over_both() {
    let dir = common::temp_dir("several-records");
    record_from(&dir, "upper", (12_000, 31), 0.9);
    record_from(&dir, "lower", (12_000, 32), 0.55);
    record_from(&dir, "held_out", (24_000, 33), 0.9);
    let config = experiment(&dir, r#"["upper.csv", "lower.csv"]"#, "\"estimate\"", true);
    let err = run_experiment(&config, &mut |_| {})
        .map(|_| ())
        .unwrap_err();
    assert!(err.to_string().contains("names 2 records"), "{err}");

    let records = record_experiments(&config).unwrap();
    assert_eq!(records.len(), 2);
    assert_eq!(records[1].name, "cell_lower");
    assert!(records.iter().all(|r| !r.baseline.ecm));
    let runs: Vec<_> = records
        .into_iter()
        .map(|record| {
            let run = run_experiment(&record, &mut |_| {}).unwrap();
            (record, run)
        })
        .collect();
    let pooled = pool(&config, &runs).unwrap();
    let model = &pooled.model;
    let lowest = runs[1]
        .1
        .scheduling
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    // The range of the fitted points (every few samples): both records' together.
    assert!(
        (model.range[0] - lowest).abs() < 1e-3 && model.range[1] == 0.9,
        "{:?}",
        model.range
    );
    println!(
        "circuit stages by BIC: {}",
        model.ecm.as_ref().unwrap().resistances.len()
    );

    let held_out = experiment(&dir, "held_out.csv", "\"estimate\"", true);
    let whole = |model| {
        predict(model, &held_out, true)
            .unwrap()
            .whole
            .unwrap()
            .errors
    };
    let both = whole(model);
    let alone: Vec<f64> = runs
        .iter()
        .map(|(_, run)| whole(run.lpv_model.as_ref().unwrap())[0].rms)
        .collect();
    println!(
        "held out over SOC 0.9-0.21: one model from both {:.3} mV (circuit {:.3} mV), from the upper record alone {:.3} mV, from the lower alone {:.3} mV",
        both[0].rms * 1e3,
        both[1].rms * 1e3,
        alone[0] * 1e3,
        alone[1] * 1e3
    );
    assert!(
        both[0].rms < 0.8 * alone[0].min(alone[1]),
        "{both:?} vs {alone:?}"
    );
    assert!(both[0].rms < 10.0 * NOISE_V, "{}", both[0].rms);
    assert!(both[1].rms < 1.2 * NOISE_V, "{}", both[1].rms);
    // Each record's whole output under the one model.
    assert_eq!(pooled.records.len(), 2);
    assert!(
        pooled
            .records
            .iter()
            .all(|r| r.errors[0].rms < 10.0 * NOISE_V)
    );
}
