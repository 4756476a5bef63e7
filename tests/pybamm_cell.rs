//! The structure search on a cell nobody here modelled (PyBaMM DFN, `Marquis2019`;
//! `tests/data/pybamm_marquis2019/README.md`): orders 1-4 x two normalisations, every free
//! coefficient varying, the chosen structure's frozen impedance against the cell's
//! operando truth at 7 states of charge x 60 frequencies, and the share of the truth its
//! ±2σ bands of noise and misfit hold.

use crate::common;

use num_complex::Complex64;
use rand::SeedableRng;
use rand_distr::Distribution;

fn data_dir() -> std::path::PathBuf {
    common::root().join("tests/data/pybamm_marquis2019")
}

/// `(t, f, Z)` of the operando truth.
fn truth() -> Vec<(f64, f64, Complex64)> {
    std::fs::read_to_string(data_dir().join("truth_operando.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|line| {
            let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
            (v[2], v[3], Complex64::new(v[4], v[5]))
        })
        .collect()
}

/// The search on the noiseless record, run once for both tests.
fn clean() -> &'static ltvid::pipeline::RunOutput {
    static CLEAN: std::sync::OnceLock<ltvid::pipeline::RunOutput> = std::sync::OnceLock::new();
    CLEAN.get_or_init(|| search(&data_dir().join("record.csv")))
}

/// The search on `csv`, as a user would write it for a cell of unknown order.
fn search(csv: &std::path::Path) -> ltvid::pipeline::RunOutput {
    let text = format!(
        r#"name = "pybamm_cell"
[data]
csv = "{}"
period_s = 200.0
[model]
na = [1, 2, 3, 4]
nb = "na"
fixed = ["a<na>", "b0"]
varying = "all"
[estimator]
band_hz = [0.005, 2.0]
length_scale_s = 260.0
[analysis]
impedance = "minus_b_over_a"
scheduling_kind = "linear"
figures = false
"#,
        csv.display()
    );
    common::run_text(&text).unwrap()
}

/// The worst state of charge's median and the largest relative error of `-B/A` against
/// the truth.
fn errors(run: &ltvid::pipeline::RunOutput) -> (f64, f64) {
    let truth = truth();
    let mut times: Vec<f64> = truth.iter().map(|p| p.0).collect();
    times.dedup();
    let (mut worst_median, mut worst_max) = (0.0f64, 0.0f64);
    for t in times {
        let points: Vec<_> = truth.iter().filter(|p| p.0 == t).collect();
        let frequencies: Vec<f64> = points.iter().map(|p| p.1).collect();
        let estimated =
            ltvid_analysis::frozen_response(&run.estimate, &[t], &frequencies, -1.0).unwrap();
        let mut relative: Vec<f64> = estimated
            .iter()
            .zip(&points)
            .map(|(e, p)| (e.value - p.2).norm() / p.2.norm())
            .collect();
        relative.sort_by(|a, b| a.total_cmp(b));
        worst_median = worst_median.max(relative[relative.len() / 2]);
        worst_max = worst_max.max(relative[relative.len() - 1]);
    }
    (worst_median, worst_max)
}

/// The share of the truth's real and imaginary parts inside `-B/A ± 2 sqrt(std^2 +
/// misfit^2)`: the posterior std and the misfit's std per part, the latter from
/// `ltvid_analysis::misfit_map` on windows of the length scale with the estimate's sensor
/// noise removed, as `impedance.csv`'s `misfit_std`.
fn coverage(run: &ltvid::pipeline::RunOutput) -> f64 {
    let truth = truth();
    let estimate = &run.estimate;
    let d = &estimate.diagnostics;
    let mut frequencies: Vec<f64> = truth.iter().map(|p| p.1).collect();
    frequencies.sort_by(|a, b| a.total_cmp(b));
    frequencies.dedup();
    let window = d.length_scale_s.clamp(
        ltvid_analysis::misfit::MIN_WINDOW_SAMPLES as f64 * estimate.sample_time_s(),
        0.5 * estimate.duration_s(),
    );
    let map = ltvid_analysis::misfit_map(
        estimate,
        &run.y_used,
        ltvid_analysis::misfit_noise_variance(estimate),
        window,
        &frequencies,
    )
    .unwrap();
    let (mut inside, mut total) = (0usize, 0usize);
    for (t, f, z) in &truth {
        let index = frequencies.iter().position(|g| g == f).unwrap();
        let value = ltvid_analysis::frozen_response(estimate, &[*t], &[*f], -1.0).unwrap()[0];
        let misfit = map.relative_at(*t, index) * value.value.norm() / 2f64.sqrt();
        for (error, std) in [
            ((value.value.re - z.re).abs(), value.std_re),
            ((value.value.im - z.im).abs(), value.std_im),
        ] {
            total += 1;
            if error <= 2.0 * (std * std + misfit * misfit).sqrt() {
                inside += 1;
            }
        }
    }
    inside as f64 / total as f64
}

