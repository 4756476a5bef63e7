//! The model of the whole output (`[model] static_map`, `[baseline] ecm`) against a cell of
//! known circuit: `v = OCV(soc) - R0(soc) i - v1`, `tau(soc) v1' = R1(soc) i - v1`, under a
//! drive-cycle-like current (random levels held 1-20 s about a discharge mean), 0.5 mV of
//! sensor noise, identified in large-signal mode (Proposition 2: no slow part removed; a
//! smooth detrend of a drive cycle, whose current reaches down to DC, biases the model:
//! 22 mV held out with the OCV given, against 1.3 mV). The LTV model `a0 y + y' = b0 i + b1 i'` is this circuit's exactly
//! (`a0 = 1/tau`, `b0 = -(R0 + R1)/tau`, `b1 = -R0`), so the whole voltage it predicts on a
//! record it has not seen is measured against the noise, and its estimated static map
//! against the OCV.

use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

use ltvid::pipeline::ExperimentConfig;
use ltvid::pipeline::analyse::lpv_model::LpvModel;
use ltvid::pipeline::predict::predict;
use ltvid::pipeline::run_experiment;
use ltvid_analysis::full_output::ecm::Ecm;
use ltvid_analysis::full_output::static_map::StaticMap;

use crate::common;

const TS: f64 = 0.1;
pub(crate) const NOISE_V: f64 = 0.0005;

fn ocv(soc: f64) -> f64 {
    3.3 + 0.8 * soc + 0.04 * (12.0 * (soc - 0.5)).tanh()
}

/// The true cell as a one-stage circuit (polynomials in `q = (soc - 0.5) / 0.4`).
fn cell() -> Ecm {
    let knots: Vec<f64> = (0..400).map(|j| j as f64 / 399.0).collect();
    let values = knots.iter().map(|p| ocv(*p)).collect();
    Ecm {
        centre: 0.5,
        half_range: 0.4,
        r0: vec![0.020, -0.004, 0.003],
        resistances: vec![vec![0.015, -0.005, 0.004]],
        log_time_constants: vec![vec![(8.0f64).ln(), 0.15, 0.0]],
        ocv: StaticMap::new(knots, values, vec![0.0; 400]).unwrap(),
        lambda: 0.0,
        residual_rms: 0.0,
        bic: 0.0,
        evaluations: 0,
        second: None,
    }
}

/// A record of `n` samples from state of charge 0.9, written to `dir/name.csv` with
/// columns `t,u,y,soc`.
fn record(dir: &Path, name: &str, n: usize, seed: u64) {
    record_from(dir, name, (n, seed), 0.9);
}

/// A drive-cycle-like current of `n` samples: random levels of 3 A +- 4 A held 1-20 s.
pub(crate) fn drive_current(n: usize, rng: &mut impl Rng) -> Vec<f64> {
    let mut current = Vec::with_capacity(n);
    while current.len() < n {
        let level = 3.0 + rng.random_range(-4.0..4.0);
        current.extend(std::iter::repeat_n(level, rng.random_range(10..200)));
    }
    current.truncate(n);
    current
}

/// [`record`] from the state of charge `start`, the cell at rest.
pub(crate) fn record_from(dir: &Path, name: &str, (n, seed): (usize, u64), start: f64) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let current = drive_current(n, &mut rng);
    let mut charge = start;
    let soc: Vec<f64> = current
        .iter()
        .map(|i| {
            let now = charge;
            charge -= i * TS / 3600.0 / 2.9;
            now
        })
        .collect();
    let noise = Normal::new(0.0, NOISE_V).unwrap();
    let v = cell().simulate(&current, (&soc, None), TS).unwrap();
    let mut text = String::from("t,u,y,soc\n");
    for k in 0..n {
        let y = v[k] + noise.sample(&mut rng);
        text.push_str(&format!(
            "{:.1},{},{},{}\n",
            k as f64 * TS,
            current[k],
            y,
            soc[k]
        ));
    }
    std::fs::write(dir.join(format!("{name}.csv")), text).unwrap();
}

/// The experiment on `dir/csv` with `[model] static_map = static_map`.
pub(crate) fn experiment(dir: &Path, csv: &str, static_map: &str, ecm: bool) -> ExperimentConfig {
    // One file name, or a TOML list of them as it is.
    let csv = match csv.starts_with('[') {
        true => csv.to_string(),
        false => format!("{csv:?}"),
    };
    let text = format!(
        r#"name = "cell"
[data]
csv = {csv}
scheduling = "soc"
[detrend]
mode = "large_signal"
[model]
na = 1
nb = 1
fixed = "a1"
varying = "all"
static_map = {static_map}
[estimator]
band_hz = [0.005, 1.0]
length_scale_s = 600.0
weighting = "output_error"
input_intersample = "zoh"
[analysis]
impedance = "minus_b_over_a"
scheduling_kind = "linear"
figures = false
[baseline]
ecm = {ecm}
"#
    );
    ExperimentConfig::from_toml(&text, "cell.toml", dir).unwrap()
}

