//! Model structures end to end through the CSV path and the files a user reads: degree-3
//! frozen poles in poles.csv and frozen zeros in zeros.csv, checked against the exact
//! truth of `ltvid_sim::simulate_general_ltv` without any root finder (a root `p` of the
//! true polynomial `A` is within `|A(p)| / |A'(p)|` of the estimate, to first order).

use crate::common;

use std::f64::consts::PI;
use std::path::Path;

use crate::common::{csv_experiment, read_csv, run_text, temp_dir, write_rows};
use ltvid::pipeline::write_outputs;
use ltvid::signals::MultisineSpec;
use ltvid::sim::{CoefficientFn, GeneralLtv, simulate_general_ltv};
use num_complex::Complex64;

const N: usize = 8000;
const TS: f64 = 0.05;

fn slow(mean: f64, amplitude: f64) -> impl Fn(f64) -> f64 + Sync + Copy {
    move |t| mean + amplitude * (2.0 * PI * t / (N as f64 * TS)).sin()
}

fn constant(value: f64) -> CoefficientFn<'static> {
    Box::new(move |_| value)
}

/// Simulate the ODE and write it as `dir/data.csv`, with `fourth(t)` in the `r` column.
fn write_record(
    dir: &Path,
    a: Vec<CoefficientFn<'static>>,
    b: Vec<CoefficientFn<'static>>,
    fourth: impl Fn(f64) -> f64,
) {
    let mut spec = MultisineSpec::new(100.0, [0.02, 4.0], 1.0);
    spec.lines = Some(150);
    spec.sample_rate_hz = 40.0;
    spec.seed = 5;
    let ms = spec.design().unwrap();
    let (u, y) = simulate_general_ltv(&GeneralLtv { a, b }, &ms, N, TS, 4).unwrap();
    let rows: Vec<[f64; 4]> = (0..N)
        .map(|i| {
            let t = i as f64 * TS;
            [t, u[i], y[i], fourth(t)]
        })
        .collect();
    write_rows(&dir.join("data.csv"), &rows);
}

/// `|P(p)| / |P'(p)|` for the real polynomial with ascending coefficients `c`.
fn newton_distance(c: &[f64], p: Complex64) -> f64 {
    let value: Complex64 = c
        .iter()
        .rev()
        .fold(Complex64::new(0.0, 0.0), |acc, v| acc * p + v);
    let slope: Complex64 = c
        .iter()
        .enumerate()
        .skip(1)
        .rev()
        .fold(Complex64::new(0.0, 0.0), |acc, (n, v)| {
            acc * p + *v * n as f64
        });
    value.norm() / slope.norm()
}

/// Columns `<prefix>1_re, <prefix>1_im, ...` of a CSV row as complex numbers.
fn roots_in(header: &[String], row: &[f64], prefix: &str, count: usize) -> Vec<Complex64> {
    let col = |name: String| header.iter().position(|h| *h == name).unwrap();
    (1..=count)
        .map(|b| {
            Complex64::new(
                row[col(format!("{prefix}{b}_re"))],
                row[col(format!("{prefix}{b}_im"))],
            )
        })
        .collect()
}

