//! The measured cell (`tests/data/pan18650pf_25C/`, Kollmeyer 2018, CC BY 4.0): what
//! ltvid reads from a real logger's drive cycle, against what is known of the record.

use crate::common;

use ltvid::pipeline::ExperimentConfig;
use ltvid::pipeline::run::memory::{MemoryRecord, run_record};

/// A small-signal experiment on `record` (`us06.csv`, `hwfet.csv`) with the `[model]`
/// table's lines `model`, `[data] delay_s = delay` and the `[estimator]` lines `estimator`
/// beside the issue's band and length scale.
fn experiment(record: &str, model: &str, (delay, estimator): (&str, &str)) -> ExperimentConfig {
    let dir = common::root().join("tests/data/pan18650pf_25C");
    let text = format!(
        r#"name = "us06"
[data]
csv = "{record}"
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
{estimator}
[analysis]
impedance = "minus_b_over_a"
scheduling_kind = "linear"
figures = false
"#
    );
    ExperimentConfig::from_toml(&text, "us06.toml", &dir).unwrap()
}

/// The first `rows` of US06 (from full charge) as a record from memory, with the
/// experiment of `model` (the `[model]` table's lines) and `[data] delay_s = delay`.
fn us06(rows: usize, model: &str, delay: &str) -> ltvid::pipeline::RunOutput {
    let dir = common::root().join("tests/data/pan18650pf_25C");
    let config = experiment("us06.csv", model, (delay, ""));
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

/// The search's experiment on `record` (`us06.csv`, `hwfet.csv`) with the `[model]`
/// table's lines `model`: the README's one-sample delay, the noise check given the input.
fn small_signal(record: &str, model: &str) -> ExperimentConfig {
    experiment(record, model, ("0.1", "noise_check = \"given_input\""))
}

/// The trust issue's goal on measured data: the structure search on US06 (orders 1-3,
/// every coefficient varying) chooses a structure whose prediction of HWFET, a record it
/// has not seen, fits the band-passed voltage within 0.01 of the best candidate's.
/// Measured: order 2 scores better on US06 (criterion -25 523 against order 1's -24 466),
/// but the frozen poles and zeros of orders 2 and 3 cancel (a slow pole, unstable over
/// most of the record, that a zero follows), and their predictions of HWFET fit -3.29 and
/// -25.1 against order 1's 0.734. Before the search left cancelling candidates out it
/// chose order 2.
#[test]
fn us06s_search_chooses_a_structure_that_predicts_hwfet() {
    let search = small_signal("us06.csv", "na = [1, 2, 3]\nnb = \"na\"\nvarying = \"all\"");
    let run = ltvid::pipeline::run_experiment(&search, &mut |_| {}).unwrap();
    let found = run.structure_search.as_ref().unwrap();
    let mut fits = Vec::new();
    for (index, candidate) in found.candidates.iter().enumerate() {
        let candidate = candidate.as_ref().expect("every candidate is simulated");
        let order = candidate.structure.na;
        let one = small_signal(
            "us06.csv",
            &format!("na = {order}\nnb = {order}\nvarying = \"all\""),
        );
        let model = ltvid::pipeline::run_experiment(&one, &mut |_| {})
            .unwrap()
            .lpv_model
            .unwrap();
        let held_out = small_signal(
            "hwfet.csv",
            &format!("na = {order}\nnb = {order}\nvarying = \"all\""),
        );
        let prediction = ltvid::pipeline::predict::predict(&model, &held_out, true).unwrap();
        let fit = prediction.output.unwrap().fit;
        println!(
            "{}: criterion {:.1}, cancels {:?}, residual test passes {}, HWFET fit {fit:.3}",
            candidate.structure.label(),
            candidate.criterion(),
            candidate.cancels,
            candidate.residual_passes
        );
        fits.push((index, fit));
    }
    let best = fits.iter().map(|f| f.1).fold(f64::NEG_INFINITY, f64::max);
    let chosen = fits.iter().find(|f| f.0 == found.chosen).unwrap().1;
    assert!(
        chosen >= best - 0.01,
        "chosen {chosen}, best {best}: {fits:?}"
    );
}