fn rms_over(errors: impl Iterator<Item = f64>) -> f64 {
    let (sum, count) = errors.fold((0.0, 0), |(s, c), e| (s + e * e, c + 1));
    (sum / count as f64).sqrt()
}

/// Identified on one record with the static map estimated, predicted on another. Measured:
/// the static map 12.7 mV from the OCV at worst over the middle knots, the held-out voltage
/// 3.4 mV RMS (7 noise stds; 82 % inside the band, which holds the weights' posterior, not
/// this bias), while the equivalent circuit, fitted jointly with its OCV in the time
/// domain, reaches the noise (0.50 mV). The map is fitted after the estimate, to `y - y_d`:
/// the OCV's own response to the input (its slope times the state of charge the current
/// moves) is then part of what the LTV model fits, and the low-frequency gain and the
/// map's level trade against each other (`docs/method.md`, "The full-output model"). With
/// the OCV given, the next test reaches 2.6 noise stds.
#[test]
fn the_whole_voltage_of_a_known_cell_is_predicted_to_its_noise() {
    let dir = common::temp_dir("whole-output");
    record(&dir, "identify", 24_000, 11);
    record(&dir, "held_out", 24_000, 12);
    let run = run_experiment(
        &experiment(&dir, "identify.csv", "\"estimate\"", true),
        &mut |_| {},
    )
    .unwrap();
    let model: LpvModel = run.lpv_model.clone().unwrap();
    let map = model.static_map.as_ref().unwrap();
    assert_eq!(map.source, "estimated");
    let middle: Vec<usize> = (0..map.p.len())
        .filter(|k| (5..map.p.len() - 5).contains(k))
        .collect();
    let worst = middle
        .iter()
        .map(|k| (map.y[*k] - ocv(map.p[*k])).abs())
        .fold(0.0, f64::max);
    println!(
        "static map: worst error {:.2} mV over the middle knots",
        worst * 1e3
    );

    let held_out = experiment(&dir, "held_out.csv", "\"estimate\"", true);
    let prediction = predict(&model, &held_out, true).unwrap();
    let whole = prediction.whole.unwrap();
    let (ltvid, ecm) = (&whole.errors[0], &whole.errors[1]);
    println!(
        "held out: ltvid {:.3} mV (coverage {:?}), ecm {:.3} mV ({} stages)",
        ltvid.rms * 1e3,
        ltvid.coverage_2std,
        ecm.rms * 1e3,
        model.ecm.as_ref().unwrap().resistances.len()
    );
    assert!(worst < 0.02, "{worst}");
    assert!(ltvid.rms < 10.0 * NOISE_V, "{}", ltvid.rms);
    assert!(ecm.rms < 1.1 * NOISE_V, "{}", ecm.rms);
    let (y_full, _) = whole.y_full.as_ref().unwrap();
    let direct = rms_over(whole.y_measured.iter().zip(y_full).map(|(a, b)| a - b));
    assert!((direct - ltvid.rms).abs() < 1e-12);
    assert!(
        ltvid.bins.iter().all(|b| b.2 > 0 && b.3 < 15.0 * NOISE_V),
        "{:?}",
        ltvid.bins
    );
}

/// The true OCV on 50 points of SOC 0.5-0.95, as an OCV test would give it, in
/// `dir/ocv.csv`.
fn ocv_table(dir: &Path) {
    let mut table = String::from("soc,y\n");
    for j in 0..50 {
        let soc = 0.5 + 0.45 * j as f64 / 49.0;
        table.push_str(&format!("{soc},{}\n", ocv(soc)));
    }
    std::fs::write(dir.join("ocv.csv"), table).unwrap();
}

/// `dir/name.csv` with its output column `y` times `gain` (a logger's scale error).
fn scale_output(dir: &Path, name: &str, gain: f64) {
    let path = dir.join(format!("{name}.csv"));
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    let mut out = format!("{}\n", lines.next().unwrap());
    for line in lines {
        let mut fields: Vec<String> = line.split(',').map(str::to_string).collect();
        fields[2] = (fields[2].parse::<f64>().unwrap() * gain).to_string();
        out.push_str(&fields.join(","));
        out.push('\n');
    }
    std::fs::write(path, out).unwrap();
}

