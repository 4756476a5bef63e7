//! `ltvid run FILE.toml` (`cargo xtask run`), and what `reproduce` shares with it.

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use ltvid::pipeline::outputs::report::significant;
use ltvid::pipeline::{ExperimentConfig, RunOutput, run_experiment, write_outputs};

/// Run one experiment, showing its current stage on `bar` (on a terminal; elsewhere, as a
/// log, one line per stage on stdout); write its outputs. The bar is cleared when done, and
/// the returned line says the time (a finished bar's line, left on the terminal, would run
/// into the next output).
pub fn run_config(
    config: &ExperimentConfig,
    out: &Path,
    bar: &ProgressBar,
) -> Result<(RunOutput, String)> {
    let start = Instant::now();
    let mut on_stage = |name: &'static str| {
        if bar.is_hidden() {
            // stdout, the run's log: stderr holds errors alone (one line for scripts).
            println!(
                "{}: {name}... ({:.1} s)",
                config.name,
                start.elapsed().as_secs_f64()
            );
        }
        bar.set_message(format!("{name}..."));
    };
    let run = run_experiment(config, &mut on_stage)?;
    on_stage("writing outputs and figures");
    let (written, figures_ms) = write_outputs(&run, out, config.analysis.figures)
        .with_context(|| format!("writing outputs to {}", out.display()))?;
    bar.finish_and_clear();
    let line = format!(
        "done in {:.1} s: wrote {} files in {} (figures {:.0} ms)",
        start.elapsed().as_secs_f64(),
        written.len(),
        out.display(),
        figures_ms
    );
    Ok((run, line))
}

pub(crate) fn spinner(multi: &MultiProgress, name: &str) -> ProgressBar {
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

/// The tones between the lines the estimator modelled, one line each.
fn print_tones(run: &RunOutput) {
    for tone in &run.tones {
        let amplitude = tone
            .amplitude
            .map_or_else(|| "given".to_string(), |a| format!("amplitude {a:.3e}"));
        println!(
            "  tone between the lines at {:.6} Hz ({amplitude}): fitted as a disturbance beside the model",
            tone.hz
        );
    }
}

pub(crate) fn print_summary(run: &RunOutput) {
    println!("== {} ==", run.name);
    if let Some(search) = &run.structure_search {
        let margin = match (search.margin(), search.runner_up_left_out()) {
            (Some(m), Some(why)) => {
                format!(
                    ", the runner-up's criterion {:.1} lower, left out: {why}",
                    -m
                )
            }
            (Some(m), None) => format!(", criterion margin {m:.1} to the runner-up"),
            _ => String::new(),
        };
        println!(
            "  structure {} (chosen among {} candidates{margin})",
            search.chosen().structure.label(),
            search.candidates.len()
        );
    }
    print_tones(run);
    for (name, values, stds) in &run.coefficients {
        if run.is_varying(name) {
            let lo = values.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = values.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            println!(
                "  {name}(t) in [{}, {}]",
                significant(lo, 5),
                significant(hi, 5)
            );
        } else {
            println!(
                "  {name} = {} +- {:.2e}",
                significant(values[0], 7),
                stds[0]
            );
        }
    }
    match run.fit_estimation {
        Some(fit) => print!("  fit {fit:.4} (estimation)"),
        None if run.simulated.1.is_empty() => print!("  fit not computed (fit_not_computed)"),
        None => print!("  fit not computed (large-signal mode)"),
    }
    if let Some(v) = run.fit_validation {
        print!(", {v:.4} (validation)");
    }
    if run.open_loop_unstable().is_some() {
        print!(
            " of an open-loop simulation of a model unstable on part of the record (report.md says what that means)"
        );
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

/// The exit code of `ltvid run --strict` (and `cargo xtask run --strict`) when the run gave
/// warnings.
pub const STRICT_EXIT: i32 = 3;

/// `ltvid run FILE`: the exit code, 0, or with `strict` [`STRICT_EXIT`] when the run gave
/// warnings (after the outputs are written).
pub fn run(path: &Path, out: Option<&Path>, strict: bool) -> Result<i32> {
    let config = ExperimentConfig::read(path)?;
    let dir = out.map_or_else(|| config.output_dir(), Path::to_path_buf);
    if config.records().len() > 1 {
        return run_pooled(&config, &dir, strict);
    }
    // Refused before the work, not after it (the check creates nothing).
    ltvid::pipeline::outputs::staging::check_target(
        &dir,
        &config.inputs(),
        ltvid::pipeline::outputs::staging::OutputKind::Run,
    )?;
    let multi = MultiProgress::new();
    let (run, line) = run_config(&config, &dir, &spinner(&multi, &config.name))?;
    println!("{line}");
    print_summary(&run);
    Ok(strict_code(strict, &run.warnings))
}

/// [`STRICT_EXIT`] with `strict` and some warning (said on stderr), else 0.
fn strict_code(strict: bool, warnings: &[ltvid::pipeline::warning::Warning]) -> i32 {
    if strict && !warnings.is_empty() {
        eprintln!(
            "error: --strict: {} warning(s): {}",
            warnings.len(),
            warnings
                .iter()
                .map(|w| w.code.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
        return STRICT_EXIT;
    }
    0
}

/// `ltvid run` of an experiment with several records (`[data] csv = [...]`): each record's
/// run into `<dir>_<file stem>`, then one model from all of them into `dir`
/// (`ltvid::pipeline::pool::outputs::run_records`). Every directory is checked before any
/// work.
fn run_pooled(config: &ExperimentConfig, dir: &Path, strict: bool) -> Result<i32> {
    let multi = MultiProgress::new();
    // The records run side by side; each one's lines are printed once all are done, in
    // the records' order.
    let lines = std::sync::Mutex::new(Vec::new());
    let made =
        ltvid::pipeline::pool::outputs::run_records(config, dir, &|record: &ExperimentConfig,
                                                                   record_dir: &Path|
         -> Result<RunOutput> {
            let (run, line) = run_config(record, record_dir, &spinner(&multi, &record.name))?;
            let mut lines = lines
                .lock()
                .unwrap_or_else(|poisoned| poisoned.into_inner());
            lines.push((record_dir.to_path_buf(), line));
            Ok(run)
        })
        .with_context(|| format!("one model from the records of {}", config.name))?;
    let lines = lines
        .into_inner()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    for ((_, run), record_dir) in made.runs.iter().zip(&made.dirs) {
        if let Some((_, line)) = lines.iter().find(|(d, _)| d == record_dir) {
            println!("{line}");
        }
        print_summary(run);
    }
    let pooled = &made.pooled;
    println!(
        "wrote {} files in {} (one model from {} records)",
        made.written.len(),
        dir.display(),
        made.runs.len()
    );
    for record in &pooled.records {
        for e in &record.errors {
            println!(
                "  {}: {} whole output RMS error {} (in the identified range {})",
                record.name,
                e.model,
                significant(e.rms, 4),
                significant(e.rms_in_range, 4)
            );
        }
    }
    for w in &pooled.warnings {
        println!("  warning [{}]: {}", w.code, w.message);
    }
    let refs: Vec<&RunOutput> = made.runs.iter().map(|(_, run)| run).collect();
    let mut warnings: Vec<_> = refs.iter().flat_map(|r| r.warnings.clone()).collect();
    warnings.extend(pooled.warnings.clone());
    Ok(strict_code(strict, &warnings))
}
