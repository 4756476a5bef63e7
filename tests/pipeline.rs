//! End to end through the library pipeline: the paper's pendulum against its accuracy
//! goals, the shipped CSV example against its truth, bad inputs, determinism.

use crate::common;

use crate::common::{read_csv, root, temp_dir};
use ltvid::estimator::Coefficient;
use ltvid::pipeline::{ExperimentConfig, run_experiment, write_outputs};

#[test]
fn pendulum_meets_the_accuracy_goals_and_poles_csv_matches_coefficients_csv() {
    let mut config = ExperimentConfig::read(&root().join("configs/pendulum.toml")).unwrap();
    config.analysis.validation = false; // the validation fit is exercised by `reproduce`
    let run = run_experiment(&config, &mut |_| {}).unwrap();
    let errors = run.errors.as_ref().unwrap();
    let get = |name: &str| errors.coefficients.iter().find(|c| c.0 == name).unwrap().1;
    assert!(get("a2").abs() <= 5e-5, "a2 relative error {}", get("a2"));
    assert!(get("a1").abs() <= 5e-4, "a1 error {}", get("a1"));
    assert!(get("a0") <= 0.006, "a0 RMS error {}", get("a0"));
    assert!(
        errors.poles_median <= 0.01,
        "pole median distance {}",
        errors.poles_median
    );
    assert!((errors.pole_scale - 9.81f64.sqrt()).abs() < 0.01 * 9.81f64.sqrt());
    // LPV: a0 = g(theta) with g(theta) ~ m g cos(theta): cos coefficient within 1 % of m g.
    let (_, fit) = run.lpv.iter().find(|(name, _)| name == "a0").unwrap();
    let (cos1, sin1) = fit.harmonic(1);
    assert!((cos1 - 98.1).abs() <= 0.01 * 98.1, "cos coefficient {cos1}");
    assert!(
        sin1.abs() <= 0.01 * 98.1 && fit.coefficients[0].abs() <= 0.01 * 98.1,
        "{:?}",
        fit.coefficients
    );

    let dir = temp_dir("pendulum");
    write_outputs(&run, &dir, false).unwrap();
    let (ch, coefficients) = read_csv(&dir.join("coefficients.csv"));
    let (ph, poles) = read_csv(&dir.join("poles.csv"));
    assert_eq!(coefficients.len(), poles.len());
    let col = |h: &[String], name: &str| h.iter().position(|x| x == name).unwrap();
    for (c, p) in coefficients.iter().zip(&poles) {
        // The closed form of the quadratic, independent of `polynomial_roots`.
        let (a0, a1, a2) = (c[col(&ch, "a0")], c[col(&ch, "a1")], c[col(&ch, "a2")]);
        let root = num_complex::Complex64::new(a1 * a1 - 4.0 * a2 * a0, 0.0).sqrt();
        let roots = [(-a1 + root) / (2.0 * a2), (-a1 - root) / (2.0 * a2)];
        for b in 0..2 {
            let pole = num_complex::Complex64::new(
                p[col(&ph, &format!("p{}_re", b + 1))],
                p[col(&ph, &format!("p{}_im", b + 1))],
            );
            let nearest = roots
                .iter()
                .map(|r| (r - pole).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(
                nearest < 1e-8 * (1.0 + pole.norm()),
                "pole {pole} vs roots {roots:?}"
            );
        }
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert!(summary["timings_ms"]["estimate"].as_f64().unwrap() > 0.0);
    assert!(summary["errors"]["a2_relative"].as_f64().unwrap().abs() <= 5e-5);
    // The bands' coverage of a0's truth, recounted from the files (coefficients.csv's a0
    // and a0_std against truth.csv's a0 at the same times, middle 80 %).
    let (th, truth) = read_csv(&dir.join("truth.csv"));
    let n = truth.len();
    let ts = truth[1][col(&th, "t")] - truth[0][col(&th, "t")];
    let (mut held, mut points) = (0, 0);
    for c in &coefficients {
        let i = (c[col(&ch, "t")] / ts).round() as usize;
        if i < n / 10 || i >= n - n / 10 {
            continue;
        }
        points += 1;
        let gap = (c[col(&ch, "a0")] - truth[i][col(&th, "a0")]).abs();
        held += usize::from(gap <= 2.0 * c[col(&ch, "a0_std")]);
    }
    let recount = held as f64 / points as f64;
    let reported = summary["errors"]["a0_coverage_2sigma"].as_f64().unwrap();
    assert!((recount - reported).abs() < 0.01, "{recount} vs {reported}");
    // The linearisation error is not in the band: it holds the truth well below 95 %.
    assert!(reported > 0.5 && reported < 0.9, "{reported}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn shipped_csv_example_recovers_its_truth() {
    let config = ExperimentConfig::read(&root().join("configs/example_csv.toml")).unwrap();
    let run = run_experiment(&config, &mut |_| {}).unwrap();
    let value = |name: &str| run.coefficients.iter().find(|c| c.0 == name).unwrap().1[0];
    // The truth: m l = 10, xi l = 1 (the simulator made the CSV), a0 along the slow trajectory.
    assert!(
        (value("a2") - 10.0).abs() / 10.0 < 5e-4,
        "a2 = {}",
        value("a2")
    );
    assert!((value("a1") - 1.0).abs() < 1e-2, "a1 = {}", value("a1"));
    let (th, truth) = read_csv(&root().join("configs/data/example_truth.csv"));
    let a0 = th.iter().position(|h| h == "a0").unwrap();
    let n = truth.len();
    let mut se = 0.0;
    let mut count = 0;
    for (i, row) in truth.iter().enumerate().take(n - n / 10).skip(n / 10) {
        let t = i as f64 * run.ts;
        se += (run.estimate.coefficient(Coefficient::a(0), t).unwrap() - row[a0]).powi(2);
        count += 1;
    }
    let rms = (se / count as f64).sqrt() / 98.1;
    assert!(rms < 0.01, "a0 RMS error {rms}");
}

/// A bad input through the whole path that writes (run, then outputs), into a directory
/// holding an older run: one clear line, and the older run intact to the byte.
fn expect_error(toml_text: &str, expected: &str) {
    let parent = temp_dir("bad");
    let dir = parent.join("run");
    let good = ExperimentConfig::read(&root().join("configs/example_csv.toml")).unwrap();
    let older = run_experiment(&good, &mut |_| {}).unwrap();
    write_outputs(&older, &dir, false).unwrap();
    let before = common::snapshot(&dir);
    let text = toml_text.replace("OUTDIR", &dir.display().to_string());
    let outcome = ExperimentConfig::from_toml(&text, "bad.toml", &root().join("configs"))
        .and_then(|config| run_experiment(&config, &mut |_| {}))
        .and_then(|run| write_outputs(&run, &dir, false).map(|_| ()));
    let err = outcome
        .expect_err("a bad input must be refused")
        .to_string();
    assert!(err.contains(expected), "message `{err}` lacks `{expected}`");
    assert!(!err.contains('\n'), "one line: `{err}`");
    assert_eq!(common::snapshot(&dir), before, "the older run is intact");
    std::fs::remove_dir_all(&parent).unwrap();
}

const BASE: &str = r#"
name = "bad"
[data]
csv = "data/example.csv"
[model]
na = 2
varying = ["a0"]
[estimator]
band_hz = [0.02, 4.0]
length_scale_s = 40.0
[output]
dir = "OUTDIR"
"#;

#[test]
fn bad_inputs_give_one_clear_line_and_no_output() {
    expect_error(
        &BASE.replace("[model]", "[model]\nbogus = 1"),
        "unknown field `bogus`",
    );
    expect_error(&BASE.replace("[model]", "[model]\nbogus = 1"), "line 6");
    expect_error(&BASE.replace("na = 2", "na = \"two\""), "invalid type");
    expect_error(
        &BASE.replace("data/example.csv", "data/missing.csv"),
        "missing.csv: cannot open",
    );
    expect_error(
        &BASE.replace("[data]", "[data]\noutput = \"theta\""),
        "no column `theta` (data.output)",
    );
    expect_error(
        &BASE.replace("band_hz = [0.02, 4.0]", "band_hz = [0.02, 60.0]"),
        "exceeds Nyquist 10 Hz",
    );
    expect_error(
        &BASE.replace("varying = [\"a0\"]", "varying = [\"a3\"]"),
        "unknown coefficient `a3`",
    );
    expect_error(
        &BASE.replace(
            "[data]\ncsv = \"data/example.csv\"",
            "[simulate]\nsystem = \"pendulum\"\n[data]\ncsv = \"x.csv\"",
        ),
        "exactly one of [simulate] and [data]",
    );
    expect_error(
        &BASE.replace("length_scale_s = 40.0", "length_scale_s = \"long\""),
        "expected a number or \"auto\"",
    );
}

#[test]
fn bad_data_files_name_the_row() {
    let dir = temp_dir("data");
    let good = std::fs::read_to_string(root().join("configs/data/example.csv")).unwrap();
    let lines: Vec<&str> = good.lines().collect();
    let write = |name: &str, lines: &[String]| {
        std::fs::write(dir.join(name), lines.join("\n")).unwrap();
    };
    let mut nan: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    nan[10] = "4.5e-1,NaN,0.1,0.1".into();
    write("nan.csv", &nan);
    let mut jitter: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
    jitter[20] = "0.97,1.0,0.1,0.1".into();
    write("jitter.csv", &jitter);
    let short: Vec<String> = lines[..40].iter().map(|l| l.to_string()).collect();
    write("short.csv", &short);
    let check = |csv: &str, expected: &str| {
        expect_error(
            &BASE.replace("data/example.csv", &dir.join(csv).display().to_string()),
            expected,
        );
    };
    check("nan.csv", "line 11, column `u`: non-finite value NaN");
    check("jitter.csv", "line 21: non-uniform time");
    // 39 samples at 20 Hz: 1.95 s cannot resolve a band starting at 0.02 Hz.
    check("short.csv", "too short for the band starting at 0.02 Hz");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn same_config_same_numbers_on_the_random_noisy_path() {
    // The simulated path with sensor noise fed back, a random multisine and random starts
    // of the crest-factor optimiser: every number is the same to the bit.
    let mut config = ExperimentConfig::read(&root().join("configs/pendulum_noisy.toml")).unwrap();
    if let Some(ltvid::sim::Experiment::Pendulum(p)) = config.simulate.as_mut() {
        p.duration_s = 200.0;
    }
    let a = run_experiment(&config, &mut |_| {}).unwrap();
    let b = run_experiment(&config, &mut |_| {}).unwrap();
    assert!(
        a.truth.as_ref().unwrap().truth.y_slow != a.y,
        "noisy, not the slow trajectory"
    );
    assert_eq!(a.y, b.y);
    assert_eq!(a.coefficients, b.coefficients);
    assert_eq!(a.fit_estimation, b.fit_estimation);
    assert_eq!(a.fit_validation, b.fit_validation);
    assert_eq!(
        a.estimate.diagnostics.sensor_noise_variance,
        b.estimate.diagnostics.sensor_noise_variance
    );
    // Another seed gives other numbers (the test would pass on a constant otherwise).
    if let Some(ltvid::sim::Experiment::Pendulum(p)) = config.simulate.as_mut() {
        p.seed += 1;
    }
    let c = run_experiment(&config, &mut |_| {}).unwrap();
    assert_ne!(a.coefficients, c.coefficients);
}

/// The truth is compared in the estimate's normalisation (issue 37, item 13): with `a2`
/// fixed to 1 the pendulum's estimate is `a_n / (m l)`, and so is the truth it is measured
/// against (before, a1 read -1210 std off a truth with `b0 = 1`). Unfixing it back gives the
/// shipped numbers; the normalisation-free frozen poles agree either way.
#[test]
fn the_truth_is_normalised_as_the_estimate_is() {
    let mut config = ExperimentConfig::read(&common::root().join("configs/pendulum.toml")).unwrap();
    config.analysis.figures = false;
    config.analysis.validation = false;
    let shipped = run_experiment(&config, &mut |_| {}).unwrap();
    config.model.fixed = Some("a2".into());
    let run = run_experiment(&config, &mut |_| {}).unwrap();
    let errors = run.errors.as_ref().unwrap();
    println!(
        "fixed a2: {:?}, z {:?}",
        errors.coefficients, errors.z_scores
    );
    assert!(
        errors
            .z_scores
            .iter()
            .all(|z| z.0 != "a2" && z.1.is_finite()),
        "{:?}",
        errors.z_scores
    );
    let z_a1 = errors.z_scores.iter().find(|z| z.0 == "a1").unwrap().1;
    assert!(z_a1.abs() < 5.0, "a1 {z_a1} std");
    let a0 = errors.coefficients.iter().find(|c| c.0 == "a0").unwrap().1;
    let a0_shipped = shipped
        .errors
        .as_ref()
        .unwrap()
        .coefficients
        .iter()
        .find(|c| c.0 == "a0")
        .unwrap()
        .1;
    assert!(a0 < 2.0 * a0_shipped + 1e-3, "a0 {a0} against {a0_shipped}");
    let poles = (
        errors.poles_median,
        shipped.errors.as_ref().unwrap().poles_median,
    );
    assert!((poles.0 - poles.1).abs() < 0.01, "{poles:?}");
}