/// A voltage logged with a gain, against an OCV given as a table: the voltage less the
/// model's dynamic response is the gain times the OCV (`static_map_mismatch`), on the
/// identification record (x1.2) and on a record predicted (x0.9); as logged, the gain
/// reads 1 within a few per mille and nothing warns.
#[test]
fn an_output_off_its_given_static_map_by_a_gain_is_named() {
    let dir = common::temp_dir("whole-output-gain");
    record(&dir, "logged", 16_000, 41);
    record(&dir, "scaled", 16_000, 41);
    record(&dir, "held_out", 16_000, 42);
    ocv_table(&dir);
    scale_output(&dir, "scaled", 1.2);
    scale_output(&dir, "held_out", 0.9);
    let codes = |warnings: &[ltvid::pipeline::warning::Warning]| -> Vec<String> {
        warnings
            .iter()
            .map(|w| w.code.as_str().to_string())
            .collect()
    };
    let config = experiment(&dir, "logged.csv", "\"ocv.csv\"", false);
    let logged = run_experiment(&config, &mut |_| {}).unwrap();
    let full = logged
        .whole_output
        .as_ref()
        .unwrap()
        .model
        .as_ref()
        .unwrap();
    let gain = ltvid::pipeline::analyse::full_output::static_map_gain(&logged.y, full).unwrap();
    println!("as logged: gain {gain:.5}");
    assert!((gain - 1.0).abs() < 0.01, "{gain}");
    assert!(!codes(&logged.warnings).contains(&"static_map_mismatch".into()));

    let config = experiment(&dir, "scaled.csv", "\"ocv.csv\"", false);
    let scaled = run_experiment(&config, &mut |_| {}).unwrap();
    let found = scaled
        .warnings
        .iter()
        .find(|w| w.code == "static_map_mismatch")
        .expect("the gain named");
    println!("{}", found.message);
    assert!(found.message.contains(" 1.20"), "{}", found.message);

    let model = logged.lpv_model.unwrap();
    let held_out = experiment(&dir, "held_out.csv", "\"ocv.csv\"", false);
    let prediction = predict(&model, &held_out, true).unwrap();
    assert!(codes(&prediction.warnings).contains(&"static_map_mismatch".into()));
}

/// The static map given as a table (the true OCV on 50 points, as an OCV test would give
/// it): `lpv.json` names the file, the small signal is taken from `y - h(p)`, and the
/// held-out voltage is within 3 noise stds RMS (measured 1.31 mV, 2.6 stds).
#[test]
fn a_static_map_given_as_a_table_is_used_as_it_is() {
    let dir = common::temp_dir("whole-output-table");
    record(&dir, "identify", 16_000, 21);
    record(&dir, "held_out", 16_000, 22);
    ocv_table(&dir);
    let run = run_experiment(
        &experiment(&dir, "identify.csv", "\"ocv.csv\"", false),
        &mut |_| {},
    )
    .unwrap();
    let model = run.lpv_model.unwrap();
    let map = model.static_map.as_ref().unwrap();
    assert!(map.source.ends_with("ocv.csv"), "{}", map.source);
    assert_eq!(map.p.len(), 50);
    assert!(model.ecm.is_none());
    let held_out = experiment(&dir, "held_out.csv", "\"ocv.csv\"", false);
    let whole = predict(&model, &held_out, true).unwrap().whole.unwrap();
    assert_eq!(whole.errors.len(), 1);
    println!(
        "held out, the OCV given: {:.3} mV",
        whole.errors[0].rms * 1e3
    );
    assert!(
        whole.errors[0].rms < 3.0 * NOISE_V,
        "{}",
        whole.errors[0].rms
    );
}

/// A static map needs a scheduling column, a table its columns.
#[test]
fn a_static_map_without_its_column_or_its_table_is_an_error() {
    let dir = common::temp_dir("whole-output-errors");
    record(&dir, "identify", 12_000, 31);
    std::fs::write(dir.join("bad.csv"), "state,y\n0.1,3.0\n0.9,4.0\n").unwrap();
    let error = run_experiment(
        &experiment(&dir, "identify.csv", "\"bad.csv\"", false),
        &mut |_| {},
    )
    .err()
    .unwrap()
    .to_string();
    assert!(
        error.contains("no column `soc`") && error.contains("bad.csv"),
        "{error}"
    );
    let error = run_experiment(
        &experiment(&dir, "identify.csv", "\"missing.csv\"", false),
        &mut |_| {},
    )
    .err()
    .unwrap()
    .to_string();
    assert!(error.contains("missing.csv"), "{error}");
    let mut config = experiment(&dir, "identify.csv", "\"estimate\"", false);
    config.data.as_mut().unwrap().scheduling = None;
    let error = run_experiment(&config, &mut |_| {})
        .err()
        .unwrap()
        .to_string();
    assert!(error.contains("scheduling"), "{error}");
}

