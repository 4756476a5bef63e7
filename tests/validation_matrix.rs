//! A wrong model or corrupted data does not pass as right: on a matrix of corrupted records
//! of the shipped closed-loop systems (a skewed logger, a held input, a filtered sensor,
//! spikes, dropped samples, noise), every record whose constant coefficients are off by
//! more than 3 posterior std ends with a warning (or an error), and no clean record does.
//!
//! Each record is the shipped experiment's simulation written as a CSV with its reference
//! and read back with the shipped settings, the loop's controller and the multisine's
//! period (`[data] period_s`, which a user who designed the excitation knows).

use crate::common;

use std::path::Path;

use ltvid::estimator::Controller;
use ltvid::pipeline::config::SchedulingKind;
use ltvid::pipeline::{ExperimentConfig, run_experiment};
use ltvid::sim::{Experiment, Record, Simulated};
use rand::SeedableRng;
use rand_distr::Distribution;

fn simulate(config: &ExperimentConfig, seed_offset: u64) -> Record {
    let mut experiment = config.simulate.clone().unwrap();
    let spec = experiment.multisine_mut();
    spec.seed = spec.seed.wrapping_add(seed_offset);
    match experiment.simulate().unwrap() {
        Simulated::Loop(record) => record,
        Simulated::Battery(_) => unreachable!("closed loops only"),
    }
}

/// `y` through a second-order sensor of natural frequency `f_hz` and damping `zeta`, unit
/// gain at DC (semi-implicit Euler on 20 sub-steps per sample).
fn sensor(y: &[f64], ts: f64, f_hz: f64, zeta: f64) -> Vec<f64> {
    let w = 2.0 * std::f64::consts::PI * f_hz;
    let (mut x, mut v, h) = (y[0], 0.0, ts / 20.0);
    y.iter()
        .map(|target| {
            for _ in 0..20 {
                v += h * (w * w * (target - x) - 2.0 * zeta * w * v);
                x += h * v;
            }
            x
        })
        .collect()
}

/// The RMS of `y`'s small signal: its sample-to-sample differences' RMS over the band's
/// top, a scale for spikes and noise.
fn small_signal_rms(y: &[f64], ts: f64, f_max: f64) -> f64 {
    let d = (y.windows(2).map(|w| (w[1] - w[0]).powi(2)).sum::<f64>() / y.len() as f64).sqrt();
    d / (2.0 * std::f64::consts::PI * f_max * ts)
}

type Case = (String, Vec<f64>, Vec<f64>, Vec<f64>);

/// The corrupted versions `(name, u, y, r)` of `record` (the clean one first).
fn corruptions(record: &Record, f_max: f64) -> Vec<Case> {
    let (u, y, r, ts) = (&record.u, &record.y, &record.r, record.ts);
    let n = y.len();
    let shift = |x: &[f64], s: i64| -> Vec<f64> {
        (0..n as i64)
            .map(|i| x[(i - s).clamp(0, n as i64 - 1) as usize])
            .collect()
    };
    let hold = |x: &[f64], m: usize| -> Vec<f64> { (0..n).map(|i| x[i - i % m]).collect() };
    let scale = small_signal_rms(y, ts, f_max);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(18);
    let mut noisy = |snr_db: f64| -> Vec<f64> {
        let normal = rand_distr::Normal::new(0.0, scale * 10f64.powf(-snr_db / 20.0)).unwrap();
        y.iter().map(|v| v + normal.sample(&mut rng)).collect()
    };
    let spikes = |count: usize| -> Vec<f64> {
        let mut out = y.clone();
        for k in 0..count {
            out[n * (k + 1) / (count + 1)] += 30.0 * scale;
        }
        out
    };
    // Every `every`-th sample dropped, the time column rebuilt as uniform.
    let dropped = |every: usize| -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let keep: Vec<usize> = (0..n).filter(|i| i % every != every / 2).collect();
        let pick = |x: &[f64]| -> Vec<f64> { keep.iter().map(|i| x[*i]).collect() };
        (pick(u), pick(y), pick(r))
    };
    let mut cases: Vec<Case> = vec![("clean".into(), u.clone(), y.clone(), r.clone())];
    for s in [1i64, 2, 5, -1, -2, -5] {
        let what = if s > 0 { "behind" } else { "ahead" };
        cases.push((
            format!("y {} samples {what}", s.abs()),
            u.clone(),
            shift(y, s),
            r.clone(),
        ));
    }
    for m in [2, 4] {
        cases.push((
            format!("u held over {m} samples"),
            hold(u, m),
            y.clone(),
            r.clone(),
        ));
    }
    for (ratio, zeta) in [(0.2, 0.05), (0.5, 0.1), (1.0, 0.7)] {
        cases.push((
            format!("sensor at {:.2} f_max, zeta {zeta}", ratio),
            u.clone(),
            sensor(y, ts, ratio * f_max, zeta),
            r.clone(),
        ));
    }
    for count in [1, 3] {
        cases.push((
            format!("{count} spike(s)"),
            u.clone(),
            spikes(count),
            r.clone(),
        ));
    }
    for every in [100, 1000] {
        let (uu, yy, rr) = dropped(every);
        cases.push((format!("1 in {every} samples dropped"), uu, yy, rr));
    }
    for snr in [0.0, 10.0, 20.0, 40.0] {
        cases.push((
            format!("{snr} dB output noise"),
            u.clone(),
            noisy(snr),
            r.clone(),
        ));
    }
    let mut step = y.clone();
    for v in step.iter_mut().skip(n / 2) {
        *v += 3.0 * scale;
    }
    cases.push(("a step in y".into(), u.clone(), step, r.clone()));
    cases
}

