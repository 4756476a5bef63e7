//! A wrong model or corrupted data does not pass as right: on a matrix of corrupted records
//! of the shipped closed-loop systems (`cases.rs`: a skewed logger, a held input, a
//! filtered sensor, spikes, dropped samples, noise, wiring mistakes and wrong settings),
//! every record whose constant coefficients are off by more than 3 posterior std, or whose
//! varying ones are off by more than 3 posterior std RMS and 3 times the clean record's
//! error, ends with a warning (or an error), and no clean record does.
//!
//! Each record is the shipped experiment's simulation written as a CSV with its reference
//! and read back with the shipped settings, the loop's controller and the multisine's
//! period (`[data] period_s`, which a user who designed the excitation knows). The CI test
//! runs one strength of each corruption on one multisine; the full matrix
//! (`full_matrix`, ignored: `cargo test --release --test integration full_matrix --
//! --ignored --nocapture`) runs two other strengths on three multisines, its table in
//! docs/benchmarks.md; `full_matrix_battery` the battery stand-in's (`battery.rs`).

mod battery;
mod cases;

use cases::{Case, Level, corruptions};

use crate::common;

use std::path::Path;

use ltvid::estimator::Controller;
use ltvid::pipeline::config::SchedulingKind;
use ltvid::pipeline::{ExperimentConfig, run_experiment};
use ltvid::sim::{Experiment, Record, Simulated};

fn simulate(config: &ExperimentConfig, seed_offset: u64) -> Record {
    let mut experiment = config.simulate.clone().unwrap();
    let spec = experiment.multisine_mut();
    spec.seed = spec.seed.wrapping_add(seed_offset);
    match experiment.simulate().unwrap() {
        Simulated::Loop(record) => record,
        Simulated::Battery(_) => unreachable!("closed loops only"),
    }
}

/// What a run of a case found: each constant's error in posterior std, each varying
/// coefficient's `(RMS error in posterior std, RMS error relative to max |truth|)` over the
/// middle 80 %, and the warnings' codes.
struct Outcome {
    z: Vec<f64>,
    varying: Vec<(f64, f64)>,
    codes: Vec<&'static str>,
}

/// The run of `config`'s settings on `case` read from a CSV with `controller`, against
/// the simulated `truth` (`Err`: the run's error).
fn run_case(
    config: &ExperimentConfig,
    controller: &Controller,
    case: &Case,
    truth: &[Vec<f64>; 3],
    dir: &Path,
) -> Result<Outcome, String> {
    let rows: Vec<[f64; 4]> = (0..case.u.len())
        .map(|i| [i as f64 * case.ts, case.u[i], case.y[i], case.r[i]])
        .collect();
    let csv = dir.join("record.csv");
    common::write_rows(&csv, &rows);
    let mut measured = common::measured(config, &csv, controller, dir);
    measured.analysis.scheduling_kind = Some(SchedulingKind::Angle);
    // The baselines (frozen LTI windows) raise no warning and leave the estimate alone:
    // off, they would be a third of each run.
    measured.baseline.windows = false;
    measured.baseline.nonparametric = false;
    if let Some(edit) = &case.edit {
        edit(&mut measured);
    }
    let run = run_experiment(&measured, &mut |_| {}).map_err(|e| e.to_string())?;
    let n = truth[0].len();
    let middle: Vec<usize> = (0..run.grid.len())
        .filter(|&j| run.grid[j] >= n / 10 && run.grid[j] <= n - n / 10)
        .collect();
    let (mut z, mut varying) = (Vec::new(), Vec::new());
    for (index, name) in ["a0", "a1", "a2"].iter().enumerate() {
        let Some((_, values, stds)) = run.coefficients.iter().find(|c| c.0 == *name) else {
            continue;
        };
        let at = |j: usize| truth[index][run.grid[j].min(n - 1)];
        if measured.model.varying.iter().any(|v| v == name) {
            let rms = |f: &dyn Fn(usize) -> f64| {
                (middle.iter().map(|j| f(*j).powi(2)).sum::<f64>() / middle.len() as f64).sqrt()
            };
            let in_std = rms(&|j| (values[j] - at(j)) / stds[j]);
            let peak = truth[index].iter().fold(0.0f64, |m, v| m.max(v.abs()));
            varying.push((in_std, rms(&|j| values[j] - at(j)) / peak));
        } else {
            // A constant against the truth's mean over the middle (its value when constant).
            let mean = middle.iter().map(|j| at(*j)).sum::<f64>() / middle.len() as f64;
            z.push((values[0] - mean) / stds[0]);
        }
    }
    let codes = run.warnings.iter().map(|w| w.code.as_str()).collect();
    Ok(Outcome { z, varying, codes })
}

/// A matrix's counts: records run, records off (a constant beyond 3 std, a varying
/// coefficient beyond 3 std RMS and 3 times the clean error, or an error), those caught
/// (warned or refused), and the lines of the missed ones and of the false alarms.
#[derive(Default)]
struct Tally {
    records: usize,
    off: usize,
    caught: usize,
    missed: Vec<String>,
    false_alarms: Vec<String>,
}

