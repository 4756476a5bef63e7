//! Helpers shared by the end-to-end tests: paths, scratch directories, CSV variants of the
//! shipped example, and a base experiment on it.
#![allow(dead_code)] // each test file uses a part

use std::path::{Path, PathBuf};

use ltvid::pipeline::{ExperimentConfig, RunOutput, run_experiment};

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// An empty scratch directory unique to this call (process, `name` and a counter, so that
/// tests running in parallel never share one).
pub fn temp_dir(name: &str) -> PathBuf {
    static COUNTER: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let k = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("ltvid-e2e-{name}-{}-{k}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Header and numeric rows of a CSV file.
pub fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let header = reader.headers().unwrap().iter().map(String::from).collect();
    let rows = reader
        .records()
        .map(|r| r.unwrap().iter().map(|v| v.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

/// The rows `t,u,y,r` of the shipped example (4000 samples at 20 Hz).
pub fn example_rows() -> Vec<[f64; 4]> {
    read_csv(&root().join("configs/data/example.csv"))
        .1
        .into_iter()
        .map(|r| [r[0], r[1], r[2], r[3]])
        .collect()
}

/// Write rows `t,u,y,r` as a CSV file (shortest round-trip formatting).
pub fn write_rows(path: &Path, rows: &[[f64; 4]]) {
    let mut text = String::from("t,u,y,r\n");
    for [t, u, y, r] in rows {
        text.push_str(&format!("{t:?},{u:?},{y:?},{r:?}\n"));
    }
    std::fs::write(path, text).unwrap();
}

/// An experiment on the CSV `csv` (the shipped example's settings, figures off) writing to
/// `out`, with `edit` applied to its text.
pub fn csv_experiment(csv: &Path, out: &Path, edit: impl Fn(String) -> String) -> String {
    let text = format!(
        r#"name = "case"
[data]
csv = "{}"
[model]
na = 2
varying = ["a0"]
[estimator]
band_hz = [0.02, 4.0]
length_scale_s = 40.0
[analysis]
figures = false
[output]
dir = "{}"
"#,
        csv.display(),
        out.display()
    );
    edit(text)
}

/// Parse the experiment `text` (relative paths from the repository's `configs/`).
pub fn parse(text: &str) -> Result<ExperimentConfig, String> {
    ExperimentConfig::from_toml(text, "case.toml", &root().join("configs"))
        .map_err(|e| e.to_string())
}

/// Parse and run the experiment `text`.
pub fn run_text(text: &str) -> Result<RunOutput, String> {
    let config = parse(text)?;
    run_experiment(&config, &mut |_| {}).map_err(|e| e.to_string())
}

/// The codes of a run's warnings.
pub fn codes(run: &RunOutput) -> Vec<&'static str> {
    run.warnings.iter().map(|w| w.code.as_str()).collect()
}

/// Every file below `dir` (relative path, bytes), sorted: a snapshot to compare.
pub fn snapshot(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().to_string();
        if path.is_dir() {
            for (inner, bytes) in snapshot(&path) {
                out.push((format!("{name}/{inner}"), bytes));
            }
        } else {
            out.push((name, std::fs::read(&path).unwrap()));
        }
    }
    out.sort();
    out
}

/// Names in `dir` (hidden ones included), sorted.
pub fn names_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().to_string())
        .collect();
    names.sort();
    names
}

/// The shipped experiment `file` and its loop's controller.
pub fn shipped(file: &str) -> (ExperimentConfig, ltvid::estimator::Controller) {
    let config = ExperimentConfig::read(&root().join("configs").join(file)).unwrap();
    let controller = match config.simulate.as_ref().unwrap() {
        ltvid::sim::Experiment::Pendulum(e)
            if e.controller.kind == ltvid::sim::PidKind::Digital =>
        {
            ltvid::estimator::Controller::DigitalPid {
                p: e.controller.p,
                i: e.controller.i,
                d: e.controller.d,
                derivative_filter_hz: e.controller.derivative_filter_hz,
                delay_samples: e.controller.delay_samples,
            }
        }
        ltvid::sim::Experiment::Pendulum(e) => ltvid::estimator::Controller::ContinuousPid {
            p: e.controller.p,
            i: e.controller.i,
            d: e.controller.d,
            derivative_filter_hz: None,
        },
        ltvid::sim::Experiment::RrrJoint(e) => ltvid::estimator::Controller::DigitalPid {
            p: e.controller.kp,
            i: e.controller.ki,
            d: e.controller.kd,
            derivative_filter_hz: e.controller.derivative_filter_hz,
            delay_samples: 1,
        },
        ltvid::sim::Experiment::Battery(_) => unreachable!("closed loops only"),
    };
    (config, controller)
}

/// `config`'s settings on the measured record `csv` (`t,u,y,r`) with its reference and the
/// given `controller`, figures off, relative paths from `dir`.
pub fn measured(
    config: &ExperimentConfig,
    csv: &Path,
    controller: &ltvid::estimator::Controller,
    dir: &Path,
) -> ExperimentConfig {
    let mut measured = config.clone();
    measured.simulate = None;
    measured.base_dir = dir.to_path_buf();
    measured.source = None;
    measured.analysis.figures = false;
    measured.data = Some(ltvid::pipeline::config::DataConfig {
        csv: csv.to_path_buf().into(),
        time: "t".into(),
        input: "u".into(),
        output: "y".into(),
        scheduling: None,
        scheduling_std: None,
        capacity_ah: None,
        time_tolerance: 1e-6,
        delimiter: ',',
        delay_s: ltvid::pipeline::config::AutoOr::Value(0.0),
        reference: Some("r".into()),
        controller: Some(ltvid::pipeline::config::ControllerConfig::Given(
            controller.clone(),
        )),
        period_s: config.simulate.as_ref().map(|e| e.multisine().period_s),
    });
    measured
}

/// The rows `t, current, voltage, soc` of a simulated battery record as a CSV writes them,
/// the current multiplied by `current_sign` (`-1`: the other sign convention).
pub fn battery_rows(record: &ltvid::sim::BatteryRecord, current_sign: f64) -> Vec<[f64; 4]> {
    (0..record.t.len())
        .map(|i| {
            [
                record.t[i],
                current_sign * record.current[i],
                record.voltage[i],
                record.soc_slow[i],
            ]
        })
        .collect()
}
