//! `ltvid reproduce` (`cargo xtask reproduce`): the paper's experiments, run concurrently, and the table of
//! this project's numbers next to the paper's, printed and written to `results.md` (the
//! README's table is that file, checked by `xtask/tests/cli.rs`).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use indicatif::{MultiProgress, ProgressBar};
use ltvid::pipeline::config::DetrendMode;
use ltvid::pipeline::predict::Prediction;
use ltvid::pipeline::{ExperimentConfig, RunOutput};

use crate::run::{print_summary, run_config, spinner};

/// True when `dir` holds ltvid's shipped experiments.
fn is_repository(dir: &Path) -> bool {
    dir.join("configs/pendulum.toml").is_file() && dir.join("configs/battery.toml").is_file()
}

/// The repository whose `configs/` reproduce runs: the current directory or one above it
/// (a clone), else the clone this binary was built from; an error saying what to do when
/// neither holds them (an installed binary run elsewhere).
fn repository() -> Result<PathBuf> {
    let cwd = std::env::current_dir().unwrap_or_default();
    if let Some(found) = cwd.ancestors().find(|d| is_repository(d)) {
        return Ok(found.to_path_buf());
    }
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    if let Some(built) = crate_dir.ancestors().find(|d| is_repository(d)) {
        return Ok(built.to_path_buf());
    }
    anyhow::bail!(
        "reproduce runs the shipped experiments in a clone's configs/, and none is here or above {}: run it inside a clone of the ltvid repository, or run your own experiment with `ltvid run FILE.toml`",
        cwd.display()
    )
}

fn configs_dir() -> Result<PathBuf> {
    Ok(repository()?.join("configs"))
}

/// The experiments: the shipped pendulum, joint, noisy pendulum and battery cell, the joint
/// on half a turn, and the pendulum without detrending; shortened with `quick` (same
/// experiments, fewer periods).
fn cases(quick: bool) -> Result<Vec<ExperimentConfig>> {
    let mut cases = Vec::new();
    for file in [
        "pendulum.toml",
        "rrr_arm.toml",
        "pendulum_noisy.toml",
        "battery.toml",
        "rrr_arm_half.toml",
    ] {
        cases.push(ExperimentConfig::read(&configs_dir()?.join(file))?);
    }
    let mut large = cases[0].clone();
    large.name = "pendulum_large_signal".into();
    large.detrend.mode = DetrendMode::LargeSignal;
    cases.push(large);
    if quick {
        for config in cases.iter_mut() {
            if let Some(ltvid::sim::Experiment::Pendulum(p)) = config.simulate.as_mut() {
                p.duration_s = 200.0;
                p.setpoint = ltvid::sim::Setpoint::Ramp {
                    start_rad: -0.75 * std::f64::consts::PI,
                    rate_rad_per_s: std::f64::consts::PI / 200.0,
                };
            }
            if let Some(ltvid::sim::Experiment::RrrJoint(j)) = config.simulate.as_mut() {
                j.duration_s = 60.0;
            }
        }
    }
    Ok(cases)
}

/// The output directory of a case: `<out>/<name>`, or its config's `[output] dir`
/// (`default_out`, the repository's `out/`, for the variant that has no file).
fn output_dir(config: &ExperimentConfig, out: Option<&Path>, default_out: &Path) -> PathBuf {
    match out {
        Some(o) => o.join(&config.name),
        None if config.name == "pendulum_large_signal" => default_out.join(&config.name),
        None => config.output_dir(),
    }
}

/// `ltvid reproduce` (`cargo xtask reproduce`).
pub fn reproduce(out: Option<&Path>, quick: bool) -> Result<()> {
    let start = Instant::now();
    let default_out = repository()?.join("out");
    let cases = cases(quick)?;
    let dirs: Vec<PathBuf> = cases
        .iter()
        .map(|c| output_dir(c, out, &default_out))
        .collect();
    for (config, dir) in cases.iter().zip(&dirs) {
        ltvid::pipeline::staging::check_target(
            dir,
            &config.inputs(),
            ltvid::pipeline::staging::OutputKind::Run,
        )?;
    }
    // The experiments run concurrently (each also uses rayon inside).
    let multi = MultiProgress::new();
    let bars: Vec<ProgressBar> = cases.iter().map(|c| spinner(&multi, &c.name)).collect();
    let results: Vec<Result<(RunOutput, String)>> = std::thread::scope(|scope| {
        let handles: Vec<_> = cases
            .iter()
            .zip(&dirs)
            .zip(&bars)
            .map(|((config, dir), bar)| scope.spawn(move || run_config(config, dir, bar)))
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("an experiment thread panicked")))
            })
            .collect()
    });
    let mut runs = Vec::new();
    for (config, result) in cases.iter().zip(results) {
        let (run, line) = result.with_context(|| format!("experiment {}", config.name))?;
        println!("\n## {}\n{line}", config.name);
        print_summary(&run);
        runs.push(run);
    }
    let predictions = if quick {
        Vec::new()
    } else {
        predictions(&runs, &dirs, out)?
    };
    let table = results_table(&runs, &predictions);
    println!(
        "\n## This project vs the paper (reproduce took {:.1} s)\n\n{table}",
        start.elapsed().as_secs_f64()
    );
    let base = out.map_or(default_out, Path::to_path_buf);
    write_replacing(&base.join("results.md"), &table)?;
    println!("wrote {}", base.join("results.md").display());
    Ok(())
}

