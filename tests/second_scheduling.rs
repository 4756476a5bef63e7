//! A second scheduling variable (`[data] scheduling = ["soc", "temp_c"]`): a cell of known
//! circuit whose resistances fall with its temperature, `R0(soc, T) = r0(soc) - k0 (T -
//! 26)`, `R1(soc, T) = r1(soc) - k1 (T - 26)`, `tau` of the state of charge alone, so the
//! LTV model's coefficients (`b1 = -R0`, `b0 = -(R0 + R1) / tau`, `a0 = 1 / tau`) are
//! additive in the two variables. Two records of the same state-of-charge range, one cool
//! (about 22 C) and one warm (about 30 C), give one model (`pipeline::pool`); a third record
//! at 26 C, seen by neither, is predicted by it. With the state of charge alone the pooled
//! maps average the two temperatures; with both, the held-out voltage nears the noise.

use std::path::Path;

use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

use ltvid::pipeline::ExperimentConfig;
use ltvid::pipeline::pool::{pool, record_experiments};
use ltvid::pipeline::predict::predict;
use ltvid::pipeline::run_experiment;

use crate::common;
use crate::whole_output::drive_current;

const TS: f64 = 0.1;
const NOISE_V: f64 = 0.0005;
/// Ohm per kelvin of `R0` and of `R1`.
const K0: f64 = 0.0008;
const K1: f64 = 0.0006;

fn ocv(soc: f64) -> f64 {
    3.3 + 0.8 * soc + 0.04 * (12.0 * (soc - 0.5)).tanh()
}

/// `(R0, R1, tau)` at `(soc, T)`.
fn circuit(soc: f64, temp_c: f64) -> (f64, f64, f64) {
    let x = (soc - 0.5) / 0.4;
    let r0 = 0.020 - 0.004 * x + 0.003 * x * x - K0 * (temp_c - 26.0);
    let r1 = 0.015 - 0.005 * x + 0.004 * x * x - K1 * (temp_c - 26.0);
    (r0, r1, (8.0f64.ln() + 0.15 * x).exp())
}

/// A record of `n` samples from state of charge 0.9 at about `temp_c` (a slow swing of
/// 1.5 K about it), written to `dir/name.csv` with columns `t,u,y,soc,temp_c`; the
/// circuit is simulated exactly for a current held over each sample.
fn record(dir: &Path, name: &str, (n, seed): (usize, u64), temp_c: f64) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let current = drive_current(n, &mut rng);
    let noise = Normal::new(0.0, NOISE_V).unwrap();
    let (mut soc, mut v1) = (0.9, 0.0);
    let mut text = String::from("t,u,y,soc,temp_c\n");
    for (k, i) in current.iter().enumerate() {
        let t = k as f64 * TS;
        let temp = temp_c + 1.5 * (2.0 * std::f64::consts::PI * t / 700.0).sin();
        let (r0, r1, tau) = circuit(soc, temp);
        let y = ocv(soc) - r0 * i - v1 + noise.sample(&mut rng);
        text.push_str(&format!("{t:.1},{i},{y},{soc},{temp}\n"));
        let alpha = (-TS / tau).exp();
        v1 = alpha * v1 + r1 * (1.0 - alpha) * i;
        soc -= i * TS / 3600.0 / 2.9;
    }
    std::fs::write(dir.join(format!("{name}.csv")), text).unwrap();
}

/// The experiment on `dir/csv` scheduled on `scheduling` (a TOML value).
fn experiment(dir: &Path, csv: &str, scheduling: &str) -> ExperimentConfig {
    let text = format!(
        r#"name = "warm_cool"
[data]
csv = {csv}
scheduling = {scheduling}
[detrend]
mode = "large_signal"
[model]
na = 1
nb = 1
fixed = "a1"
varying = "all"
static_map = "estimate"
[estimator]
band_hz = [0.005, 1.0]
length_scale_s = 600.0
weighting = "output_error"
input_intersample = "zoh"
[analysis]
scheduling_kind = "linear"
figures = false
"#
    );
    ExperimentConfig::from_toml(&text, "cell.toml", dir).unwrap()
}

