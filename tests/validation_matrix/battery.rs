//! The battery stand-in in the validation matrix: the shipped cell (`configs/battery.toml`,
//! its structure as the search chooses it, `na = nb = 3`), its current, voltage and state
//! of charge written as a CSV and read back, each corruption of `cases.rs` applied (the
//! state of charge in the place of a loop's reference). Its truth is the frozen impedance
//! at the run's 7 times and 30 frequencies: a record is off when the median error there
//! exceeds both 3 posterior std and 3 times the clean record's.

use std::path::Path;

use ltvid::estimator::Intersample;
use ltvid::pipeline::config::structure::Structure;
use ltvid::pipeline::config::{
    AutoOr, DataConfig, ExperimentConfig, SchedulingColumns, SchedulingKind, StaticMapSource,
};
use ltvid::pipeline::run_experiment;
use ltvid::sim::{BatteryRecord, Experiment, Simulated};

use super::Tally;
use super::cases::{Case, Level, corruptions};
use crate::common;

/// The shipped battery with the structure its search chooses.
fn battery() -> ExperimentConfig {
    let config = ExperimentConfig::read(&common::root().join("configs/battery.toml")).unwrap();
    let names = ["a0", "a1", "a2", "b0", "b1", "b2", "b3"];
    config.with_structure(&Structure {
        na: 3,
        nb: 3,
        fixed: Some("a3".into()),
        varying: names.iter().map(|n| n.to_string()).collect(),
        intersample: Intersample::BandLimited,
    })
}

fn simulate(config: &ExperimentConfig, seed_offset: u64) -> BatteryRecord {
    let mut experiment = config.simulate.clone().unwrap();
    let spec = experiment.multisine_mut();
    spec.seed = spec.seed.wrapping_add(seed_offset);
    match experiment.simulate().unwrap() {
        Simulated::Battery(record) => record,
        Simulated::Loop(_) => unreachable!("the battery"),
    }
}

/// The run of `case` against the cell's true impedance: `(median error in posterior std,
/// median relative error)` and the warnings' codes.
fn run_case(
    config: &ExperimentConfig,
    case: &Case,
    cell: &BatteryRecord,
    dir: &Path,
) -> Result<((f64, f64), Vec<&'static str>), String> {
    let rows: Vec<[f64; 4]> = (0..case.u.len())
        .map(|i| [i as f64 * case.ts, case.u[i], case.y[i], case.r[i]])
        .collect();
    let csv = dir.join("record.csv");
    common::write_rows(&csv, &rows);
    let mut measured = config.clone();
    measured.simulate = None;
    measured.base_dir = dir.to_path_buf();
    measured.source = None;
    measured.analysis.figures = false;
    measured.analysis.scheduling_kind = Some(SchedulingKind::Linear);
    measured.baseline.windows = false;
    measured.baseline.nonparametric = false;
    measured.data = Some(DataConfig {
        csv: csv.clone().into(),
        time: "t".into(),
        input: "u".into(),
        output: "y".into(),
        scheduling: Some(SchedulingColumns::from("r")),
        scheduling_std: None,
        // A battery engineer knows the cell's capacity (`capacity_mismatch`).
        capacity_ah: match &config.simulate {
            Some(Experiment::Battery(e)) => Some(e.cell.capacity_ah),
            _ => None,
        },
        time_tolerance: 1e-6,
        delimiter: ',',
        delay_s: AutoOr::Value(0.0),
        reference: None,
        controller: None,
        period_s: config.simulate.as_ref().map(|e| e.multisine().period_s),
    });
    // And its open-circuit voltage, measured apart (`static_map_mismatch`).
    measured.model.candidates.static_map = Some(StaticMapSource::Table("ocv.csv".into()));
    if let Some(edit) = &case.edit {
        edit(&mut measured);
    }
    let run = run_experiment(&measured, &mut |_| {}).map_err(|e| e.to_string())?;
    let n = cell.t.len();
    let (mut in_std, mut relative) = (Vec::new(), Vec::new());
    for point in &run.impedance {
        let k = ((point.t_s / cell.ts).round() as usize).min(n - 1);
        let truth = cell.frozen_impedance(k, &[point.f_hz]).unwrap()[0];
        let error = (point.value - truth).norm();
        in_std.push(error / point.std_re.hypot(point.std_im).max(f64::MIN_POSITIVE));
        relative.push(error / truth.norm());
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::INFINITY)
    };
    let codes = run.warnings.iter().map(|w| w.code.as_str()).collect();
    Ok(((median(in_std), median(relative)), codes))
}

/// The battery's matrix at `level` on the multisines of `seeds`, every line printed.
pub(crate) fn matrix(level: Level, seeds: &[u64]) -> Tally {
    let config = battery();
    let Some(Experiment::Battery(experiment)) = config.simulate.as_ref() else {
        unreachable!("the battery");
    };
    let f_max = experiment.multisine.band_hz[1];
    let dir = common::temp_dir(&format!("matrix-battery-{level:?}-{seeds:?}"));
    let mut table = String::from("r,y\n");
    for j in 0..=180 {
        let soc = 0.05 + 0.9 * j as f64 / 180.0;
        table.push_str(&format!("{soc},{}\n", experiment.cell.ocv(soc).0));
    }
    std::fs::write(dir.join("ocv.csv"), table).unwrap();
    let mut tally = Tally {
        records: 0,
        off: 0,
        caught: 0,
        missed: Vec::new(),
        false_alarms: Vec::new(),
    };
    for seed in seeds {
        let cell = simulate(&config, *seed);
        let signals = (&cell.current, &cell.voltage, &cell.soc_slow, cell.ts);
        let mut clean_error = f64::INFINITY;
        for case in corruptions(signals, f_max, level, *seed) {
            let outcome = run_case(&config, &case, &cell, &dir);
            tally.records += 1;
            let clean = case.name == "clean";
            let name = format!("battery (multisine {seed}): {}", case.name);
            let line = match &outcome {
                Ok(((s, r), codes)) => {
                    format!(
                        "{name}: impedance error {s:.2} std, {:.3} %, warnings {codes:?}",
                        100.0 * r
                    )
                }
                Err(e) => format!("{name}: error {e}"),
            };
            println!("{line}");
            match outcome {
                Err(_) if clean => tally.false_alarms.push(line),
                Err(_) => tally.caught += 1,
                Ok(((_, r), codes)) if clean => {
                    clean_error = r;
                    if !codes.is_empty() {
                        tally.false_alarms.push(line);
                    }
                }
                Ok(((s, r), codes)) if s > 3.0 && r > 3.0 * clean_error => {
                    if codes.is_empty() {
                        tally.missed.push(line);
                    } else {
                        tally.caught += 1;
                    }
                }
                Ok(_) => {}
            }
        }
    }
    tally.off = tally.caught + tally.missed.len();
    std::fs::remove_dir_all(&dir).unwrap();
    tally
}