/// The LPV predictions: `(identified run, target experiment)`.
const PREDICTIONS: [(&str, &str); 2] = [
    ("pendulum", "pendulum_sine.toml"),
    ("rrr_arm_half", "rrr_arm_half_sine.toml"),
];

/// Each run's LPV model (its `lpv.json`) predicted along its target experiment, into
/// `<out>/<target>-predicted` or the target's own prediction directory, concurrently:
/// `(target name, prediction)`.
fn predictions(
    runs: &[RunOutput],
    dirs: &[PathBuf],
    out: Option<&Path>,
) -> Result<Vec<(String, Prediction)>> {
    let mut jobs = Vec::new();
    for (identified, target) in PREDICTIONS {
        let Some(k) = runs.iter().position(|r| r.name == identified) else {
            continue;
        };
        let Some(model) = runs[k].lpv_model.as_ref() else {
            anyhow::bail!("{identified} has no LPV model to predict with");
        };
        let config = ExperimentConfig::read(&configs_dir()?.join(target))?;
        let dir = match out {
            Some(o) => o.join(format!("{}-predicted", config.name)),
            None => config.prediction_dir(),
        };
        jobs.push((model, dirs[k].join("lpv.json"), config, dir));
    }
    let results: Vec<Result<(String, Prediction)>> = std::thread::scope(|scope| {
        let handles: Vec<_> = jobs
            .iter()
            .map(|(model, path, config, dir)| {
                scope.spawn(move || {
                    crate::predict::predict_into(model, path, config, dir, false)
                        .map(|p| (config.name.clone(), p))
                        .with_context(|| format!("predicting along {}", config.name))
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("a prediction panicked")))
            })
            .collect()
    });
    let predictions = results.into_iter().collect::<Result<Vec<_>>>()?;
    for ((name, prediction), (model, _, _, dir)) in predictions.iter().zip(&jobs) {
        println!(
            "\n## {name}: the LPV model of {} predicted",
            model.experiment
        );
        for line in crate::predict::summary_lines(prediction) {
            println!("{line}");
        }
        println!("wrote {}", dir.display());
    }
    Ok(predictions)
}

/// Write `text` to `path` through a temporary file and a rename (never half written).
fn write_replacing(path: &Path, text: &str) -> Result<()> {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent)?;
    }
    let temporary = path.with_extension(format!("md.{}", std::process::id()));
    std::fs::write(&temporary, text)?;
    std::fs::rename(&temporary, path)
        .with_context(|| format!("cannot move {} into place", path.display()))
}

fn error(run: &RunOutput, name: &str) -> f64 {
    run.errors
        .as_ref()
        .and_then(|e| e.coefficients.iter().find(|c| c.0 == name).map(|c| c.1))
        .unwrap_or(f64::NAN)
}

fn value(run: &RunOutput, name: &str) -> f64 {
    run.coefficients
        .iter()
        .find(|c| c.0 == name)
        .map_or(f64::NAN, |c| c.1[0])
}

fn z_score(run: &RunOutput, name: &str) -> f64 {
    run.errors
        .as_ref()
        .and_then(|e| e.z_scores.iter().find(|z| z.0 == name).map(|z| z.1))
        .unwrap_or(f64::NAN)
}

fn fits(run: &RunOutput, digits: usize) -> String {
    let show = |f: Option<f64>| f.map_or("-".into(), |v| format!("{v:.digits$}"));
    format!(
        "{} / {}",
        show(run.fit_estimation),
        show(run.fit_validation)
    )
}

/// One row of the table: quantity, this project's value, the paper's.
type Row<'a> = dyn FnMut(&str, String, &str) + 'a;

/// The rows of one experiment.
type Section = fn(&mut Row, &RunOutput);

