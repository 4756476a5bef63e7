//! `cargo xtask run FILE.toml` and `cargo xtask reproduce`.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use ltvid::pipeline::config::DetrendMode;
use ltvid::pipeline::{ExperimentConfig, RunOutput, run_experiment, write_outputs};

/// Run one experiment, showing its current stage on `bar`; write its outputs.
pub fn run_config(
    config: &ExperimentConfig,
    out: &Path,
    bar: &ProgressBar,
) -> Result<(RunOutput, String)> {
    let start = Instant::now();
    let mut on_stage = |name: &'static str| bar.set_message(format!("{name}..."));
    let run = run_experiment(config, &mut on_stage)?;
    bar.set_message("writing outputs and figures...");
    let (written, figures_ms) = write_outputs(&run, out, config.analysis.figures)
        .with_context(|| format!("writing outputs to {}", out.display()))?;
    bar.finish_with_message(format!("done in {:.1} s", start.elapsed().as_secs_f64()));
    let line = format!(
        "wrote {} files in {} (figures {:.0} ms)",
        written.len(),
        out.display(),
        figures_ms
    );
    Ok((run, line))
}

fn spinner(multi: &MultiProgress, name: &str) -> ProgressBar {
    let style =
        ProgressStyle::with_template("{spinner} {prefix:>22} {msg}").expect("valid template");
    let bar = multi.add(
        ProgressBar::new_spinner()
            .with_style(style)
            .with_prefix(name.to_string()),
    );
    bar.enable_steady_tick(Duration::from_millis(100));
    bar
}

fn print_summary(run: &RunOutput) {
    println!("== {} ==", run.name);
    for (name, values, stds) in &run.coefficients {
        if run.estimate.is_varying(name).unwrap_or(false) {
            let lo = values.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = values.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            println!("  {name}(t) in [{lo:.4}, {hi:.4}]");
        } else {
            println!("  {name} = {:.6} +- {:.2e}", values[0], stds[0]);
        }
    }
    match run.fit_estimation {
        Some(fit) => print!("  fit {fit:.4} (estimation)"),
        None => print!("  fit not computed (large-signal mode)"),
    }
    if let Some(v) = run.fit_validation {
        print!(", {v:.4} (validation)");
    }
    println!();
    if let Some(errors) = &run.errors {
        for (name, err, varying) in &errors.coefficients {
            if *varying {
                println!("  error {name}(t): RMS {:.3} % of max |truth|", 100.0 * err);
            } else {
                println!("  error {name}: {err:.2e} relative");
            }
        }
        println!(
            "  frozen poles: median distance {:.3} % of {:.3}",
            100.0 * errors.poles_median,
            errors.pole_scale
        );
    }
    for w in &run.warnings {
        println!("  warning [{}]: {}", w.code, w.message);
    }
    let timings: Vec<String> = run
        .timings_ms
        .iter()
        .map(|(k, v)| format!("{k} {v:.0}"))
        .collect();
    println!("  timings (ms): {}", timings.join(", "));
}

/// The exit code of `cargo xtask run --strict` when the run gave warnings.
pub const STRICT_EXIT: i32 = 3;

/// `cargo xtask run FILE`; with `strict`, warnings end the process with [`STRICT_EXIT`]
/// (after the outputs are written).
pub fn run(path: &Path, out: Option<&Path>, strict: bool) -> Result<()> {
    let config = ExperimentConfig::read(path)?;
    let dir = out.map_or_else(|| config.output_dir(), Path::to_path_buf);
    // Refused before the work, not after it (the check creates nothing).
    ltvid::pipeline::staging::check_target(&dir, &config.inputs())?;
    let multi = MultiProgress::new();
    let (run, line) = run_config(&config, &dir, &spinner(&multi, &config.name))?;
    println!("{line}");
    print_summary(&run);
    if strict && !run.warnings.is_empty() {
        eprintln!(
            "error: --strict: {} warning(s): {}",
            run.warnings.len(),
            run.warnings
                .iter()
                .map(|w| w.code)
                .collect::<Vec<_>>()
                .join(", ")
        );
        std::process::exit(STRICT_EXIT);
    }
    Ok(())
}

fn configs_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs")
}

