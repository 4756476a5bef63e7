//! `ltvid predict LPV_JSON EXPERIMENT.toml` (`cargo xtask predict`): the LPV model's
//! coefficients along another experiment's slow trajectory and, in small-signal mode, the
//! output of the LTV model they make beside a model identified directly on that record,
//! written to `prediction.csv`, `predicted_output.csv`, `prediction.json` and
//! `fig_prediction` (`docs/experiment.md`).

use std::path::Path;

use anyhow::Result;
use ltvid::pipeline::ExperimentConfig;
use ltvid::pipeline::analyse::lpv_model::LpvModel;
use ltvid::pipeline::outputs::{OutputKind, Staging};
use ltvid::pipeline::pool::outputs::record_dir;
use ltvid::pipeline::predict::figure::prediction_figure;
use ltvid::pipeline::predict::{Prediction, predict, predicted_output_csv, prediction_csv};

/// Predict along each record of `paths` (an experiment with `[data] csv = [...]` gives one
/// per file, `<name>_<stem>`), write into `out` (default: beside each experiment's output
/// directory, `<dir>-predicted`, and `<dir>-predicted_<stem>` for each file of a list;
/// with several records, `<out>/<name>` each) and print the errors; the exit code: 0, or
/// with `strict` [`crate::run::STRICT_EXIT`] when a prediction gave warnings. An
/// experiment that fails is reported and the others predicted; the run then ends with its
/// error.
pub fn run(
    model_path: &Path,
    paths: &[std::path::PathBuf],
    out: Option<&Path>,
    (allow, strict): (bool, bool),
) -> Result<i32> {
    let model = LpvModel::read(model_path)?;
    let mut codes = Vec::new();
    let mut failed = None;
    for path in paths {
        let predicted = ExperimentConfig::read(path)
            .map_err(anyhow::Error::from)
            .and_then(|config| {
                let records = config.records();
                let several = paths.len() > 1 || records.len() > 1;
                let mut warnings = Vec::new();
                for record in &records {
                    let experiment = (path.as_path(), &config, record);
                    warnings.extend(predict_one(
                        &model,
                        model_path,
                        experiment,
                        out,
                        (allow, several),
                    )?);
                }
                Ok(warnings)
            });
        match predicted {
            Ok(warnings) => codes.extend(warnings),
            Err(error) if paths.len() > 1 => {
                eprintln!("error: {}: {}", path.display(), crate::message(&error));
                failed.get_or_insert(error);
            }
            Err(error) => return Err(error),
        }
    }
    if let Some(error) = failed {
        return Err(error.context(format!("{} record(s) predicted with an error", paths.len())));
    }
    if strict && !codes.is_empty() {
        eprintln!(
            "error: --strict: {} warning(s): {}",
            codes.len(),
            codes.join(", ")
        );
        return Ok(crate::run::STRICT_EXIT);
    }
    Ok(0)
}

/// One record's prediction (`record` of the experiment `config` read from `path`;
/// `several`: `out` holds a directory per record), printed; its warning codes.
fn predict_one(
    model: &LpvModel,
    model_path: &Path,
    (path, config, record): (&Path, &ExperimentConfig, &ExperimentConfig),
    out: Option<&Path>,
    (allow, several): (bool, bool),
) -> Result<Vec<&'static str>> {
    let dir = match out {
        Some(o) if several => o.join(&record.name),
        Some(o) => o.to_path_buf(),
        None if record.name != config.name => {
            record_dir(&config.prediction_dir(), &record.name, &config.name)
        }
        None => config.prediction_dir(),
    };
    let prediction = predict_into(model, model_path, record, &dir, allow)?;
    println!(
        "{}: the LPV model of {} along {} ({} points, {:.1} % extrapolated)",
        record.name,
        model.experiment,
        path.display(),
        prediction.t.len(),
        100.0 * prediction.extrapolated
    );
    for line in summary_lines(&prediction) {
        println!("  {line}");
    }
    for w in &prediction.warnings {
        println!("  warning [{}]: {}", w.code, w.message);
    }
    println!("wrote {}", dir.join("prediction.csv").display());
    Ok(prediction
        .warnings
        .iter()
        .map(|w| w.code.as_str())
        .collect())
}

