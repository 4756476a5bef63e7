//! `ltvid predict LPV_JSON EXPERIMENT.toml` (`cargo xtask predict`): the LPV model's
//! coefficients along another experiment's slow trajectory, written to `prediction.csv` and
//! `prediction.json` (`docs/experiment.md`).

use std::path::Path;

use anyhow::Result;
use ltvid::pipeline::ExperimentConfig;
use ltvid::pipeline::lpv_model::LpvModel;
use ltvid::pipeline::outputs::{OutputKind, Staging};
use ltvid::pipeline::predict::{predict, prediction_csv};

/// Predict, write into `out` (default: beside the experiment's output directory,
/// `<dir>-predicted`) and print the errors against the truth when simulated.
pub fn run(model_path: &Path, path: &Path, out: Option<&Path>, allow: bool) -> Result<()> {
    let model = LpvModel::read(model_path)?;
    let config = ExperimentConfig::read(path)?;
    let dir = out.map_or_else(|| config.prediction_dir(), Path::to_path_buf);
    let mut inputs = config.inputs();
    inputs.push(model_path.to_path_buf());
    ltvid::pipeline::staging::check_target(&dir, &inputs, OutputKind::Predict)?;
    let prediction = predict(&model, &config, allow)?;
    let mut staged = Staging::new(&dir, &inputs, OutputKind::Predict)?;
    staged.write("prediction.csv", &prediction_csv(&prediction)?)?;
    let errors: serde_json::Map<String, serde_json::Value> = prediction
        .errors
        .iter()
        .map(|(name, e)| (name.clone(), serde_json::json!(e)))
        .collect();
    let summary = serde_json::json!({
        "model": model_path.display().to_string(),
        "identified_on": model.experiment,
        "range": model.range,
        "experiment": config.name,
        "extrapolated_share": prediction.extrapolated,
        "errors": errors,
    });
    staged.write(
        "prediction.json",
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    staged.commit()?;
    println!(
        "{}: the LPV model of {} along {} ({} points, {:.1} % extrapolated)",
        config.name,
        model.experiment,
        path.display(),
        prediction.t.len(),
        100.0 * prediction.extrapolated
    );
    for (name, e) in &prediction.errors {
        println!("  error {name}: {:.3} %", 100.0 * e);
    }
    println!("wrote {}", dir.join("prediction.csv").display());
    Ok(())
}
