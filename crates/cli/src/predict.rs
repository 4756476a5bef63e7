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
use ltvid::pipeline::predict::figure::prediction_figure;
use ltvid::pipeline::predict::{Prediction, predict, predicted_output_csv, prediction_csv};

/// Predict, write into `out` (default: beside the experiment's output directory,
/// `<dir>-predicted`) and print the errors against the truth when simulated; the exit
/// code: 0, or with `strict` [`crate::run::STRICT_EXIT`] when the prediction gave warnings.
pub fn run(
    model_path: &Path,
    path: &Path,
    out: Option<&Path>,
    (allow, strict): (bool, bool),
) -> Result<i32> {
    let model = LpvModel::read(model_path)?;
    let config = ExperimentConfig::read(path)?;
    let dir = out.map_or_else(|| config.prediction_dir(), Path::to_path_buf);
    let prediction = predict_into(&model, model_path, &config, &dir, allow)?;
    println!(
        "{}: the LPV model of {} along {} ({} points, {:.1} % extrapolated)",
        config.name,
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
    if strict && !prediction.warnings.is_empty() {
        let codes: Vec<&str> = prediction
            .warnings
            .iter()
            .map(|w| w.code.as_str())
            .collect();
        eprintln!(
            "error: --strict: {} warning(s): {}",
            codes.len(),
            codes.join(", ")
        );
        return Ok(crate::run::STRICT_EXIT);
    }
    Ok(0)
}

/// The prediction's errors and fits in words.
pub fn summary_lines(prediction: &Prediction) -> Vec<String> {
    let mut lines = Vec::new();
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
