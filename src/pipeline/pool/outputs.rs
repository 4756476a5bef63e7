//! The pooled model's files (`ltvid run` of an experiment with several records): `lpv.json`
//! (the one model), `whole_output_<record>.csv` (its whole output and the circuit's on each
//! record), `summary.json` and `report.md`; each record's own run is written beside it.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::pipeline::PipelineError;
use crate::pipeline::analyse::output_errors::whole_output_csv;
use crate::pipeline::analyse::scheduling::range_of;
use crate::pipeline::outputs::staging::{OutputKind, Staging};
use crate::pipeline::pool::Pooled;
use crate::pipeline::run::RunOutput;

/// The directory of each record's own run: `<dir>_<file stem>` beside the pooled one.
pub fn record_dir(dir: &Path, record_name: &str, experiment_name: &str) -> PathBuf {
    let suffix = record_name
        .strip_prefix(experiment_name)
        .unwrap_or(record_name);
    let mut name = dir.file_name().unwrap_or_default().to_os_string();
    name.push(suffix);
    dir.with_file_name(name)
}

/// `summary.json` of the pooled model: per record its name, its own run's directory,
/// samples, scheduling range and the whole-output errors; the model's range, delay, LPV
/// orders and residuals, circuit stages, and the warnings.
fn summary_json(pooled: &Pooled, runs: &[&RunOutput], dirs: &[PathBuf]) -> String {
    let model = &pooled.model;
    let records: Vec<serde_json::Value> = pooled
        .records
        .iter()
        .zip(runs)
        .zip(dirs)
        .map(|((record, run), dir)| {
            let [lo, hi] = range_of(&run.scheduling);
            serde_json::json!({
                "name": record.name,
                "run_dir": dir.display().to_string(),
                "samples": run.y.len(),
                "scheduling_range": [lo, hi],
                "whole_output": record.errors,
            })
        })
        .collect();
    let lpv: serde_json::Map<String, serde_json::Value> = model
        .varying
        .iter()
        .map(|v| {
            let value = serde_json::json!({
                "order": v.order,
                "residual_rms": v.residual_rms,
                "second": v.second,
            });
            (v.name.clone(), value)
        })
        .collect();
    let summary = serde_json::json!({
        "experiment": model.experiment,
        "records": records,
        "range": model.range,
        "delay_s": model.delay_s,
        "lpv": lpv,
        "ecm_stages": model.ecm.as_ref().map(|e| e.resistances.len()),
        "warnings": pooled.warnings,
    });
    serde_json::to_string_pretty(&summary).unwrap_or_default()
}

/// `report.md`: the records, and each model's whole-output error on each.
fn report(pooled: &Pooled, dirs: &[PathBuf]) -> String {
    let model = &pooled.model;
    let mut s = format!(
        "# {}: one model from {} records\n\nScheduling range [{:.4}, {:.4}] ({}). Each record's own run is in its directory; `lpv.json` here is the model of all of them (docs/method.md \"Several records, one model\").\n\n| coefficient | basis | order | residual RMS of the records' a(t) about g(p) |\n|---|---|---|---|\n",
        model.experiment,
        pooled.records.len(),
        model.range[0],
        model.range[1],
        model.scheduling
    );
    for v in &model.varying {
        let second = v.second.map_or(String::new(), |b| {
            let kind = if b.tensor { "times" } else { "plus" };
            format!(" {kind} z^1..{} of the second", b.degree)
        });
        let _ = writeln!(
            s,
            "| {} | {}{second} | {} | {:.4e} |",
            v.name, v.basis, v.order, v.residual_rms
        );
    }
    if let Some(second) = &model.second_scheduling {
        let _ = writeln!(
            s,
            "\nSecond scheduling variable: {}, range [{:.4}, {:.4}].",
            second.scheduling, second.range[0], second.range[1]
        );
    }
    if pooled.records.iter().all(|r| r.errors.is_empty()) {
        s.push_str("\nNo whole output: `[model] static_map` or `[baseline] ecm` makes one.\n");
    } else {
        s.push_str("\n| record | model | RMS error | in the identified range | max error | bias | own run |\n|---|---|---|---|---|---|---|\n");
    }
    for (record, dir) in pooled.records.iter().zip(dirs) {
        for e in &record.errors {
            let _ = writeln!(
                s,
                "| {} | {} | {:.4e} | {:.4e} | {:.4e} | {:+.3e} | {} |",
                record.name,
                e.model,
                e.rms,
                e.rms_in_range,
                e.max,
                e.bias,
                dir.display()
            );
        }
    }
    if let Some(ecm) = &model.ecm {
        let second = model.second_scheduling.as_ref().map(|s| &s.scheduling[..]);
        let _ = writeln!(s, "\n{}", ecm.describe(&model.scheduling, second));
    }
    if !pooled.warnings.is_empty() {
        s.push_str("\n## Warnings\n\n");
        for w in &pooled.warnings {
            let _ = writeln!(s, "- **{}**: {}", w.code, w.message);
        }
    }
    s
}