/// The run of `config`'s settings on `(u, y, r)` read from a CSV with `controller`:
/// `Ok((constants' errors in posterior std, warning codes))` or the error.
fn run_case(
    config: &ExperimentConfig,
    controller: &Controller,
    (u, y, r): (&[f64], &[f64], &[f64]),
    ts: f64,
    truths: &[(&str, f64)],
    dir: &Path,
) -> Result<(Vec<f64>, Vec<&'static str>), String> {
    let rows: Vec<[f64; 4]> = (0..u.len())
        .map(|i| [i as f64 * ts, u[i], y[i], r[i]])
        .collect();
    let csv = dir.join("record.csv");
    common::write_rows(&csv, &rows);
    let mut measured = common::measured(config, &csv, controller, dir);
    measured.analysis.scheduling_kind = Some(SchedulingKind::Angle);
    // The baselines (frozen LTI windows) raise no warning and leave the estimate alone:
    // off, they would be a third of each run.
    measured.baseline.windows = false;
    measured.baseline.nonparametric = false;
    let run = run_experiment(&measured, &mut |_| {}).map_err(|e| e.to_string())?;
    let z = truths
        .iter()
        .map(|(name, truth)| {
            let (_, values, stds) = run.coefficients.iter().find(|c| c.0 == *name).unwrap();
            (values[0] - truth) / stds[0]
        })
        .collect();
    Ok((z, run.warnings.iter().map(|w| w.code.as_str()).collect()))
}

/// The matrix of one system: `(caught, missed, false alarms, clean records)`, printed.
fn matrix(file: &str) -> (usize, Vec<String>, Vec<String>) {
    let (mut config, controller) = common::shipped(file);
    // The joint as in `reproduce --quick` (60 s of its 200 s ramp): the matrix runs in CI.
    if let Some(Experiment::RrrJoint(e)) = config.simulate.as_mut() {
        e.duration_s = 60.0;
    }
    let f_max = config.estimator.band_hz[1];
    let dir = common::temp_dir(&format!("matrix-{file}"));
    let mut records = vec![simulate(&config, 0)];
    records.push(simulate(&config, 500));
    let truths: Vec<(&str, f64)> = {
        let t = &records[0].truth.coefficients;
        let mut out = Vec::new();
        for (index, name) in ["a0", "a1", "a2"].iter().enumerate() {
            if !config.model.varying.iter().any(|v| v == name) {
                out.push((*name, t[index][0]));
            }
        }
        out
    };
    let (mut caught, mut missed, mut false_alarms) = (0, Vec::new(), Vec::new());
    for (k, record) in records.iter().enumerate() {
        let cases = if k == 0 {
            corruptions(record, f_max)
        } else {
            vec![(
                "clean, another multisine".into(),
                record.u.clone(),
                record.y.clone(),
                record.r.clone(),
            )]
        };
        for (name, u, y, r) in cases {
            let outcome = run_case(&config, &controller, (&u, &y, &r), record.ts, &truths, &dir);
            let clean = name.starts_with("clean");
            let line = match &outcome {
                Ok((z, codes)) => format!("{file}: {name}: z {z:.1?}, warnings {codes:?}"),
                Err(e) => format!("{file}: {name}: error {e}"),
            };
            println!("{line}");
            match outcome {
                Err(_) if clean => false_alarms.push(line),
                Err(_) => caught += 1,
                Ok((_, codes)) if clean && !codes.is_empty() => false_alarms.push(line),
                Ok((z, codes)) if z.iter().any(|v| v.abs() > 3.0) => {
                    if codes.is_empty() {
                        missed.push(line);
                    } else {
                        caught += 1;
                    }
                }
                Ok(_) => {}
            }
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
    (caught, missed, false_alarms)
}

#[test]
fn corrupted_records_of_the_shipped_loops_warn_and_clean_ones_do_not() {
    let files = ["pendulum.toml", "pendulum_noisy.toml", "rrr_arm.toml"];
    let results: Vec<_> = std::thread::scope(|scope| {
        let handles: Vec<_> = files
            .iter()
            .map(|file| scope.spawn(move || matrix(file)))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let mut failures = Vec::new();
    for (file, (caught, missed, false_alarms)) in files.iter().zip(results) {
        println!(
            "{file}: caught {caught}, missed {}, false alarms {}",
            missed.len(),
            false_alarms.len()
        );
        failures.extend(missed.into_iter().map(|m| format!("missed: {m}")));
        failures.extend(
            false_alarms
                .into_iter()
                .map(|m| format!("false alarm: {m}")),
        );
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
