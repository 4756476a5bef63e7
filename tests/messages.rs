//! The messages a user meets on bad input, each checked whole: it names the problem, the
//! key or the column, and what to do, once.

use crate::common;

use std::path::{Path, PathBuf};

use crate::common::{csv_experiment, run_text, temp_dir};

/// The shipped example's lines (header first).
fn example_lines() -> Vec<String> {
    std::fs::read_to_string(common::root().join("configs/data/example.csv"))
        .unwrap()
        .lines()
        .map(String::from)
        .collect()
}

/// Write `lines` as `name` in a scratch directory; the run's error on it.
fn error_on(name: &str, bytes: &[u8], edit: impl Fn(String) -> String) -> (String, PathBuf) {
    let dir = temp_dir(name);
    let csv = dir.join(format!("{name}.csv"));
    std::fs::write(&csv, bytes).unwrap();
    let text = csv_experiment(&csv, &dir.join("out"), edit);
    let err = run_text(&text).err().unwrap_or_else(|| "no error".into());
    (err, csv)
}

fn joined(lines: &[String]) -> Vec<u8> {
    (lines.join("\n") + "\n").into_bytes()
}

#[test]
fn a_semicolon_separated_file_names_the_delimiter_and_the_key() {
    let lines: Vec<String> = example_lines()
        .iter()
        .map(|l| l.replace(',', ";"))
        .collect();
    let (err, csv) = error_on("semicolon", &joined(&lines), |t| t);
    assert_eq!(
        err,
        format!(
            "{}: no column `t` (data.time); the header has: t;u;y;r (one field: the file seems separated by `;`, not `,`; set [data] delimiter = \";\")",
            csv.display()
        )
    );
    // And with the key set, the file is read.
    let (err, _) = error_on("semicolon-set", &joined(&lines), |t| {
        t.replace("[data]\n", "[data]\ndelimiter = \";\"\n")
    });
    assert_eq!(err, "no error");
}

#[test]
fn two_columns_with_the_same_name_are_refused() {
    let mut lines = example_lines();
    lines[0] = "t,u,y,y".into();
    let (err, csv) = error_on("duplicate", &joined(&lines), |t| t);
    assert_eq!(
        err,
        format!(
            "{}: the header names `y` (data.output) 2 times (columns 3, 4): rename the columns so that each name is used once",
            csv.display()
        )
    );
}

#[test]
fn two_swapped_rows_are_out_of_order_not_missing() {
    let mut lines = example_lines();
    lines.swap(100, 101); // data rows at lines 101 and 102 of the file
    let (err, csv) = error_on("swapped", &joined(&lines), |t| t);
    assert_eq!(
        err,
        format!(
            "{}: line 102: the time 4.95 s is not after the previous row's 5 s: the rows are out of order or repeated (sort the file by time, without duplicates)",
            csv.display()
        )
    );
}

#[test]
fn a_latin1_character_in_a_column_not_read_is_accepted() {
    let mut bytes = b"t,u,y,r,comment\n".to_vec();
    for line in &example_lines()[1..] {
        bytes.extend_from_slice(line.as_bytes());
        bytes.extend_from_slice(b",caf\xe9\n"); // "café" in Latin-1
    }
    let (err, _) = error_on("latin1", &bytes, |t| t);
    assert_eq!(err, "no error");
}

#[test]
fn a_bad_controller_table_names_the_field() {
    let cases = [
        (
            "{ kind = \"digital_pid\", p = 1.0, i = 2.0 }",
            "controller: missing field `d`",
        ),
        (
            "{ kind = \"digital_pid\", p = 1.0, i = 2.0, d = 0.1, derivative_filter_hz = 5.0, delay_samples = 0, gain = 3 }",
            "controller: unknown field `gain`, expected one of `kp`, `p`, `i`, `ki`, `d`, `kd`, `derivative_filter_hz`, `delay_samples`",
        ),
        (
            "{ kind = \"pid\", p = 1.0 }",
            "controller: unknown variant `pid`, expected one of `continuous`, `continuous_pid`, `digital`, `digital_pid`",
        ),
        (
            "3",
            "controller: expected \"estimate\" or a table { kind = \"digital_pid\" | \"continuous_pid\", p, i, d, ... }, got `3`",
        ),
    ];
    for (table, expected) in cases {
        let text = csv_experiment(Path::new("x.csv"), Path::new("out"), |t| {
            t.replace(
                "[data]\n",
                &format!("[data]\nreference = \"r\"\ncontroller = {table}\n"),
            )
        });
        let err = common::parse(&text).unwrap_err();
        assert_eq!(
            err,
            format!("case.toml: line 4, column 14: {expected}"),
            "{table}"
        );
    }
}