/// Write the pooled model's files into `dir` (run-atomic, `inputs` the experiment's
/// files); `runs` and `dirs` are each record's run and its directory; `impedance` the
/// sign of `[analysis] impedance`, which adds `ecm_table.csv` (the one model's circuit
/// tables, `crate::pipeline::analyse::circuit`).
pub fn write_pooled(
    pooled: &Pooled,
    (runs, dirs): (&[&RunOutput], &[PathBuf]),
    (dir, impedance): (&Path, Option<f64>),
    inputs: &[PathBuf],
) -> Result<Vec<PathBuf>, PipelineError> {
    let mut staging = Staging::new(dir, inputs, OutputKind::Run)?;
    staging.write("lpv.json", pooled.model.to_json().as_bytes())?;
    let table = match impedance {
        Some(sign) => crate::pipeline::analyse::circuit::circuit_table(&pooled.model, sign)?,
        None => None,
    };
    if let Some((header, rows, _)) = table {
        let csv = crate::pipeline::analyse::circuit::circuit_csv(&header, &rows)?;
        staging.write("ecm_table.csv", &csv)?;
    }
    for (record, run) in pooled.records.iter().zip(runs) {
        let full = record
            .full
            .as_ref()
            .map(|f| (&f.y_full[..], &f.y_full_std[..]));
        let csv = whole_output_csv(run.ts, &run.y, full, record.ecm.as_deref())?;
        staging.write(&format!("whole_output_{}.csv", record.name), &csv)?;
    }
    staging.write("summary.json", summary_json(pooled, runs, dirs).as_bytes())?;
    staging.write("report.md", report(pooled, dirs).as_bytes())?;
    staging.commit()
}

/// What [`run_records`] made: the one model, each record's experiment and run, their
/// directories, and the pooled files written.
pub struct PooledRun {
    /// The one model and its whole output on each record.
    pub pooled: Pooled,
    /// Each record's experiment and run, in the order of `[data] csv`.
    pub runs: Vec<(crate::pipeline::ExperimentConfig, RunOutput)>,
    /// Each record's output directory.
    pub dirs: Vec<PathBuf>,
    /// The pooled model's files in `dir`.
    pub written: Vec<PathBuf>,
}

/// An experiment of several records run whole: every output directory checked first,
/// each record run and written by `run_one` into [`record_dir`] (the command line shows
/// its progress there; `run_experiment` and `write_outputs` otherwise), the records side
/// by side (each run's numbers are its own alone: no sum of one depends on another), then
/// one model from all of them ([`crate::pipeline::pool::pool`]) written into `dir`. The
/// error is the first record's, in the records' order.
pub fn run_records<E: From<PipelineError> + Send>(
    config: &crate::pipeline::ExperimentConfig,
    dir: &Path,
    run_one: &(dyn Fn(&crate::pipeline::ExperimentConfig, &Path) -> Result<RunOutput, E> + Sync),
) -> Result<PooledRun, E> {
    let records = crate::pipeline::pool::record_experiments(config)?;
    let dirs: Vec<PathBuf> = records
        .iter()
        .map(|r| record_dir(dir, &r.name, &config.name))
        .collect();
    for target in std::iter::once(dir).chain(dirs.iter().map(|d| d.as_path())) {
        crate::pipeline::outputs::staging::check_target(target, &config.inputs(), OutputKind::Run)?;
    }
    let made: Vec<Result<RunOutput, E>> = records
        .par_iter()
        .zip(&dirs)
        .map(|(record, record_dir)| run_one(record, record_dir))
        .collect();
    let mut runs = Vec::with_capacity(records.len());
    for (record, run) in records.into_iter().zip(made) {
        runs.push((record, run?));
    }
    let pooled = crate::pipeline::pool::pool(config, &runs)?;
    let refs: Vec<&RunOutput> = runs.iter().map(|(_, run)| run).collect();
    let impedance = config.analysis.impedance.map(|s| s.sign());
    let written = write_pooled(&pooled, (&refs, &dirs), (dir, impedance), &config.inputs())?;
    Ok(PooledRun {
        pooled,
        runs,
        dirs,
        written,
    })
}
