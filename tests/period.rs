//! `[data] period_s`: the excitation's period, read from the record against the declared one
//! (`docs/method.md`, "The excitation's period"), on the shipped example CSV (a simulated
//! closed loop with its reference, multisine period 50 s, `configs/data/example_source.toml`).

use crate::common;

use crate::common::{codes, csv_experiment, run_text, temp_dir};

/// The shipped example with `reference = "r"` and `period_s = period`, read from `csv`.
fn run_with_period(
    csv: &std::path::Path,
    period: &str,
) -> Result<ltvid::pipeline::RunOutput, String> {
    let dir = temp_dir(&format!("period-{}", period.replace(['.', '-'], "_")));
    let text = csv_experiment(csv, &dir.join("out"), |t| {
        t.replace(
            "[data]\n",
            &format!("[data]\nreference = \"r\"\nperiod_s = {period}\n"),
        )
    });
    run_text(&text)
}

fn example() -> std::path::PathBuf {
    common::root().join("configs/data/example.csv")
}

#[test]
fn the_example_repeats_with_its_declared_period() {
    let run = run_with_period(&example(), "50.0").unwrap();
    let check = run.excitation_period.as_ref().unwrap();
    let reading = check.reading.as_ref().unwrap();
    assert_eq!(check.signal, "reference");
    assert!(
        (reading.measured_samples * run.ts - 50.0).abs() < 0.5 * run.ts,
        "{reading:?}"
    );
    assert!(reading.correlation > 0.99, "{reading:?}");
    let codes = codes(&run);
    assert!(!codes.iter().any(|c| c.contains("period")), "{codes:?}");
}

#[test]
fn dropped_samples_with_the_time_rebuilt_are_named() {
    // One row in 100 dropped, the time column rebuilt as uniform: a 1 % clock-rate error,
    // which a residual test cannot see.
    let text = std::fs::read_to_string(example()).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let ts = 0.05;
    let kept: Vec<String> = lines
        .enumerate()
        .filter(|(i, _)| i % 100 != 50)
        .enumerate()
        .map(|(j, (_, line))| {
            let rest = line.split_once(',').unwrap().1;
            format!("{},{rest}", j as f64 * ts)
        })
        .collect();
    let dir = temp_dir("period-dropped");
    let csv = dir.join("dropped.csv");
    std::fs::write(&csv, format!("{header}\n{}\n", kept.join("\n"))).unwrap();
    let run = run_with_period(&csv, "50.0").unwrap();
    assert!(
        (run.ts - ts).abs() < 1e-12,
        "the example is sampled at 20 Hz"
    );
    let reading = run
        .excitation_period
        .as_ref()
        .unwrap()
        .reading
        .clone()
        .unwrap();
    assert!(
        (reading.measured_samples - 990.0).abs() < 1.0,
        "{reading:?}"
    );
    let warning = run
        .warnings
        .iter()
        .find(|w| w.code == "excitation_period_mismatch")
        .unwrap_or_else(|| panic!("{:?}", codes(&run)));
    assert!(warning.message.contains("-1.000 %"), "{}", warning.message);
    // Without the declared period nothing is read.
    let dir = temp_dir("period-undeclared");
    let text = csv_experiment(&csv, &dir.join("out"), |t| t);
    assert!(run_text(&text).unwrap().excitation_period.is_none());
}

#[test]
fn a_wrong_or_unusable_period_is_named() {
    let run = run_with_period(&example(), "37.0").unwrap();
    assert!(
        codes(&run).contains(&"excitation_not_periodic"),
        "{:?}",
        codes(&run)
    );
    let run = run_with_period(&example(), "150.0").unwrap();
    let warning = run
        .warnings
        .iter()
        .find(|w| w.code == "period_not_checked")
        .unwrap();
    assert!(warning.message.contains("too short"), "{}", warning.message);
    let err = run_with_period(&example(), "-1.0").err().unwrap();
    assert_eq!(
        err,
        "[data] period_s: period must be positive and finite, got -1"
    );
}