/// `predict` takes the small signal as the run did (an estimated map is not taken from the
/// output first): on the identification record itself, the model `predict` identifies
/// directly for comparison is the run's, its fit the same to the bit.
#[test]
fn predict_takes_the_small_signal_as_the_run_did() {
    let dir = common::temp_dir("whole-output-small");
    record(&dir, "identify", 12_000, 41);
    let mut config = experiment(&dir, "identify.csv", "\"estimate\"", false);
    config.detrend.mode = ltvid::pipeline::config::DetrendMode::SmallSignal;
    let run = run_experiment(&config, &mut |_| {}).unwrap();
    let model = run.lpv_model.clone().unwrap();
    assert!(!model.static_map.as_ref().unwrap().taken_from_the_output());
    let output = predict(&model, &config, true).unwrap().output.unwrap();
    assert_eq!(output.direct_fit, run.fit_estimation.unwrap());
}

/// A circuit that cannot be fitted leaves the run standing: the known cell's record with
/// its current of the other sign makes every resistance negative, at every stage count and
/// degree. The run warns `circuit_not_fitted`, naming the cause, and writes the LTV model of
/// the whole output without the circuit (it failed before, taking the run with it).
#[test]
fn a_circuit_that_cannot_be_fitted_is_a_warning_not_a_failure() {
    let dir = common::temp_dir("circuit-not-fitted");
    record(&dir, "identify", 12_000, 31);
    let text = std::fs::read_to_string(dir.join("identify.csv")).unwrap();
    let mut lines = text.lines();
    let mut negated = format!("{}\n", lines.next().unwrap());
    for line in lines {
        let mut fields: Vec<String> = line.split(',').map(String::from).collect();
        fields[1] = format!("{}", -fields[1].parse::<f64>().unwrap());
        negated.push_str(&fields.join(","));
        negated.push('\n');
    }
    std::fs::write(dir.join("negated.csv"), negated).unwrap();
    let run = run_experiment(
        &experiment(&dir, "negated.csv", "\"estimate\"", true),
        &mut |_| {},
    )
    .unwrap();
    let warning = run
        .warnings
        .iter()
        .find(|w| w.code.as_str() == "circuit_not_fitted")
        .unwrap_or_else(|| panic!("{:?}", run.warnings));
    assert!(
        warning.message.contains("negative resistance"),
        "{}",
        warning.message
    );
    let model = run.lpv_model.as_ref().unwrap();
    assert!(model.ecm.is_none() && model.static_map.is_some());
    let whole = run.whole_output.as_ref().unwrap();
    assert!(whole.ecm.is_none() && whole.model.is_some());
}

/// `[data] capacity_ah`: the known cell's state of charge is counted over 2.9 Ah. Declared,
/// the clean record passes and the current read 1.2 times too large, or the voltage in the
/// current's place, is named (`capacity_mismatch`); undeclared, nothing is read.
#[test]
fn a_declared_capacity_names_a_current_that_is_not_the_current() {
    let dir = common::temp_dir("capacity");
    record(&dir, "clean", 12_000, 41);
    let text = std::fs::read_to_string(dir.join("clean.csv")).unwrap();
    let edit = |name: &str, column: &dyn Fn(&[f64]) -> [f64; 2]| {
        let mut lines = text.lines();
        let mut out = format!("{}\n", lines.next().unwrap());
        for line in lines {
            let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
            let [u, y] = column(&v);
            out.push_str(&format!("{},{u},{y},{}\n", v[0], v[3]));
        }
        std::fs::write(dir.join(format!("{name}.csv")), out).unwrap();
    };
    edit("gained", &|v| [1.2 * v[1], v[2]]);
    edit("swapped", &|v| [v[2], v[1]]);
    for (name, declared, expected) in [
        ("clean", true, false),
        ("gained", true, true),
        ("swapped", true, true),
        ("gained", false, false),
    ] {
        let mut config = experiment(&dir, &format!("{name}.csv"), "\"estimate\"", false);
        config.data.as_mut().unwrap().capacity_ah = declared.then_some(2.9);
        let run = run_experiment(&config, &mut |_| {}).unwrap();
        let warned = run
            .warnings
            .iter()
            .any(|w| w.code.as_str() == "capacity_mismatch");
        assert_eq!(
            warned, expected,
            "{name} (declared {declared}): {:?}",
            run.warnings
        );
    }
}
