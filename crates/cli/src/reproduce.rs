//! `ltvid reproduce` (`cargo xtask reproduce`): the paper's experiments, run concurrently, and the table of
//! this project's numbers next to the paper's, printed and written to `results.md` (the
//! README's table is that file, checked by `xtask/tests/cli.rs`).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use indicatif::{MultiProgress, ProgressBar};
use ltvid::pipeline::config::DetrendMode;
use ltvid::pipeline::predict::Prediction;
use ltvid::pipeline::{ExperimentConfig, RunOutput};

use crate::run::{print_summary, run_config, spinner};
use crate::table::results_table;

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
/// on half a turn, the measured cell (not with `quick`), and the pendulum without
/// detrending; shortened with `quick` (same experiments, fewer periods).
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
    if !quick {
        // Measured data (tests/data/pan18650pf_25C/): the whole voltage and its baseline.
        cases.push(ExperimentConfig::read(
            &configs_dir()?.join("cell_identify.toml"),
        )?);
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

/// The bar of the experiments done, with the time elapsed and the time left at the rate so
/// far (on a terminal).
fn overall_bar(multi: &MultiProgress, count: usize) -> ProgressBar {
    let style = indicatif::ProgressStyle::with_template(
        "{bar:24} {pos}/{len} experiments done, {elapsed} elapsed, about {eta} left",
    )
    .expect("valid template");
    multi.add(ProgressBar::new(count as u64).with_style(style))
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
        ltvid::pipeline::outputs::staging::check_target(
            dir,
            &config.inputs(),
            ltvid::pipeline::outputs::staging::OutputKind::Run,
        )?;
    }
    // The experiments run concurrently (each also uses rayon inside).
    let multi = MultiProgress::new();
    let overall = overall_bar(&multi, cases.len());
    let bars: Vec<ProgressBar> = cases.iter().map(|c| spinner(&multi, &c.name)).collect();
    let results: Vec<Result<(RunOutput, String)>> = std::thread::scope(|scope| {
        let handles: Vec<_> = cases
            .iter()
            .zip(&dirs)
            .zip(&bars)
            .map(|((config, dir), bar)| {
                let overall = &overall;
                scope.spawn(move || {
                    let result = run_config(config, dir, bar);
                    overall.inc(1);
                    result
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("an experiment thread panicked")))
            })
            .collect()
    });
    overall.finish_and_clear();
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
    ltvid::pipeline::outputs::staging::replace_owned_file(
        &base.join("results.md"),
        table.as_bytes(),
        crate::table::HEADER,
    )?;
    println!("wrote {}", base.join("results.md").display());
    Ok(())
}

/// The LPV predictions: `(identified run, target experiment, extrapolation allowed)` (HWFET
/// ends at a lower state of charge than US06: the record's end is predicted beyond the
/// identified range, marked).
const PREDICTIONS: [(&str, &str, bool); 3] = [
    ("pendulum", "pendulum_sine.toml", false),
    ("rrr_arm_half", "rrr_arm_half_sine.toml", false),
    ("cell_us06", "cell_hwfet.toml", true),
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
    for (identified, target, allow) in PREDICTIONS {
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
        jobs.push((model, dirs[k].join("lpv.json"), config, dir, allow));
    }
    let results: Vec<Result<(String, Prediction)>> = std::thread::scope(|scope| {
        let handles: Vec<_> = jobs
            .iter()
            .map(|(model, path, config, dir, allow)| {
                scope.spawn(move || {
                    crate::predict::predict_into(model, path, config, dir, *allow)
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
    for ((name, prediction), (model, _, _, dir, _)) in predictions.iter().zip(&jobs) {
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