/// The prediction's errors and fits in words.
pub fn summary_lines(prediction: &Prediction) -> Vec<String> {
    let mut lines = Vec::new();
    if let Some(cutoff) = prediction.scheduling_between_lines_hz {
        lines.push(format!(
            "scheduled on the output's trend with its remainder between the excitation's lines up to {cutoff:.4} Hz ([detrend] scheduling_cutoff_hz)"
        ));
    }
    for tone in &prediction.tones {
        lines.push(format!(
            "a tone between the lines at {:.6} Hz fitted beside the model ([estimator] tones_hz)",
            tone.hz
        ));
    }
    for (name, e) in &prediction.errors {
        let direct = prediction
            .output
            .as_ref()
            .and_then(|o| o.direct_errors.iter().find(|d| &d.0 == name))
            .map_or(String::new(), |d| {
                format!(
                    " (identified directly on this record: {:.3} %)",
                    100.0 * d.1
                )
            });
        lines.push(format!("error {name}: {:.3} %{direct}", 100.0 * e));
    }
    for e in prediction.whole.iter().flat_map(|w| &w.errors) {
        lines.push(format!(
            "whole output, {}: RMS error {:.4}, max {:.4}, bias {:+.4} (output units){}",
            e.model,
            e.rms,
            e.max,
            e.bias,
            e.coverage_2std.map_or(String::new(), |c| format!(
                ", {:.1} % inside +-2 std",
                100.0 * c
            ))
        ));
    }
    if let Some(o) = &prediction.output {
        lines.push(format!(
            "fit: predicted {:.4}, identified directly on this record {:.4} (ratio {:.3})",
            o.fit,
            o.direct_fit,
            o.fit / o.direct_fit
        ));
    }
    lines
}

/// Predict `model` (read from `model_path`) along `config`'s record and write the outputs
/// into `dir`, staged: all of them or none.
pub fn predict_into(
    model: &LpvModel,
    model_path: &Path,
    config: &ExperimentConfig,
    dir: &Path,
    allow: bool,
) -> Result<Prediction> {
    let mut inputs = config.inputs();
    inputs.push(model_path.to_path_buf());
    ltvid::pipeline::outputs::staging::check_target(dir, &inputs, OutputKind::Predict)?;
    let prediction = predict(model, config, allow)?;
    let mut staged = Staging::new(dir, &inputs, OutputKind::Predict)?;
    staged.write("prediction.csv", &prediction_csv(&prediction)?)?;
    if let Some(output) = &prediction.output {
        staged.write(
            "predicted_output.csv",
            &predicted_output_csv(output, prediction.ts)?,
        )?;
    }
    if let Some(whole) = &prediction.whole {
        staged.write(
            "predicted_full_output.csv",
            &ltvid::pipeline::predict::whole::whole_prediction_csv(whole, prediction.ts)?,
        )?;
    }
    let named = |pairs: &[(String, f64)]| -> serde_json::Map<String, serde_json::Value> {
        pairs
            .iter()
            .map(|(name, e)| (name.clone(), serde_json::json!(e)))
            .collect()
    };
    let summary = serde_json::json!({
        "model": model_path.display().to_string(),
        "identified_on": model.experiment,
        "range": model.range,
        "experiment": config.name,
        "extrapolated_share": prediction.extrapolated,
        "scheduling_std": prediction.scheduling_std,
        "scheduling_between_lines_hz": prediction.scheduling_between_lines_hz,
        "tones": prediction.tones,
        "slow_part": prediction.slow_part,
        "warnings": prediction.warnings,
        "errors": named(&prediction.errors),
        "output": prediction.output.as_ref().map(|o| serde_json::json!({
            "fit": o.fit,
            "direct_fit": o.direct_fit,
            "fit_ratio": o.fit / o.direct_fit,
            "direct_errors": named(&o.direct_errors),
            "representation_error": o.representation_error,
        })),
        "whole_output": prediction.whole.as_ref().map(|w| &w.errors),
    });
    staged.write(
        "prediction.json",
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    if let Some(figure) = prediction_figure(&prediction, model) {
        ltvid::analysis::write_figure(&staged.dir().join("fig_prediction"), &figure)?;
    }
    staged.commit()?;
    Ok(prediction)
}