fn report(label: &str, run: &ltvid::pipeline::RunOutput) -> (f64, f64) {
    let search = run.structure_search.as_ref().unwrap();
    let (median, max) = errors(run);
    println!(
        "{label}: chosen {} (criterion margin {:?}): worst-SOC median {:.2} %, max {:.2} %; warnings {:?}",
        search.chosen().structure.label(),
        search.margin(),
        100.0 * median,
        100.0 * max,
        common::codes(run)
    );
    for row in &search.candidates {
        match row {
            Ok(c) => println!(
                "  {}: C {:.1}, fit {:.4}, max rho {:.2}, settled {}",
                c.structure.label(),
                c.criterion(),
                c.fit_estimation,
                c.input_correlation.0,
                c.settled
            ),
            Err((s, why)) => println!("  {}: {why}", s.label()),
        }
    }
    (median, max)
}

/// The nonparametric baseline (`ltvid_analysis::nonparametric`, degree 3, the record's
/// 200 s periods) on the run's detrended record, at the truth's points: linearly
/// interpolated in frequency between the two excited lines around each truth frequency.
/// Returns the worst state of charge's median and max of it and of the LTV response, and
/// the interpolation's own error (the LTV response interpolated the same way against its
/// exact value: median, max).
fn against_nonparametric(run: &ltvid::pipeline::RunOutput) -> ([f64; 2], [f64; 2], [f64; 2]) {
    let np = ltvid_analysis::nonparametric_response(
        &run.u_used,
        &run.y_used,
        run.ts,
        200.0,
        [0.005, 2.0],
        3,
        -1.0,
    )
    .unwrap();
    let truth = truth();
    let mut times: Vec<f64> = truth.iter().map(|p| p.0).collect();
    times.dedup();
    let (mut worst_np, mut worst_ltv) = ([0.0f64; 2], [0.0f64; 2]);
    let mut interpolation = Vec::new();
    for t in times {
        let points: Vec<_> = truth.iter().filter(|p| p.0 == t).collect();
        let (mut e_np, mut e_ltv) = (Vec::new(), Vec::new());
        for p in &points {
            let upper = np
                .lines_hz
                .partition_point(|f| *f < p.1)
                .min(np.lines_hz.len() - 1);
            let lower = upper.saturating_sub(1);
            let (f0, f1) = (np.lines_hz[lower], np.lines_hz[upper]);
            let w = if f1 > f0 {
                ((p.1 - f0) / (f1 - f0)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let value = np.at(lower, t).0 * (1.0 - w) + np.at(upper, t).0 * w;
            e_np.push((value - p.2).norm() / p.2.norm());
            let exact =
                ltvid_analysis::frozen_response(&run.estimate, &[t], &[p.1, f0, f1], -1.0).unwrap();
            let interpolated = exact[1].value * (1.0 - w) + exact[2].value * w;
            interpolation.push((interpolated - exact[0].value).norm() / exact[0].value.norm());
            e_ltv.push((exact[0].value - p.2).norm() / p.2.norm());
        }
        for (errors, worst) in [(&mut e_np, &mut worst_np), (&mut e_ltv, &mut worst_ltv)] {
            errors.sort_by(f64::total_cmp);
            worst[0] = worst[0].max(errors[errors.len() / 2]);
            worst[1] = worst[1].max(errors[errors.len() - 1]);
        }
    }
    interpolation.sort_by(f64::total_cmp);
    let spread = [
        interpolation[interpolation.len() / 2],
        interpolation[interpolation.len() - 1],
    ];
    println!(
        "  nonparametric: worst-SOC median {:.2} %, max {:.2} %; LTV {:.2} % / {:.2} %; interpolation between lines {:.3} % / {:.2} %",
        100.0 * worst_np[0],
        100.0 * worst_np[1],
        100.0 * worst_ltv[0],
        100.0 * worst_ltv[1],
        100.0 * spread[0],
        100.0 * spread[1]
    );
    (worst_np, worst_ltv, spread)
}

#[test]
fn noiseless_the_search_gives_the_pybamm_cell_a_structure_within_2_and_8_percent() {
    let run = clean();
    let (median, max) = report("noiseless", run);
    assert!(median <= 0.02 && max <= 0.08, "{median} {max}");
    // The bands of noise and misfit hold the truth (the noise bands alone would not: the
    // residual is the model's misfit here).
    let covered = coverage(run);
    println!(
        "noiseless: ±2σ bands of noise and misfit cover {:.1} % of the truth",
        100.0 * covered
    );
    assert!(covered >= 0.9, "{covered}");
    // Beside the nonparametric baseline on the same record.
    let (np, ltv, _) = against_nonparametric(run);
    assert!(
        ltv[1] < np[1],
        "LTV worst {} against nonparametric {}",
        ltv[1],
        np[1]
    );
}

/// The goal under noise (40 dB against the RMS of the voltage's small signal, 3 seeds):
/// median <= 2 % and max <= 8 % at every state of charge, and the ±2σ bands of noise and
/// misfit hold >= 90 % of the truth. Measured on 2026-12-22: order 2 (`a2 = 1`) at every
/// seed, worst-SOC max 3.26 %, 3.64 %, 4.95 %; bands 98.9 %, 99.2 %, 96.8 %. The orders 3
/// and 4 fit the record better but their reweighting passes do not settle (at seed 1,
/// order 4's GTLS passes still moved by 470 % at the 20th), and their errors went from
/// 3.7 % to 9.7 % with rounding-level changes: the search ranks them only when no candidate
/// settled. The bands take away the smaller of GTLS's noise level and the out-of-band floor
/// (`ltvid_analysis::misfit_noise_variance`): GTLS's level holds the misfit as well (3.4
/// times the true noise std here), and with it the bands held 62 %. The nonparametric
/// baseline on the same records: worst-SOC median 2.4 %, max 58 % at every seed.
#[test]
fn with_40_db_voltage_noise_the_choice_holds_over_3_seeds() {
    let text = std::fs::read_to_string(data_dir().join("record.csv")).unwrap();
    let rows: Vec<[f64; 3]> = text
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            [v[0], v[1], v[2]]
        })
        .collect();
    // 40 dB against the RMS of the voltage's small signal (the record's detrended output).
    let clean = clean();
    let rms = (clean.y_used.iter().map(|v| v * v).sum::<f64>() / clean.y_used.len() as f64).sqrt();
    let normal = rand_distr::Normal::new(0.0, rms * 1e-2).unwrap();
    let dir = common::temp_dir("pybamm-noise");
    let write_noisy = |seed: u64| {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(40 + seed);
        let body: Vec<String> = rows
            .iter()
            .map(|r| format!("{:.2},{},{}", r[0], r[1], r[2] + normal.sample(&mut rng)))
            .collect();
        let csv = dir.join(format!("noisy-{seed}.csv"));
        std::fs::write(&csv, format!("t,u,y\n{}\n", body.join("\n"))).unwrap();
        csv
    };
    // The three searches side by side (each seed's noise from its own generator, so the
    // same records as one after another); their reports in the seeds' order.
    let runs: Vec<_> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..3u64)
            .map(|seed| {
                let csv = write_noisy(seed);
                scope.spawn(move || search(&csv))
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (seed, run) in runs.iter().enumerate() {
        let (median, max) = report(&format!("40 dB, seed {seed}"), run);
        against_nonparametric(run);
        let covered = coverage(run);
        println!(
            "40 dB, seed {seed}: ±2σ bands of noise and misfit cover {:.1} % of the truth",
            100.0 * covered
        );
        assert!(median <= 0.02 && max <= 0.08, "seed {seed}: {median} {max}");
        assert!(covered >= 0.9, "seed {seed}: {covered}");
    }
}