/// The README's table (Markdown) from the runs of [`cases`] and the [`PREDICTIONS`].
pub fn results_table(runs: &[RunOutput], predictions: &[(String, Prediction)]) -> String {
    let find = |name: &str| runs.iter().find(|r| r.name == name);
    let mut s = String::from("| quantity | this project | paper |\n|---|---|---|\n");
    let mut row = |q: &str, ours: String, paper: &str| {
        let _ = writeln!(s, "| {q} | {ours} | {paper} |");
    };
    let sections: [(&str, Section); 5] = [
        ("pendulum", pendulum_rows),
        ("rrr_arm", joint_rows),
        ("pendulum_noisy", noisy_rows),
        ("pendulum_large_signal", large_signal_rows),
        ("battery", battery_rows),
    ];
    for (name, rows) in sections {
        if let Some(run) = find(name) {
            rows(&mut row, run);
        }
    }
    for (name, prediction) in predictions {
        prediction_rows(&mut row, name, prediction);
    }
    s
}

/// A prediction's rows: the varying coefficients' errors and the fit, each against the
/// model identified directly on the same record.
fn prediction_rows(row: &mut Row, name: &str, prediction: &Prediction) {
    let Some(output) = &prediction.output else {
        return;
    };
    let errors: Vec<String> = prediction
        .errors
        .iter()
        .filter(|(n, _)| n != "a2")
        .map(|(n, e)| {
            let direct = output
                .direct_errors
                .iter()
                .find(|d| &d.0 == n)
                .map_or(f64::NAN, |d| d.1);
            format!("{n} {:.2} % vs {:.2} %", 100.0 * e, 100.0 * direct)
        })
        .collect();
    row(
        &format!(
            "{name}: LPV model predicted along another setpoint vs identified directly there, RMS error / max truth"
        ),
        errors.join(", "),
        "-",
    );
    row(
        &format!("{name}: fit of the prediction vs of the model identified directly there"),
        format!("{:.3} vs {:.3}", output.fit, output.direct_fit),
        "-",
    );
}

/// `system`'s row of the LTV errors against the best window length's
/// (`[baseline] windows`), when the run has the baseline.
fn baseline_row(row: &mut Row, system: &str, run: &RunOutput) {
    let Some(baseline) = &run.baseline else {
        return;
    };
    let cells: Vec<String> = ["a0", "a1", "a2"]
        .iter()
        .filter_map(|name| {
            let (divisor, best) = baseline.best(name)?;
            Some(format!(
                "{name} {:.3} % / {:.3} % (T/{divisor})",
                100.0 * error(run, name).abs(),
                100.0 * best
            ))
        })
        .collect();
    if !cells.is_empty() {
        row(
            &format!(
                "{system}: LTV error / best frozen-LTI window's (docs/method.md \"Baselines\")"
            ),
            cells.join(", "),
            "-",
        );
    }
}

/// The pendulum's rows.
fn pendulum_rows(row: &mut Row, p: &RunOutput) {
    row(
        "pendulum: a2 (relative error)",
        format!("{:.5} ({:.1e})", value(p, "a2"), error(p, "a2")),
        "9.9993 (7e-5)",
    );
    row(
        "pendulum: a1 (error)",
        format!("{:.5} ({:.1e})", value(p, "a1"), error(p, "a1")),
        "1.0009 (9e-4)",
    );
    row(
        "pendulum: a0(t) RMS error / m g (middle 80 %)",
        format!("{:.2} %", 100.0 * error(p, "a0")),
        "-",
    );
    let poles = p.errors.as_ref().map_or(f64::NAN, |e| e.poles_median);
    row(
        "pendulum: frozen poles, median distance / sqrt(g/l)",
        format!("{:.2} %", 100.0 * poles),
        "agree",
    );
    baseline_row(row, "pendulum", p);
    row(
        "pendulum: fit through the PID, estimation / validation record (open-loop simulation)",
        format!(
            "{} ({:.2})",
            fits(p, 3),
            p.fit_open_loop.unwrap_or(f64::NAN)
        ),
        "-",
    );
}

/// The joint stand-in's rows.
fn joint_rows(row: &mut Row, j: &RunOutput) {
    row(
        "joint stand-in: fit through the PID, estimation / validation (open-loop simulation)",
        format!(
            "{} ({:.2})",
            fits(j, 3),
            j.fit_open_loop.unwrap_or(f64::NAN)
        ),
        "about 0.5 (real robot)",
    );
    row(
        "joint stand-in: a0(t), a1(t) RMS error / max truth",
        format!(
            "{:.2} %, {:.2} %",
            100.0 * error(j, "a0"),
            100.0 * error(j, "a1")
        ),
        "-",
    );
    let largest = j.poles.largest_real_part();
    let kind = if largest > 0.0 { " (unstable)" } else { "" };
    row(
        "joint stand-in: largest frozen pole real part (arm up)",
        format!("{largest:.2} 1/s{kind}"),
        "unstable up",
    );
    baseline_row(row, "joint stand-in", j);
}

