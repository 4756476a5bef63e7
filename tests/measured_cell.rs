//! The measured cell (`tests/data/pan18650pf_25C/`, Kollmeyer 2018, CC BY 4.0): what
//! ltvid reads from a real logger's drive cycle, against what is known of the record.

use crate::common;

use ltvid::pipeline::ExperimentConfig;
use ltvid::pipeline::run::memory::{MemoryRecord, run_record};

/// The first `rows` of US06 (from full charge) as a record from memory, with the
/// experiment of `model` (the `[model]` table's lines) and `[data] delay_s = delay`.
fn us06(rows: usize, model: &str, delay: &str) -> ltvid::pipeline::RunOutput {
    let dir = common::root().join("tests/data/pan18650pf_25C");
    let text = format!(
        r#"name = "us06"
[data]
csv = "us06.csv"
scheduling = "soc"
delay_s = {delay}
[detrend]
method = "smooth"
[model]
{model}
[estimator]
band_hz = [0.005, 0.5]
length_scale_s = 300.0
weighting = "output_error"
[analysis]
impedance = "minus_b_over_a"
scheduling_kind = "linear"
figures = false
"#
    );
    let config = ExperimentConfig::from_toml(&text, "us06.toml", &dir).unwrap();
    let measured = ltvid::pipeline::data::read_csv(config.data.as_ref().unwrap(), &dir).unwrap();
    let record = MemoryRecord {
        ts: measured.ts,
        u: measured.u[..rows].to_vec(),
        y: measured.y[..rows].to_vec(),
        reference: None,
        scheduling: Some(measured.scheduling[..rows].to_vec()),
        scheduling_second: None,
    };
    run_record(&config, record, &mut |_| {}).unwrap()
}

/// The logger's skew read as a parameter of the model on the first 1500 s: about one
/// sample, as the README's cross-correlation of the differenced signals says (+0.1 s).
/// Measured: 1.16 samples ± 0.016 with order 2, 1.44 ± 0.011 with order 1. The std holds
/// the noise, not the model's misfit, which moves the estimate between structures by far
/// more (both models fit this record poorly: their warnings are printed).
#[test]
fn the_measured_voltage_lags_the_current_by_about_one_sample() {
    for model in [
        "na = 1\nnb = 1\nfixed = \"a1\"\nvarying = \"all\"",
        "na = 2\nnb = 2\nfixed = \"a2\"\nvarying = \"all\"",
    ] {
        let run = us06(15_000, model, "\"auto\"");
        let delay = run.delay;
        let std = delay.std_s.unwrap();
        println!(
            "{}: delay {:.3} samples ± {:.3} (warnings: {:?})",
            model.replace('\n', " "),
            delay.delay_s / run.ts,
            std / run.ts,
            run.warnings
                .iter()
                .map(|w| w.code.as_str())
                .collect::<Vec<_>>()
        );
        let samples = delay.delay_s / run.ts;
        assert!((0.8..1.6).contains(&samples), "{samples}");
        assert!(std < 0.05 * run.ts, "{std}");
    }
}