#[test]
fn a_short_length_scale_that_makes_the_problem_singular_is_named() {
    let lines = example_lines();
    let (err, _) = error_on("short-scale", &joined(&lines), |t| {
        t.replace("length_scale_s = 40.0", "length_scale_s = 2.0")
    });
    assert!(
        err.starts_with(
            "estimation failed: the length scale 2.0000 s times the band's lower edge 0.02 Hz is 0.040, below 0.5: the coefficients can follow the excitation instead of the setpoint; lengthen length_scale_s or raise the band's lower edge (the least-squares problem is singular"
        ),
        "{err}"
    );
}

/// The errors of files keep what the system, the CSV reader and the TOML parser said, as
/// their `source`, for a caller that handles them (a missing file, not a message).
#[test]
fn file_errors_keep_their_sources() {
    use ltvid::pipeline::{ExperimentConfig, PipelineError};
    use std::error::Error as _;
    let dir = temp_dir("sources");
    let missing = dir.join("missing.toml");
    match ExperimentConfig::read(&missing).unwrap_err() {
        PipelineError::File {
            action,
            path,
            source,
        } => {
            assert_eq!(action, "read experiment file");
            assert_eq!(path, missing);
            assert_eq!(source.kind(), std::io::ErrorKind::NotFound);
        }
        other => panic!("{other:?}"),
    }
    let err = ExperimentConfig::from_toml("name = \"x\"\n[oops\n", "bad.toml", &dir).unwrap_err();
    assert!(matches!(err, PipelineError::Toml { .. }), "{err:?}");
    assert!(err.source().is_some_and(|s| s.is::<toml::de::Error>()));
    assert!(err.to_string().contains("bad.toml"), "{err}");
    // A CSV whose row breaks the format (unequal field counts) keeps the reader's error.
    let mut lines = example_lines();
    lines[5] = format!("{},1", lines[5]);
    let csv = dir.join("ragged.csv");
    std::fs::write(&csv, joined(&lines)).unwrap();
    let text = csv_experiment(&csv, &dir.join("out"), |t| t);
    let config = ExperimentConfig::from_toml(&text, "ragged.toml", &dir).unwrap();
    let Err(err) = ltvid::pipeline::run_experiment(&config, &mut |_| {}) else {
        panic!("a ragged CSV ran");
    };
    assert!(matches!(err, PipelineError::Csv { .. }), "{err:?}");
    assert!(err.source().is_some_and(|s| s.is::<csv::Error>()), "{err}");
    assert!(err.to_string().contains("line 6"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_empty_file_and_a_file_without_a_newline_are_named_briefly() {
    let (err, csv) = error_on("empty", b"", |t| t);
    assert_eq!(
        err,
        format!(
            "{}: the file is empty or its first line names no column (a CSV with a header line `t,u,...` is expected)",
            csv.display()
        )
    );
    // 200 kB of names and no newline: the message shows the first 400 characters.
    let long: Vec<u8> = (0..20_000)
        .map(|k| format!("c{k},"))
        .collect::<String>()
        .into_bytes();
    let (err, _) = error_on("no-newline", &long, |t| t);
    assert!(
        err.contains("no column `t`") && err.contains("characters in all"),
        "{}",
        &err[..200]
    );
    assert!(err.len() < 1000, "{} bytes", err.len());
}

/// A fixed length scale longer than the record makes the problem singular; the error says
/// why first (not only "singular").
#[test]
fn a_length_scale_longer_than_the_record_leads_the_singular_error() {
    let text = std::fs::read_to_string(common::root().join("configs/rrr_arm.toml"))
        .unwrap()
        .replace("length_scale_s = 44.0", "length_scale_s = 1000.0")
        .replace("windows = true", "windows = false");
    let config = ltvid::pipeline::ExperimentConfig::from_toml(
        &text,
        "joint.toml",
        &common::root().join("configs"),
    )
    .unwrap();
    let err = ltvid::pipeline::run_experiment(&config, &mut |_| {})
        .err()
        .expect("singular")
        .to_string();
    assert!(
        err.starts_with(
            "estimation failed: the length scale 1000 s is longer than the record (200.0 s)"
        ),
        "{err}"
    );
    assert!(err.contains("singular"), "{err}");
}

/// A band the input never excited (the example's multisine stops at 4 Hz): the singular
/// error leads with why. The record's ends leaked into the band as power before the band
/// RMS was windowed (0.033 against 1.2e-7).
#[test]
fn a_band_without_excitation_leads_the_singular_error() {
    let (err, _) = error_on_example(|t| t.replace("band_hz = [0.02, 4.0]", "band_hz = [6.0, 9.0]"));
    assert!(
        err.starts_with(
            "estimation failed: the input has almost no power in the band [6.0, 9.0] Hz"
        ),
        "{err}"
    );
}

/// The run's error on the shipped example CSV with the experiment edited by `edit`.
fn error_on_example(edit: impl Fn(String) -> String) -> (String, PathBuf) {
    let lines = example_lines();
    error_on("example-band", &joined(&lines), edit)
}