impl Tally {
    /// The table's row of `file` at `level` (docs/benchmarks.md), then the missed records
    /// and the false alarms.
    fn print(&self, file: &str, level: Level) {
        println!(
            "TABLE | {file} | {level:?} | {} | {} | {} | {} | {} |",
            self.records,
            self.off,
            self.caught,
            self.missed.len(),
            self.false_alarms.len()
        );
        self.missed.iter().for_each(|m| println!("MISSED {m}"));
        self.false_alarms.iter().for_each(|m| println!("FALSE {m}"));
    }

    /// Both tallies' counts and lines.
    fn add(mut self, other: Tally) -> Tally {
        self.records += other.records;
        self.off += other.off;
        self.caught += other.caught;
        self.missed.extend(other.missed);
        self.false_alarms.extend(other.false_alarms);
        self
    }
}

/// The matrix of one system at `level` on the multisines of `seeds`, every line printed.
fn matrix(file: &str, level: Level, seeds: &[u64]) -> Tally {
    let (mut config, controller) = common::shipped(file);
    // The joint as in `reproduce --quick` (60 s of its 200 s ramp): the matrix runs in CI.
    if let Some(Experiment::RrrJoint(e)) = config.simulate.as_mut() {
        e.duration_s = 60.0;
    }
    let f_max = config.estimator.band_hz[1];
    let dir = common::temp_dir(&format!("matrix-{file}-{level:?}"));
    let (mut caught, mut missed, mut false_alarms) = (0, Vec::new(), Vec::new());
    let mut records = 0;
    for seed in seeds {
        let record = simulate(&config, *seed);
        let truth = &record.truth.coefficients;
        let mut clean_errors: Vec<f64> = Vec::new();
        let signals = (&record.u, &record.y, &record.r, record.ts);
        for case in corruptions(signals, f_max, level, *seed) {
            let outcome = run_case(&config, &controller, &case, truth, &dir);
            records += 1;
            let clean = case.name == "clean";
            let name = format!("{file} (multisine {seed}): {}", case.name);
            let line = match &outcome {
                Ok(o) => format!(
                    "{name}: z {:.1?}, varying (std, relative) {:.2?}, warnings {:?}",
                    o.z, o.varying, o.codes
                ),
                Err(e) => format!("{name}: error {e}"),
            };
            println!("{line}");
            match outcome {
                Err(_) if clean => false_alarms.push(line),
                Err(_) => caught += 1,
                Ok(o) if clean => {
                    clean_errors = o.varying.iter().map(|v| v.1).collect();
                    if !o.codes.is_empty() {
                        false_alarms.push(line);
                    }
                }
                Ok(o) => {
                    let off_varying = o
                        .varying
                        .iter()
                        .zip(&clean_errors)
                        .any(|(v, clean)| v.0 > 3.0 && v.1 > 3.0 * clean);
                    if o.z.iter().any(|v| v.abs() > 3.0) || off_varying {
                        if o.codes.is_empty() {
                            missed.push(line);
                        } else {
                            caught += 1;
                        }
                    }
                }
            }
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
    Tally {
        records,
        off: caught + missed.len(),
        caught,
        missed,
        false_alarms,
    }
}

/// The matrix of the three shipped loops at `level` on `seeds`, side by side.
fn matrices(level: Level, seeds: &[u64]) -> Vec<(&'static str, Tally)> {
    let files = ["pendulum.toml", "pendulum_noisy.toml", "rrr_arm.toml"];
    std::thread::scope(|scope| {
        let handles: Vec<_> = files
            .iter()
            .map(|file| scope.spawn(move || matrix(file, level, seeds)))
            .collect();
        files
            .iter()
            .zip(handles)
            .map(|(file, h)| (*file, h.join().unwrap()))
            .collect()
    })
}

#[test]
fn corrupted_records_of_the_shipped_loops_warn_and_clean_ones_do_not() {
    let mut failures = Vec::new();
    for (file, tally) in matrices(Level::Test, &[0, 500]) {
        println!(
            "{file}: {} records, {} off, caught {}, missed {}, false alarms {}",
            tally.records,
            tally.off,
            tally.caught,
            tally.missed.len(),
            tally.false_alarms.len()
        );
        failures.extend(tally.missed.into_iter().map(|m| format!("missed: {m}")));
        let alarms = tally.false_alarms.into_iter();
        failures.extend(alarms.map(|m| format!("false alarm: {m}")));
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The full matrix (docs/benchmarks.md): two strengths on three multisines, none the CI
/// test's.
#[test]
#[ignore = "the full matrix, about 3 minutes: run with --ignored"]
fn full_matrix() {
    for level in [Level::Weak, Level::Strong] {
        for (file, t) in matrices(level, &[7, 1100, 2300]) {
            t.print(file, level);
        }
    }
}

/// The battery stand-in's matrix (`battery.rs`) at the full matrix's strengths and seeds.
#[test]
#[ignore = "the battery's matrix, several minutes: run with --ignored"]
fn full_matrix_battery() {
    for level in [Level::Weak, Level::Strong] {
        // One thread a multisine (a run is mostly serial).
        let parts: Vec<Tally> = std::thread::scope(|scope| {
            let handles: Vec<_> = [7, 1100, 2300]
                .map(|seed| scope.spawn(move || battery::matrix(level, &[seed])))
                .into_iter()
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        let t = parts.into_iter().fold(Tally::default(), Tally::add);
        t.print("battery.toml", level);
    }
}
