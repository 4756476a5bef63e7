//! Hostile but realistic inputs: each is refused with one clear line naming the problem,
//! before any large allocation, or accepted and handled correctly. Never a panic.

use std::path::PathBuf;

use crate::common::{
    codes, csv_experiment, example_rows, parse, root, run_text, temp_dir, write_rows,
};
use ltvid::pipeline::write_outputs;

fn example() -> PathBuf {
    root().join("configs/data/example.csv")
}

/// The error of the experiment edited by `edit` on the shipped example.
fn error_of(edit: impl Fn(String) -> String) -> String {
    let out = temp_dir("inputs-out");
    let text = csv_experiment(&example(), &out.join("run"), edit);
    let err = run_text(&text).map(|_| ()).expect_err("must be refused");
    assert!(!err.contains('\n'), "one line: {err}");
    assert!(!out.join("run").exists(), "no output tree");
    std::fs::remove_dir_all(&out).unwrap();
    err
}

fn expect(edit: impl Fn(String) -> String, expected: &str) {
    let err = error_of(edit);
    assert!(err.contains(expected), "`{err}` lacks `{expected}`");
}

#[test]
fn a_model_without_output_dynamics_runs_with_its_figures() {
    // na = 0 panicked in the figures (no pole branch).
    let dir = temp_dir("na0");
    let text = csv_experiment(&example(), &dir.join("run"), |t| {
        t.replace("na = 2", "na = 0")
            .replace("figures = false", "figures = true")
    });
    let run = run_text(&text).unwrap();
    assert!(run.poles.branches.is_empty());
    let (written, _) = write_outputs(&run, &dir.join("run"), true).unwrap();
    assert!(
        written
            .iter()
            .any(|p| p.extension().is_some_and(|e| e == "png"))
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A simulated pendulum experiment with `extra` lines appended to `[simulate]`.
fn simulated(extra: &str) -> String {
    format!(
        r#"name = "sim"
[simulate]
system = "pendulum"
{extra}
[model]
na = 2
varying = ["a0"]
[estimator]
band_hz = [0.05, 4.0]
"#
    )
}

#[test]
fn huge_records_and_tables_are_refused_before_allocating() {
    for (extra, expected) in [
        ("duration_s = 1e12", "the record"),
        ("sample_rate_hz = 1e9", "the record"),
        ("steps_per_sample = 100000", "the integration"),
        (
            "[simulate.multisine]\nperiod_s = 1e9\nband_hz = [0.05, 4.0]\nrms = 0.06",
            "above the limit",
        ),
    ] {
        let start = std::time::Instant::now();
        let err = run_text(&simulated(extra)).map(|_| ()).unwrap_err();
        assert!(
            err.contains(expected),
            "{extra}: `{err}` lacks `{expected}`"
        );
        assert!(err.contains("limit"), "{extra}: {err}");
        // Refused at once, not after allocating (a generous bound: the check is a product).
        assert!(start.elapsed().as_secs_f64() < 5.0, "{extra}");
    }
}

#[test]
fn a_simulated_record_needs_a_rate_above_twice_the_band_and_two_samples() {
    let err = run_text(&simulated(
        "sample_rate_hz = 8.0\n[simulate.multisine]\nperiod_s = 100.0\nband_hz = [0.05, 4.0]\nrms = 0.06",
    ))
    .map(|_| ())
    .unwrap_err();
    assert!(err.contains("must be above twice"), "{err}");
    let err = run_text(&simulated("duration_s = 0.01"))
        .map(|_| ())
        .unwrap_err();
    assert!(err.contains("at least two samples"), "{err}");
}

#[test]
fn unbounded_work_is_refused_by_limits() {
    expect(
        |t| t.replace("length_scale_s = 40.0", "iwls_iterations = 1000000"),
        "iwls_iterations = 1000000 is above the limit 100",
    );
    expect(
        |t| {
            t.replace(
                "figures = false",
                "figures = false\nlpv_max_harmonics = 1000",
            )
        },
        "lpv_max_harmonics: 1000 is above the limit 20",
    );
    let repeated = vec!["\"a0\""; 30_000].join(", ");
    expect(
        |t| t.replace("varying = [\"a0\"]", &format!("varying = [{repeated}]")),
        "`a0` is listed twice",
    );
    expect(
        |t| t.replace("na = 2", "na = 40"),
        "na = 40 is above the limit 20",
    );
}

#[test]
fn iwls_stops_when_converged_well_before_its_cap() {
    // With the old test (raw parameter vector) the passes cycled at 1.6e-6 for ever.
    let run = run_text(&csv_experiment(&example(), &PathBuf::from("unused"), |t| {
        t.replace(
            "length_scale_s = 40.0",
            "length_scale_s = 40.0\niwls_iterations = 100",
        )
    }))
    .unwrap();
    let d = &run.estimate.diagnostics;
    assert!(d.converged, "last change {}", d.last_relative_change);
    assert!(d.iwls_iterations <= 10, "{} passes", d.iwls_iterations);
}

#[test]
fn bad_bands_and_settings_are_refused_at_parse_time() {
    let band = |b: &'static str| move |t: String| t.replace("band_hz = [0.02, 4.0]", b);
    expect(band("band_hz = [0.02, 10.0]"), "reaches Nyquist 10 Hz");
    expect(
        band("band_hz = [0.0, 4.0]"),
        "must satisfy 0 < f_min < f_max",
    );
    expect(
        band("band_hz = [0.02, 4.0, 6.0]"),
        "expected two numbers [f_min, f_max], got 3",
    );
    expect(
        band("band_hz = [4.0, 0.02]"),
        "must satisfy 0 < f_min < f_max",
    );
    expect(
        |t| t.replace("figures = false", "figures = false\noutput_points = 0"),
        "output_points: 0 must be at least 2",
    );
    expect(
        |t| t.replace("length_scale_s = 40.0", "prior_std = 1e300"),
        "prior_std = 1e300 is outside [1e-150, 1e150]",
    );
    expect(
        |t| t.replace("csv = ", "time_tolerance = nan\ncsv = "),
        "time_tolerance: NaN must lie in (0, 0.5]",
    );
    // The line of the offending key.
    let text = csv_experiment(&example(), &PathBuf::from("unused"), |t| {
        t.replace("figures = false", "figures = false\noutput_points = 1")
    });
    let line = text
        .lines()
        .position(|l| l.starts_with("output_points"))
        .unwrap()
        + 1;
    let err = parse(&text).unwrap_err();
    assert!(err.contains(&format!("line {line}:")), "{err}");
}

#[test]
fn errors_inside_simulate_point_at_the_offending_key() {
    let text = simulated("duration_s = 200.0\n[simulate.plant]\nmass_kg = 1.0\nlenght_m = 2.0");
    let line = text
        .lines()
        .position(|l| l.starts_with("lenght_m"))
        .unwrap()
        + 1;
    let err = parse(&text).unwrap_err();
    assert!(
        err.contains(&format!("line {line}, column 1: unknown field `lenght_m`")),
        "{err}"
    );
    let text = simulated("duration_s = \"long\"");
    let line = text
        .lines()
        .position(|l| l.starts_with("duration_s"))
        .unwrap()
        + 1;
    let err = parse(&text).unwrap_err();
    assert!(
        err.contains(&format!("line {line}, column 14: invalid type")),
        "{err}"
    );
}

#[test]
fn the_structure_warnings_name_improper_and_unusual_orders() {
    let config = parse(&csv_experiment(&example(), &PathBuf::from("unused"), |t| {
        t.replace("na = 2", "na = 1\nnb = 2")
    }))
    .unwrap();
    let warnings = ltvid::pipeline::checks::on_settings(&config);
    assert_eq!(warnings[0].code, "improper_structure", "{warnings:?}");
    let config = parse(&csv_experiment(&example(), &PathBuf::from("unused"), |t| {
        t.replace("na = 2", "na = 12")
    }))
    .unwrap();
    let warnings = ltvid::pipeline::checks::on_settings(&config);
    assert_eq!(warnings[0].code, "unusual_order", "{warnings:?}");
}

#[test]
fn missing_rows_are_reported_at_their_line() {
    let dir = temp_dir("missing-rows");
    let mut rows = example_rows();
    rows.drain(100..110); // data rows 101..110 (lines 102..111) removed
    write_rows(&dir.join("gap.csv"), &rows);
    let text = csv_experiment(&dir.join("gap.csv"), &dir.join("run"), |t| t);
    let err = run_text(&text).map(|_| ()).unwrap_err();
    // The row after the gap was data row 111, now on line 102 (header on line 1).
    assert!(err.contains("line 102: non-uniform time"), "{err}");
    assert!(err.contains("about 10 rows missing"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn epoch_time_stamps_are_accepted_relative_to_the_first() {
    let dir = temp_dir("epoch");
    let mut rows = example_rows();
    for row in rows.iter_mut() {
        row[0] += 1.7e9;
    }
    write_rows(&dir.join("epoch.csv"), &rows);
    let epoch = run_text(&csv_experiment(&dir.join("epoch.csv"), &dir, |t| t)).unwrap();
    let plain = run_text(&csv_experiment(&example(), &dir, |t| t)).unwrap();
    assert_eq!(epoch.time_origin_s, 1.7e9);
    assert!(epoch.t[0] == 0.0 && (epoch.ts - plain.ts).abs() < 1e-9);
    let a2 = |run: &ltvid::pipeline::RunOutput| {
        run.coefficients.iter().find(|c| c.0 == "a2").unwrap().1[0]
    };
    assert!((a2(&epoch) - a2(&plain)).abs() < 1e-6 * a2(&plain));
    assert!(codes(&epoch).is_empty(), "{:?}", epoch.warnings);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A config built or changed in code, which no file could give, is refused by name before
/// any work: a reversed band, neither `[simulate]` nor `[data]`. Never a panic.
#[test]
fn a_config_changed_in_code_is_checked_before_the_run() {
    let out = temp_dir("inputs-in-code");
    let text = csv_experiment(&example(), &out.join("run"), |t| t);
    let mut config = parse(&text).unwrap();
    config.estimator.band_hz = [4.0, 0.01];
    let err = ltvid::pipeline::run_experiment(&config, &mut |_| {})
        .err()
        .expect("refused")
        .to_string();
    assert!(
        err.contains("[estimator] band_hz") && err.contains("0 < f_min < f_max"),
        "{err}"
    );
    let mut config = parse(&text).unwrap();
    config.data = None;
    let err = ltvid::pipeline::run_experiment(&config, &mut |_| {})
        .err()
        .expect("refused")
        .to_string();
    assert!(err.contains("give one of [simulate] and [data]"), "{err}");
}

/// `[output] dir = ""` is named with its line, not "cannot make an empty path absolute".
#[test]
fn an_empty_output_dir_is_refused_by_name() {
    let text = csv_experiment(&example(), &PathBuf::from("x"), |t| {
        t.replace("dir = \"x\"", "dir = \"\"")
    });
    let err = parse(&text).map(|_| ()).unwrap_err();
    assert!(
        err.contains("[output] dir: is empty") && err.contains("line"),
        "{err}"
    );
}

/// A length scale or prior std that is not positive is named with its line.
#[test]
fn a_non_positive_length_scale_is_named_with_its_line() {
    for (key, value) in [
        ("length_scale_s", "-5.0"),
        ("length_scale_s", "0.0"),
        ("prior_std", "-1.0"),
    ] {
        let text = csv_experiment(&example(), &PathBuf::from("x"), |t| {
            t.replace(
                "length_scale_s = 40.0",
                &format!("length_scale_s = 40.0\n{key} = {value}"),
            )
            .replace("length_scale_s = 40.0\nlength_scale_s", "length_scale_s")
        });
        let err = parse(&text).map(|_| ()).unwrap_err();
        assert!(
            err.contains("line ")
                && err.contains(&format!("[estimator] {key}: "))
                && err.contains("must be positive"),
            "{err}"
        );
    }
}