#[test]
fn third_order_frozen_poles_reach_poles_csv() {
    // y''' + 3 y'' + 3.5 y' + a0(t) y = u: one real pole and a complex pair at all times.
    let dir = temp_dir("third-order");
    let a0 = slow(1.5, 0.3);
    write_record(
        &dir,
        vec![Box::new(a0), constant(3.5), constant(3.0), constant(1.0)],
        vec![constant(1.0)],
        |_| 0.0,
    );
    let out = dir.join("run");
    let text = csv_experiment(&dir.join("data.csv"), &out, |t| {
        // Exact data without a trend: no detrending (the smooth term stays).
        t.replace(
            "[model]\nna = 2",
            "[detrend]\nmode = \"large_signal\"\n[model]\nna = 3",
        )
        .replace("length_scale_s = 40.0", "length_scale_s = 80.0")
    });
    let run = run_text(&text).unwrap();
    write_outputs(&run, &out, false).unwrap();
    let (header, rows) = read_csv(&out.join("poles.csv"));
    assert!(header.contains(&"p3_im".to_string()) && !header.contains(&"p4_re".to_string()));
    let mut worst = 0.0f64;
    for row in rows.iter().skip(rows.len() / 10).take(rows.len() * 8 / 10) {
        let truth = [a0(row[0]), 3.5, 3.0, 1.0];
        for p in roots_in(&header, row, "p", 3) {
            worst = worst.max(newton_distance(&truth, p) / p.norm());
        }
    }
    println!("na = 3: worst frozen-pole distance {worst:.2e} of |p|");
    assert!(worst < 1e-4, "worst relative distance {worst}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn frozen_zeros_reach_zeros_csv() {
    // a1 v' + a0(t) v = b1 i' + b0(t) i with b1 = 1 fixed: the zero is -b0(t).
    let dir = temp_dir("zeros");
    let (a0, b0) = (slow(2.0, 0.5), slow(1.5, 0.4));
    write_record(
        &dir,
        vec![Box::new(a0), constant(0.5)],
        vec![Box::new(b0), constant(1.0)],
        |_| 0.0,
    );
    let out = dir.join("run");
    let text = csv_experiment(&dir.join("data.csv"), &out, |t| {
        t.replace(
            "[model]\nna = 2",
            "[detrend]\nmode = \"large_signal\"\n[model]\nna = 1\nnb = 1\nfixed = \"b1\"",
        )
        .replace("varying = [\"a0\"]", "varying = [\"a0\", \"b0\"]")
        .replace("length_scale_s = 40.0", "length_scale_s = 80.0")
    });
    let run = run_text(&text).unwrap();
    assert!(run.warnings.is_empty(), "{:?}", run.warnings);
    write_outputs(&run, &out, false).unwrap();
    let (header, rows) = read_csv(&out.join("zeros.csv"));
    assert_eq!(header, ["t", "z1_re", "z1_im"]);
    let mut worst = 0.0f64;
    for row in rows.iter().skip(rows.len() / 10).take(rows.len() * 8 / 10) {
        let zero = roots_in(&header, row, "z", 1)[0];
        worst = worst.max((zero - Complex64::new(-b0(row[0]), 0.0)).norm() / b0(row[0]));
    }
    println!("nb = 1: worst frozen-zero error {worst:.2e} of |z|");
    assert!(worst < 1e-4, "worst relative error {worst}");
    // The pole too: -a0(t) / a1.
    let (header, rows) = read_csv(&out.join("poles.csv"));
    let row = &rows[rows.len() / 2];
    let pole = roots_in(&header, row, "p", 1)[0];
    assert!(
        (pole.re + a0(row[0]) / 0.5).abs() < 1e-4 * pole.norm(),
        "{pole}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_linear_scheduling_variable_gets_a_polynomial_lpv_fit() {
    // a0 = 2 + 0.5 p with p a slow ramp from 0 to 1 (a state of charge, say), written in the
    // CSV's fourth column: the LPV fit of a0 against p is a polynomial, not a Fourier series
    // in an angle, and recovers the line.
    let dir = temp_dir("linear-scheduling");
    let record_s = N as f64 * TS;
    let a0 = move |t: f64| 2.0 + 0.5 * t / record_s;
    write_record(
        &dir,
        vec![Box::new(a0), constant(0.5)],
        vec![constant(1.0)],
        move |t| t / record_s,
    );
    let text = csv_experiment(&dir.join("data.csv"), &dir.join("run"), |t| {
        t.replace(
            "[model]\nna = 2",
            "[detrend]\nmode = \"large_signal\"\n[model]\nna = 1",
        )
        .replace("csv = ", "scheduling = \"r\"\ncsv = ")
        .replace("length_scale_s = 40.0", "length_scale_s = 80.0")
    });
    let run = run_text(&text).unwrap();
    let (_, fit) = run.lpv.iter().find(|(name, _)| name == "a0").unwrap();
    assert!(matches!(
        fit.kind,
        ltvid::analysis::LpvKind::Polynomial { .. }
    ));
    for p in [0.15, 0.5, 0.85] {
        let error = (fit.eval(p) - (2.0 + 0.5 * p)).abs();
        assert!(error < 1e-3, "a0({p}) off by {error}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_battery_impedance_reaches_impedance_csv_and_a_nyquist_figure() {
    // The battery stand-in through the CSV path (current, voltage, SOC as the scheduling
    // column), order 3 with the output-error weights: impedance.csv against the truth.
    use ltvid::sim::BatteryExperiment;
    let dir = temp_dir("battery");
    let mut spec = MultisineSpec::new(200.0, [0.005, 2.0], 0.15);
    spec.sample_rate_hz = 20.0;
    let record = BatteryExperiment::new(spec).simulate().unwrap();
    write_rows(&dir.join("data.csv"), &common::battery_rows(&record, 1.0));
    let out = dir.join("run");
    let text = csv_experiment(&dir.join("data.csv"), &out, |t| {
        t.replace(
            "[model]\nna = 2\nvarying = [\"a0\"]",
            "[model]\nna = 3\nnb = 3\nfixed = \"a3\"\nvarying = [\"a0\", \"a1\", \"a2\", \"b0\", \"b1\", \"b2\", \"b3\"]",
        )
        .replace("csv = ", "scheduling = \"r\"\ncsv = ")
        .replace("band_hz = [0.02, 4.0]", "band_hz = [0.005, 2.0]")
        .replace(
            "length_scale_s = 40.0",
            "length_scale_s = 260.0\nweighting = \"output_error\"",
        )
        .replace(
            "figures = false",
            "figures = true\nimpedance = \"minus_b_over_a\"",
        )
    });
    let run = run_text(&text).unwrap();
    let (written, _) = write_outputs(&run, &out, true).unwrap();
    assert!(written.iter().any(|p| p.ends_with("fig_nyquist.png")));
    let (header, rows) = read_csv(&out.join("impedance.csv"));
    assert_eq!(
        header,
        ["t", "f_hz", "re", "im", "re_std", "im_std", "misfit_std"]
    );
    assert_eq!(rows.len(), 7 * 30);
    let truths: Vec<Complex64> = rows
        .iter()
        .map(|row| {
            let index = (row[0] / record.ts).round() as usize;
            record.frozen_impedance(index, &[row[1]]).unwrap()[0]
        })
        .collect();
    let mut errors: Vec<f64> = rows
        .iter()
        .zip(&truths)
        .map(|(row, truth)| (Complex64::new(row[2], row[3]) - truth).norm() / truth.norm())
        .collect();
    // Noiseless, the default GTLS: the noise check keeps least squares and the posterior
    // bands hold nothing of the order-3 misfit; the misfit column does (measured 18.8 % and
    // 90.7 %, as through configs/battery.toml).
    let covered = |with_misfit: bool| {
        let mut inside = 0;
        for (row, truth) in rows.iter().zip(&truths) {
            let m = if with_misfit { row[6] } else { 0.0 };
            inside += usize::from((row[2] - truth.re).abs() <= 2.0 * row[4].hypot(m));
            inside += usize::from((row[3] - truth.im).abs() <= 2.0 * row[5].hypot(m));
        }
        inside as f64 / (2 * rows.len()) as f64
    };
    println!(
        "coverage of the truth: noise bands {:.3}, noise and misfit {:.3}",
        covered(false),
        covered(true)
    );
    assert!(covered(false) < 0.5 && covered(true) > 0.85);
    errors.sort_by(f64::total_cmp);
    let (median, worst) = (errors[errors.len() / 2], errors[errors.len() - 1]);
    println!("battery through the pipeline: impedance error median {median:.2e}, max {worst:.2e}");
    assert!(
        median < 0.01 && worst < 0.05,
        "median {median}, max {worst}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_simulated_battery_writes_its_impedance_truth_errors_and_bode_map() {
    // configs/battery.toml through [simulate] (validation off to keep the test short): the
    // truth file is the cell's Jacobian impedance at the points of impedance.csv, computed
    // here again from the simulator, and the errors per SOC meet the goals (1 % median and
    // 5 % max at every SOC).
    let dir = temp_dir("battery_simulated");
    let text = std::fs::read_to_string(common::root().join("configs/battery.toml"))
        .unwrap()
        .replace("[analysis]\n", "[analysis]\nvalidation = false\n")
        .replace(
            "dir = \"../out/battery\"",
            &format!("dir = \"{}\"", dir.join("run").display()),
        );
    let run = run_text(&text).unwrap();
    // No OCV ripple, no tone between the lines (`tests/tones.rs`): the record is fitted as
    // it was before tones were looked for.
    assert!(run.tones.is_empty(), "{:?}", run.tones);
    let (written, _) = write_outputs(&run, &dir.join("run"), true).unwrap();
    for figure in ["fig_nyquist.png", "fig_bode_map.png"] {
        assert!(written.iter().any(|p| p.ends_with(figure)), "{figure}");
    }
    let config = common::parse(&text).unwrap();
    let Some(ltvid::sim::Experiment::Battery(experiment)) = &config.simulate else {
        panic!("a battery experiment");
    };
    let record = experiment.simulate().unwrap();
    let (header, rows) = read_csv(&dir.join("run/truth_impedance.csv"));
    assert_eq!(header, ["t", "f_hz", "re", "im"]);
    assert_eq!(rows.len(), 7 * 30);
    for row in &rows {
        let index = (row[0] / record.ts).round() as usize;
        let z = record.frozen_impedance(index, &[row[1]]).unwrap()[0];
        assert!((Complex64::new(row[2], row[3]) - z).norm() <= 1e-9 * z.norm());
    }
    // Every candidate of the search is simulated but order 3 with `b0 = 1`, where GMRES
    // stalls at a relative residual of 5e-3 with either preconditioner and the dense
    // fallback (5188 bins) is above its bound. Order 4 with `b0 = 1` stalled at 9e-3 with
    // the 8-bin preconditioner and converges with the wider one.
    let failed: Vec<String> = run
        .structure_search
        .as_ref()
        .unwrap()
        .candidates
        .iter()
        .filter_map(|c| c.as_ref().err().map(|(s, _)| s.label()))
        .collect();
    assert_eq!(
        failed,
        ["na=3 nb=3 fixed=b0 varying={a0,a1,a2,a3,b1,b2,b3} band_limited"]
    );
    let errors = run.impedance_errors.as_ref().unwrap();
    let socs: Vec<f64> = errors.per_time.iter().map(|e| e.soc).collect();
    println!("battery [simulate]: {errors:?}");
    assert!(
        (socs[0] - 0.83).abs() < 0.01 && (socs[6] - 0.25).abs() < 0.01,
        "{socs:?}"
    );
    for e in &errors.per_time {
        assert!(e.median < 0.01 && e.max < 0.05, "{e:?}");
    }
    // summary.json carries the same numbers.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("run/summary.json")).unwrap())
            .unwrap();
    let max = summary["impedance_errors"]["max_relative"]
        .as_f64()
        .unwrap();
    assert_eq!(max, errors.max);
    std::fs::remove_dir_all(&dir).unwrap();
}