/// The noisy pendulum's rows.
fn noisy_rows(row: &mut Row, n: &RunOutput) {
    let q = "pendulum, 20 dB sensor noise fed back";
    row(
        &format!("{q}: a2, a1 errors in posterior std"),
        format!("{:+.2}, {:+.2}", z_score(n, "a2"), z_score(n, "a1")),
        "-",
    );
    row(
        &format!("{q}: a0(t) RMS error / m g"),
        format!("{:.2} %", 100.0 * error(n, "a0")),
        "-",
    );
    row(
        &format!("{q}: sensor noise std, estimated / true"),
        format!(
            "{:.2e} / {:.2e}",
            n.estimate
                .diagnostics
                .sensor_noise_variance
                .map_or(f64::NAN, f64::sqrt),
            n.noise_path.true_sensor_std.unwrap_or(f64::NAN)
        ),
        "-",
    );
}

/// The rows of the pendulum without detrending.
fn large_signal_rows(row: &mut Row, l: &RunOutput) {
    row(
        "pendulum, no detrending: a2, a1 errors",
        format!("{:.1e}, {:.1e}", error(l, "a2"), error(l, "a1")),
        "-",
    );
}

/// The battery stand-in's rows (not in the paper).
fn battery_rows(row: &mut Row, b: &RunOutput) {
    let Some(errors) = &b.impedance_errors else {
        return;
    };
    let (best, worst) = errors
        .per_time
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), e| {
            (lo.min(e.max), hi.max(e.max))
        });
    if let Some(search) = &b.structure_search {
        row(
            "battery stand-in: structure chosen from the data (candidates)",
            format!(
                "{} ({})",
                search.chosen().structure.label(),
                search.candidates.len()
            ),
            "-",
        );
    }
    row(
        "battery stand-in: frozen impedance error, median / max over 7 SOCs and the band",
        format!(
            "{:.2} % / {:.1} %",
            100.0 * errors.median,
            100.0 * errors.max
        ),
        "- (not in the paper)",
    );
    row(
        "battery stand-in: worst frequency's error per SOC, smallest / largest",
        format!("{:.1} % / {:.1} %", 100.0 * best, 100.0 * worst),
        "-",
    );
    row(
        "battery stand-in (noiseless): ±2σ coverage of the truth, noise bands / noise and misfit bands",
        format!(
            "{:.1} % / {:.1} %",
            100.0 * errors.coverage,
            100.0 * errors.coverage_with_misfit
        ),
        "-",
    );
    let best_window = b.baseline.as_ref().and_then(|w| {
        w.lengths
            .iter()
            .filter_map(|l| l.impedance_errors.map(|e| (l.divisor, e)))
            .min_by(|a, b| a.1[0].total_cmp(&b.1[0]))
    });
    if let (Some((divisor, [median, max])), Some(ltv)) = (best_window, &b.impedance_errors) {
        row(
            "battery stand-in: frozen impedance error, median / max: LTV vs the best frozen-LTI window length (docs/method.md \"Baselines\")",
            format!(
                "{:.2} % / {:.1} % vs {:.2} % / {:.1} % (T/{divisor})",
                100.0 * ltv.median,
                100.0 * ltv.max,
                100.0 * median,
                100.0 * max
            ),
            "-",
        );
    }
    if let Some(np) = b.nonparametric.as_ref().filter(|np| !np.errors.is_empty()) {
        let mean = |f: &dyn Fn(&ltvid::pipeline::nonparametric::NonparametricErrors) -> f64| {
            np.errors.iter().map(f).sum::<f64>() / np.errors.len() as f64
        };
        let worst = |f: &dyn Fn(&ltvid::pipeline::nonparametric::NonparametricErrors) -> f64| {
            np.errors.iter().map(f).fold(0.0f64, f64::max)
        };
        row(
            "battery stand-in: frozen response at the 400 lines, mean of the 7 SOCs' medians / worst max: LTV vs nonparametric (docs/method.md \"Baselines\")",
            format!(
                "{:.2} % / {:.1} % vs {:.2} % / {:.1} %",
                100.0 * mean(&|e| e.ltv[0]),
                100.0 * worst(&|e| e.ltv[1]),
                100.0 * mean(&|e| e.nonparametric[0]),
                100.0 * worst(&|e| e.nonparametric[1])
            ),
            "-",
        );
    }
}
