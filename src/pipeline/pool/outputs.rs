//! The pooled model's files (`ltvid run` of an experiment with several records): `lpv.json`
//! (the one model), `whole_output_<record>.csv` (its whole output and the circuit's on each
//! record), `summary.json` and `report.md`; each record's own run is written beside it.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::pipeline::PipelineError;
use crate::pipeline::analyse::output_errors::whole_output_csv;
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
            let lo = run.scheduling.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = run
                .scheduling
                .iter()
                .copied()
                .fold(f64::NEG_INFINITY, f64::max);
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
            let value = serde_json::json!({"order": v.order, "residual_rms": v.residual_rms});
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
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.4e} |",
            v.name, v.basis, v.order, v.residual_rms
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
    if !pooled.warnings.is_empty() {
        s.push_str("\n## Warnings\n\n");
        for w in &pooled.warnings {
            let _ = writeln!(s, "- **{}**: {}", w.code, w.message);
        }
    }
    s
}

/// Write the pooled model's files into `dir` (run-atomic, `inputs` the experiment's
/// files); `runs` and `dirs` are each record's run and its directory.
pub fn write_pooled(
    pooled: &Pooled,
    (runs, dirs): (&[&RunOutput], &[PathBuf]),
    dir: &Path,
    inputs: &[PathBuf],
) -> Result<Vec<PathBuf>, PipelineError> {
    let mut staging = Staging::new(dir, inputs, OutputKind::Run)?;
    staging.write("lpv.json", pooled.model.to_json().as_bytes())?;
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