/// The pooled model of the cool and warm records scheduled on `scheduling`, and its
/// whole-output RMS error on the held-out record.
fn held_out_rms(
    dir: &Path,
    scheduling: &str,
) -> (f64, ltvid::pipeline::analyse::lpv_model::LpvModel) {
    let config = experiment(dir, r#"["cool.csv", "warm.csv"]"#, scheduling);
    let runs: Vec<_> = record_experiments(&config)
        .unwrap()
        .into_iter()
        .map(|record| {
            let run = run_experiment(&record, &mut |_| {}).unwrap();
            (record, run)
        })
        .collect();
    let model = pool(&config, &runs).unwrap().model;
    let held_out = experiment(dir, "\"mild.csv\"", scheduling);
    let whole = predict(&model, &held_out, true).unwrap().whole.unwrap();
    (whole.errors[0].rms, model)
}

#[test]
fn a_temperature_column_separates_what_the_state_of_charge_cannot() {
    let dir = common::temp_dir("second-scheduling");
    record(&dir, "cool", (12_000, 41), 22.0);
    record(&dir, "warm", (12_000, 42), 30.0);
    record(&dir, "mild", (12_000, 43), 26.0);
    record(&dir, "mild_too", (12_000, 44), 26.0);
    let (alone, _) = held_out_rms(&dir, "\"soc\"");
    // The reference: a model of one record at the held-out record's own temperature.
    let matched = run_experiment(
        &experiment(&dir, "\"mild_too.csv\"", "\"soc\""),
        &mut |_| {},
    )
    .unwrap()
    .lpv_model
    .unwrap();
    let held_out = experiment(&dir, "\"mild.csv\"", "\"soc\"");
    let matched = predict(&matched, &held_out, true)
        .unwrap()
        .whole
        .unwrap()
        .errors[0]
        .rms;
    println!("from a record at 26 C {:.3} mV", matched * 1e3);
    let (both, model) = held_out_rms(&dir, r#"["soc", "temp_c"]"#);
    println!(
        "held out at 26 C: state of charge alone {:.3} mV, with the temperature {:.3} mV",
        alone * 1e3,
        both * 1e3
    );
    let second = model.second_scheduling.as_ref().unwrap();
    assert_eq!(second.scheduling, "column temp_c");
    assert!(
        second.range[0] < 21.0 && second.range[1] > 31.0,
        "{second:?}"
    );
    // Measured: 3.59 mV from a record at 26 C, 7.06 mV pooled on the state of charge
    // alone, 4.13 mV with the temperature.
    assert!(alone > 1.6 * matched, "{alone} against {matched}");
    assert!(both < 1.3 * matched, "{both} against {matched}");
    assert!(both < 10.0 * NOISE_V, "{both}");
    // b1 = -R0 at the middle of the range, cool and warm, against the circuit.
    for temp_c in [23.0, 29.0] {
        let b1 = model
            .coefficients_at((0.7, Some(temp_c)), false)
            .unwrap()
            .into_iter()
            .find(|c| c.0 == "b1")
            .unwrap();
        let r0 = circuit(0.7, temp_c).0;
        println!(
            "b1 at soc 0.7, {temp_c} C: {:.5} ± {:.5} (truth {:.5})",
            b1.1, b1.2, -r0
        );
        assert!((b1.1 + r0).abs() < 0.05 * r0, "{b1:?} against {r0}");
    }
    // ecm_table.csv's 2-D tables: each state of charge at five temperatures, R0 and R1
    // falling with the temperature as the circuit's do.
    let (header, rows, _) = ltvid::pipeline::analyse::circuit::circuit_table(&model, -1.0)
        .unwrap()
        .unwrap();
    assert_eq!(
        header[..4],
        ["soc", "temp_c", "Open-circuit voltage [V]", "R0 [Ohm]"]
    );
    let near = rows
        .iter()
        .map(|r| r[0])
        .min_by(|a, b| (a - 0.7).abs().total_cmp(&(b - 0.7).abs()))
        .unwrap();
    let levels: Vec<&Vec<f64>> = rows.iter().filter(|r| r[0] == near).collect();
    assert_eq!(
        levels.len(),
        ltvid::pipeline::analyse::circuit::SECOND_POINTS
    );
    let (cool, warm) = (levels[0], levels[levels.len() - 1]);
    for (column, k) in [(3, K0), (4, K1)] {
        let slope = (warm[column] - cool[column]) / (warm[1] - cool[1]);
        println!(
            "{}: {:.3} mOhm/K (truth {:.3})",
            header[column],
            slope * 1e3,
            -k * 1e3
        );
        assert!((slope + k).abs() < 0.25 * k, "{}: {slope}", header[column]);
    }
    // Beyond the temperatures identified, refused without extrapolation, naming the column.
    let err = model
        .coefficients_at((0.7, Some(40.0)), false)
        .unwrap_err()
        .to_string();
    assert!(err.contains("column temp_c 40"), "{err}");
    // The held-out experiment without the column, or with another one second: the model
    // names it.
    for scheduling in ["\"soc\"", r#"["soc", "t"]"#] {
        let other = experiment(&dir, "\"mild.csv\"", scheduling);
        let err = predict(&model, &other, true).unwrap_err().to_string();
        assert!(
            err.contains("\"temp_c\"") && err.contains("second"),
            "{err}"
        );
    }
}

/// A record from memory with both scheduling signals (`run_record`, Python's
/// `ltvid.run_record(..., scheduling=(soc, temp_c))`) is the run of its CSV: the same LPV
/// model to the bit; with one of the two missing, refused by name.
#[test]
fn a_record_from_memory_with_two_scheduling_signals_is_the_run_of_its_csv() {
    use ltvid::pipeline::run::memory::{MemoryRecord, run_record};
    let dir = common::temp_dir("second-scheduling-memory");
    record(&dir, "mild", (6_000, 45), 26.0);
    let config = experiment(&dir, "\"mild.csv\"", r#"["soc", "temp_c"]"#);
    let from_file = run_experiment(&config, &mut |_| {}).unwrap();
    let text = std::fs::read_to_string(dir.join("mild.csv")).unwrap();
    let columns: Vec<Vec<f64>> = (0..5)
        .map(|c| {
            text.lines()
                .skip(1)
                .map(|l| l.split(',').nth(c).unwrap().parse().unwrap())
                .collect()
        })
        .collect();
    // The sample time as the reader derives it from the time column.
    let t = &columns[0];
    let memory = MemoryRecord {
        ts: (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64,
        u: columns[1].clone(),
        y: columns[2].clone(),
        reference: None,
        scheduling: Some(columns[3].clone()),
        scheduling_second: Some(columns[4].clone()),
    };
    let from_memory = run_record(&config, memory.clone(), &mut |_| {}).unwrap();
    assert_eq!(from_memory.lpv_model, from_file.lpv_model);
    assert!(from_file.lpv_model.unwrap().second_scheduling.is_some());
    let without = MemoryRecord {
        scheduling_second: None,
        ..memory
    };
    let err = run_record(&config, without, &mut |_| {})
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(err.contains("second column"), "{err}");
}