/// `cargo xtask reproduce`: the paper's two examples and the pendulum without detrending.
pub fn reproduce(out: Option<&Path>, quick: bool) -> Result<()> {
    let start = Instant::now();
    let mut rows = Vec::new();
    let mut cases: Vec<(String, ExperimentConfig)> = Vec::new();
    let mut dirs: Vec<PathBuf> = Vec::new();
    for file in ["pendulum.toml", "rrr_arm.toml", "pendulum_noisy.toml"] {
        let config = ExperimentConfig::read(&configs_dir().join(file))?;
        cases.push((config.name.clone(), config));
    }
    let mut large = cases[0].1.clone();
    large.name = "pendulum_large_signal".into();
    large.detrend.mode = DetrendMode::LargeSignal;
    cases.push((large.name.clone(), large));
    for (name, config) in cases.iter_mut() {
        if quick {
            // A shortened run for CI: the experiment is the same, with fewer periods.
            if let Some(ltvid::sim::Experiment::Pendulum(p)) = config.simulate.as_mut() {
                // (all pendulum variants)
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
        let dir = match out {
            Some(o) => o.join(name.as_str()),
            None => {
                if name == "pendulum_large_signal" {
                    PathBuf::from("out").join(name.as_str())
                } else {
                    config.output_dir()
                }
            }
        };
        ltvid::pipeline::staging::check_target(&dir, &config.inputs())?;
        dirs.push(dir);
    }
    // The three experiments run concurrently (each also uses rayon inside).
    let multi = MultiProgress::new();
    let bars: Vec<ProgressBar> = cases
        .iter()
        .map(|(name, _)| spinner(&multi, name))
        .collect();
    let results: Vec<Result<(RunOutput, String)>> = std::thread::scope(|scope| {
        let handles: Vec<_> = cases
            .iter()
            .zip(&dirs)
            .zip(&bars)
            .map(|(((_, config), dir), bar)| scope.spawn(move || run_config(config, dir, bar)))
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("an experiment thread panicked")))
            })
            .collect()
    });
    for ((name, _), result) in cases.iter().zip(results) {
        let (run, line) = result.with_context(|| format!("experiment {name}"))?;
        println!("\n## {name}\n{line}");
        print_summary(&run);
        rows.push(run);
    }
    println!(
        "\n## This project vs the paper (reproduce took {:.1} s)\n",
        start.elapsed().as_secs_f64()
    );
    println!("| quantity | this project | paper |");
    println!("|---|---|---|");
    let coefficient = |run: &RunOutput, name: &str| {
        run.coefficients
            .iter()
            .find(|c| c.0 == name)
            .map_or(f64::NAN, |c| c.1[0])
    };
    let error = |run: &RunOutput, name: &str| {
        run.errors
            .as_ref()
            .and_then(|e| e.coefficients.iter().find(|c| c.0 == name).map(|c| c.1))
            .unwrap_or(f64::NAN)
    };
    for run in &rows {
        match run.name.as_str() {
            "rrr_arm" => {
                println!(
                    "| joint: fit (estimation / validation) | {} / {} | about 0.5 (real robot) |",
                    run.fit_estimation.map_or("-".into(), |v| format!("{v:.3}")),
                    run.fit_validation.map_or("-".into(), |v| format!("{v:.3}"))
                );
                println!(
                    "| joint: a0(t), a1(t) RMS error / max truth | {:.2} %, {:.2} % | - (no truth) |",
                    100.0 * error(run, "a0"),
                    100.0 * error(run, "a1")
                );
                let max_re = run
                    .poles
                    .branches
                    .iter()
                    .flatten()
                    .map(|p| p.re)
                    .fold(f64::NEG_INFINITY, f64::max);
                println!(
                    "| joint: largest frozen pole real part (arm up) | {max_re:.3} 1/s | unstable up |"
                );
            }
            name => {
                println!(
                    "| {name}: a2 (rel. error) | {:.5} ({:.1e}) | 9.9993 (7e-5) |",
                    coefficient(run, "a2"),
                    error(run, "a2")
                );
                println!(
                    "| {name}: a1 (error) | {:.5} ({:.1e}) | 1.0009 (9e-4) |",
                    coefficient(run, "a1"),
                    error(run, "a1")
                );
                println!(
                    "| {name}: a0(t) RMS error / m g | {:.3} % | - |",
                    100.0 * error(run, "a0")
                );
                if let Some(e) = &run.errors {
                    println!(
                        "| {name}: frozen poles, median distance / sqrt(g/l) | {:.3} % | agree |",
                        100.0 * e.poles_median
                    );
                    if run.noise_path.true_sensor_std.is_some_and(|s| s > 0.0) {
                        print_noise_row(name, run, e);
                    }
                }
                println!(
                    "| {name}: fit (estimation / validation) | {} / {} | - |",
                    run.fit_estimation.map_or("-".into(), |v| format!("{v:.4}")),
                    run.fit_validation.map_or("-".into(), |v| format!("{v:.4}"))
                );
            }
        }
    }
    Ok(())
}

/// The reproduce row of a noisy run: the constants' errors in posterior std and the
/// estimated against the true sensor noise.
fn print_noise_row(name: &str, run: &RunOutput, errors: &ltvid::pipeline::run::TruthErrors) {
    let z: Vec<String> = errors
        .z_scores
        .iter()
        .map(|(n, z)| format!("{n} {z:+.2}"))
        .collect();
    println!(
        "| {name}: errors in posterior std; sensor noise std estimated / true | {}; {:.2e} / {:.2e} | - |",
        z.join(", "),
        run.estimate
            .diagnostics
            .sensor_noise_variance
            .map_or(f64::NAN, f64::sqrt),
        run.noise_path.true_sensor_std.unwrap_or(f64::NAN)
    );
}
