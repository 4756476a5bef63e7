//! `cargo xtask simulate FILE.toml --out DIR`: simulate the `[simulate]` section and write
//! `data.csv` and `truth.csv`.

use std::path::Path;

use anyhow::{Context, Result};
use ltvid::sim::Record;

use ltvid::pipeline::ExperimentConfig;
use ltvid::pipeline::outputs::{Staging, csv, names, truth_csv};

/// Simulate the experiment of `path`, write into `out` (or the file's output dir).
pub fn run(path: &Path, out: Option<&Path>) -> Result<()> {
    let file = ExperimentConfig::read(path)?;
    let experiment = file
        .simulate
        .as_ref()
        .with_context(|| format!("{}: no [simulate] section", path.display()))?;
    let start = std::time::Instant::now();
    let record = experiment
        .simulate()
        .with_context(|| format!("{}: simulation failed", path.display()))?;
    let elapsed = start.elapsed();
    let dir = out.map_or_else(|| file.output_dir(), Path::to_path_buf);
    let mut staged = Staging::new(&dir, &file.inputs())?;
    stage_record(&mut staged, &record)?;
    staged.commit()?;
    let d = &record.diagnostics;
    println!(
        "{}: {} samples at {} Hz in {:.0} ms; multisine {} lines, crest factor {:.3}",
        file.name,
        record.y.len(),
        1.0 / record.ts,
        elapsed.as_secs_f64() * 1e3,
        record.multisine.lines().len(),
        record.multisine.crest_factor(1.0 / record.ts),
    );
    println!(
        "  saturated samples {:.4} %, max |y' - y_L'| {:.3} rad/s{}",
        100.0 * d.saturated_fraction,
        d.max_velocity_deviation_rad_per_s,
        if d.coulomb_velocity_rad_per_s > 0.0 {
            format!(
                " (Coulomb scale v_s = {} rad/s)",
                d.coulomb_velocity_rad_per_s
            )
        } else {
            String::new()
        }
    );
    println!(
        "wrote {} and {}",
        dir.join("data.csv").display(),
        dir.join("truth.csv").display()
    );
    Ok(())
}

/// Stage `data.csv` (`t,u,y,r`) and `truth.csv` for `record`.
pub fn stage_record(staged: &mut Staging, record: &Record) -> Result<()> {
    let n = record.y.len();
    staged.write(
        "data.csv",
        &csv(
            &names(&["t", "u", "y", "r"]),
            (0..n).map(|i| vec![record.t[i], record.u[i], record.y[i], record.r[i]]),
        )?,
    )?;
    staged.write("truth.csv", &truth_csv(&record.t, &record.truth)?)?;
    Ok(())
}
