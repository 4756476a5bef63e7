//! `cargo xtask simulate FILE.toml --out DIR`: simulate the `[simulate]` section and write
//! `data.csv` and `truth.csv`.

use std::path::Path;

use anyhow::{Context, Result};
use ltvid::sim::{BatteryRecord, Record, Simulated};

use ltvid::pipeline::ExperimentConfig;
use ltvid::pipeline::analyse::impedance::{ImpedanceGrid, true_response};
use ltvid::pipeline::outputs::{OutputKind, Staging, csv, names, truth_csv, truth_impedance_csv};

/// Simulate the experiment of `path`, write into `out` (or beside the file's output
/// directory, `<dir>-simulated`: never over a run's results).
pub fn run(path: &Path, out: Option<&Path>) -> Result<()> {
    let file = ExperimentConfig::read(path)?;
    let experiment = file
        .simulate
        .as_ref()
        .with_context(|| format!("{}: no [simulate] section", path.display()))?;
    let start = std::time::Instant::now();
    let simulated = experiment
        .simulate()
        .with_context(|| format!("{}: simulation failed", path.display()))?;
    let elapsed = start.elapsed();
    let dir = out.map_or_else(|| file.simulation_dir(), Path::to_path_buf);
    let mut staged = Staging::new(&dir, &file.inputs(), OutputKind::Simulate)?;
    let (detail, truth_file) = match &simulated {
        Simulated::Battery(cell) => {
            stage_battery(&mut staged, cell, experiment.multisine().band_hz)?;
            let soc = &cell.soc_slow;
            (
                format!("SOC {:.3} to {:.3}", soc[0], soc[soc.len() - 1]),
                "truth_impedance.csv",
            )
        }
        Simulated::Loop(record) => {
            stage_record(&mut staged, record)?;
            (loop_detail(record), "truth.csv")
        }
    };
    staged.commit()?;
    println!(
        "{}: {} samples at {} Hz in {:.0} ms; {detail}\nwrote {} and {}",
        file.name,
        simulated.output().len(),
        1.0 / simulated.ts(),
        elapsed.as_secs_f64() * 1e3,
        dir.join("data.csv").display(),
        dir.join(truth_file).display()
    );
    Ok(())
}

/// The multisine and the loop's diagnostics of a simulated closed loop, for the summary line.
fn loop_detail(record: &Record) -> String {
    let d = &record.diagnostics;
    format!(
        "multisine {} lines, crest factor {:.3}\n  saturated samples {:.4} %, max |y' - y_L'| {:.3} rad/s{}",
        record.multisine.lines().len(),
        record.multisine.crest_factor(1.0 / record.ts),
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
    )
}

/// Stage a battery's `data.csv` (`t,u,y,soc`: current, voltage, slow state of charge) and
/// `truth_impedance.csv` (the cell's impedance `Z`, the `minus_b_over_a` convention, at the
/// points of `impedance.csv` over `band_hz`).
fn stage_battery(staged: &mut Staging, cell: &BatteryRecord, band_hz: [f64; 2]) -> Result<()> {
    let n = cell.t.len();
    staged.write(
        "data.csv",
        &csv(
            &names(&["t", "u", "y", "soc"]),
            (0..n).map(|i| {
                vec![
                    cell.t[i],
                    cell.current[i],
                    cell.voltage[i],
                    cell.soc_slow[i],
                ]
            }),
        )?,
    )?;
    let grid = ImpedanceGrid::new(n as f64 * cell.ts, band_hz);
    let truth = true_response(cell, &grid, -1.0)?;
    staged.write("truth_impedance.csv", &truth_impedance_csv(&truth)?)?;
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
