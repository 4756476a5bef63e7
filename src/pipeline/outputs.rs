//! Output files of a run, written run-atomically through [`Staging`]: a failed run leaves
//! the previous outputs intact (every file, figures included), and a run that writes fewer
//! files leaves none of the old ones behind.

use std::path::{Path, PathBuf};

use super::PipelineError;
use super::figures;
use super::report::report;
use super::run::RunOutput;
pub use super::staging::{OutputKind, Staging};

/// A CSV document from a header and rows of numbers (12 significant digits after the point).
pub fn csv(
    header: &[String],
    rows: impl Iterator<Item = Vec<f64>>,
) -> Result<Vec<u8>, PipelineError> {
    let mut writer = csv::Writer::from_writer(Vec::new());
    let io = |e: csv::Error| PipelineError::Io(format!("CSV: {e}"));
    writer.write_record(header).map_err(io)?;
    for row in rows {
        writer
            .write_record(row.iter().map(|v| format!("{v:.12e}")))
            .map_err(io)?;
    }
    writer
        .into_inner()
        .map_err(|e| PipelineError::Io(format!("CSV: {e}")))
}

/// Column names from string literals.
pub fn names(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

/// `truth.csv`: `t,a0,a1,a2,y_slow,a0_raw,a1_raw,a2_raw`.
pub fn truth_csv(t: &[f64], truth: &ltvid_sim::Truth) -> Result<Vec<u8>, PipelineError> {
    let header = names(&[
        "t", "a0", "a1", "a2", "y_slow", "a0_raw", "a1_raw", "a2_raw",
    ]);
    let rows = (0..t.len()).map(|i| {
        vec![
            t[i],
            truth.coefficients[0][i],
            truth.coefficients[1][i],
            truth.coefficients[2][i],
            truth.y_slow[i],
            truth.coefficients_raw[0][i],
            truth.coefficients_raw[1][i],
            truth.coefficients_raw[2][i],
        ]
    });
    csv(&header, rows)
}

/// Write every output of `run` into `dir` (run-atomically, see [`Staging`]); returns the
/// paths written and the time the figures took (ms). With `with_figures = false` the
/// SVG/PNG figures are skipped.
pub fn write_outputs(
    run: &RunOutput,
    dir: &Path,
    with_figures: bool,
) -> Result<(Vec<PathBuf>, f64), PipelineError> {
    let mut staging = Staging::new(dir, &run.inputs, OutputKind::Run)?;
    staging.write("data.csv", &data_csv(run)?)?;
    if let Some(truth) = &run.truth {
        staging.write("truth.csv", &truth_csv(&run.t, &truth.truth)?)?;
    }
    staging.write("coefficients.csv", &coefficients_csv(run)?)?;
    staging.write("poles.csv", &poles_csv(run)?)?;
    if !run.zeros.is_empty() {
        staging.write("zeros.csv", &zeros_csv(run)?)?;
    }
    if !run.impedance_truth.is_empty() {
        staging.write(
            "truth_impedance.csv",
            &truth_impedance_csv(&run.impedance_truth)?,
        )?;
    }
    if !run.impedance.is_empty() {
        staging.write("impedance.csv", &impedance_csv(run)?)?;
    }
    if let Some(model) = &run.lpv_model {
        staging.write("lpv.json", model.to_json().as_bytes())?;
    }
    if run.baseline.is_some() || run.nonparametric.is_some() {
        staging.write(
            "baseline.csv",
            &super::baseline_outputs::baseline_csv(
                run.baseline.as_ref(),
                run.nonparametric.as_ref(),
            )?,
        )?;
    }
    let figure_start = std::time::Instant::now();
    let mut figure_names = Vec::new();
    if with_figures {
        for (stem, figure) in figures::paper_figures(run) {
            ltvid_analysis::write_figure(&staging.dir().join(&stem), &figure)
                .map_err(|e| PipelineError::Io(e.to_string()))?;
            figure_names.push(stem);
        }
    }
    let figures_ms = figure_start.elapsed().as_secs_f64() * 1e3;
    staging.write("summary.json", summary_json(run, figures_ms).as_bytes())?;
    staging.write("report.md", report(run, &figure_names).as_bytes())?;
    Ok((staging.commit()?, figures_ms))
}

/// `data.csv`: `t,u,y`, `r` when simulated, `u_trend,y_trend` when detrended.
fn data_csv(run: &RunOutput) -> Result<Vec<u8>, PipelineError> {
    let n = run.t.len();
    let mut header = names(&["t", "u", "y"]);
    if run.truth.is_some() {
        header.push("r".into());
    }
    if run.trends.is_some() {
        header.extend(names(&["u_trend", "y_trend"]));
    }
    let rows = (0..n).map(|i| {
        let mut row = vec![run.t[i], run.u[i], run.y[i]];
        if let Some(truth) = &run.truth {
            row.push(truth.r[i]);
        }
        if let Some((ut, yt)) = &run.trends {
            row.extend([ut[i], yt[i]]);
        }
        row
    });
    csv(&header, rows)
}

/// `coefficients.csv`: `t`, every coefficient, then their posterior std.
fn coefficients_csv(run: &RunOutput) -> Result<Vec<u8>, PipelineError> {
    let mut header = vec!["t".to_string()];
    header.extend(run.coefficients.iter().map(|c| c.0.clone()));
    header.extend(run.coefficients.iter().map(|c| format!("{}_std", c.0)));
    let rows = run.grid.iter().enumerate().map(|(g, i)| {
        let mut row = vec![run.t[*i]];
        row.extend(run.coefficients.iter().map(|c| c.1[g]));
        row.extend(run.coefficients.iter().map(|c| c.2[g]));
        row
    });
    csv(&header, rows)
}

/// `poles.csv`: `t`, the tracked frozen poles, their std, and the truth when simulated.
fn poles_csv(run: &RunOutput) -> Result<Vec<u8>, PipelineError> {
    let branches = run.poles.branches.len();
    let mut header = vec!["t".to_string()];
    for b in 1..=branches {
        header.extend([format!("p{b}_re"), format!("p{b}_im")]);
    }
    for b in 1..=branches {
        header.extend([format!("p{b}_re_std"), format!("p{b}_im_std")]);
    }
    if run.truth.is_some() {
        for b in 1..=2 {
            header.extend([format!("true_p{b}_re"), format!("true_p{b}_im")]);
        }
    }
    let rows = run.grid.iter().enumerate().map(|(g, i)| {
        let mut row = vec![run.t[*i]];
        for b in 0..branches {
            row.extend([run.poles.branches[b][g].re, run.poles.branches[b][g].im]);
        }
        for b in 0..branches {
            row.extend([run.poles.std_re[b][g], run.poles.std_im[b][g]]);
        }
        if let Some(truth) = &run.truth {
            for p in truth.truth.poles[*i] {
                row.extend([p.re, p.im]);
            }
        }
        row
    });
    csv(&header, rows)
}

/// `impedance.csv`: `t,f_hz,re,im,re_std,im_std,misfit_std` of the frozen response (the
/// posterior std of each part, and the model misfit's std per part).
fn impedance_csv(run: &RunOutput) -> Result<Vec<u8>, PipelineError> {
    let header = names(&["t", "f_hz", "re", "im", "re_std", "im_std", "misfit_std"]);
    let rows = run
        .impedance
        .iter()
        .zip(&run.impedance_misfit_std)
        .map(|(v, m)| {
            vec![
                v.t_s, v.f_hz, v.value.re, v.value.im, v.std_re, v.std_im, *m,
            ]
        });
    csv(&header, rows)
}

/// `truth_impedance.csv`: `t,f_hz,re,im` of a simulated battery's frozen response, in the
/// sign convention of `impedance.csv`.
pub fn truth_impedance_csv(
    truth: &[(f64, f64, num_complex::Complex64)],
) -> Result<Vec<u8>, PipelineError> {
    let header = names(&["t", "f_hz", "re", "im"]);
    csv(
        &header,
        truth.iter().map(|(t, f, z)| vec![*t, *f, z.re, z.im]),
    )
}

/// `zeros.csv`: `t` and the tracked frozen zeros (`nb >= 1`).
fn zeros_csv(run: &RunOutput) -> Result<Vec<u8>, PipelineError> {
    let mut header = vec!["t".to_string()];
    for b in 1..=run.zeros.len() {
        header.extend([format!("z{b}_re"), format!("z{b}_im")]);
    }
    let rows = run.grid.iter().enumerate().map(|(g, i)| {
        let mut row = vec![run.t[*i]];
        for branch in &run.zeros {
            row.extend([branch[g].re, branch[g].im]);
        }
        row
    });
    csv(&header, rows)
}

/// summary.json as a string.
pub fn summary_json(run: &RunOutput, figures_ms: f64) -> String {
    use serde_json::{Map, Value, json};
    let coefficients = coefficients_json(run);
    let d = &run.estimate.diagnostics;
    let mut timings: Map<String, Value> = run
        .timings_ms
        .iter()
        .map(|(k, v)| (k.to_string(), json!(v)))
        .collect();
    timings.insert("figures".into(), json!(figures_ms));
    let mut root = Map::new();
    root.insert("name".into(), json!(run.name));
    root.insert("warnings".into(), json!(run.warnings));
    root.insert("time_origin_s".into(), json!(run.time_origin_s));
    root.insert("coefficients".into(), coefficients);
    root.insert(
        "fit".into(),
        json!({
            "estimation": run.fit_estimation,
            "validation": run.fit_validation,
            "simulation": if run.noise_path.loop_controller.is_some() { "closed_loop" } else { "open_loop" },
            "open_loop_estimation": run.fit_open_loop,
        }),
    );
    let band = [
        d.bins[0] as f64 / (run.t.len() as f64 * run.ts),
        *d.bins.last().unwrap_or(&0) as f64 / (run.t.len() as f64 * run.ts),
    ];
    root.insert("band_hz".into(), json!(band));
    if run.baseline.is_some() || run.nonparametric.is_some() {
        root.insert(
            "baseline".into(),
            super::baseline_outputs::to_json(run.baseline.as_ref(), run.nonparametric.as_ref()),
        );
    }
    if let Some(search) = &run.structure_search {
        root.insert("structure_search".into(), super::search::to_json(search));
    }
    if let Some(check) = &run.excitation_period {
        let reading = check.reading.as_ref().ok();
        root.insert(
            "excitation_period".into(),
            json!({
                "signal": check.signal,
                "declared_s": check.period_s,
                "measured_s": reading.map(|r| r.measured_samples * run.ts),
                "time_scale": reading.map(|r| r.measured_samples / r.declared_samples),
                "correlation": reading.map(|r| r.correlation),
                "correlation_at_declared": reading.map(|r| r.correlation_at_declared),
                "not_checked": check.reading.as_ref().err(),
            }),
        );
    }
    for (key, tests) in [
        ("residual_tests", &run.residual_tests),
        ("residual_tests_validation", &run.validation_residual_tests),
    ] {
        let Some(tests) = tests else { continue };
        root.insert(
            key.into(),
            json!({
                "input_correlation_max": tests.input_correlation,
                "input_correlation_lag_samples": tests.input_correlation_lag,
                "input_correlation_bound_99": tests.input_correlation_bound,
                "lags": tests.lags,
                "correlates_with_input": tests.correlates_with_input(),
                "peak_factor": tests.peak_factor,
                "peak_time_s": tests.peak_time_s,
                "outlier_bound": ltvid_analysis::residual::OUTLIER_PEAK_FACTOR,
            }),
        );
    }
    root.insert(
        "hyperparameters".into(),
        json!({
            "length_scale_s": d.length_scale_s,
            "prior_std": d.prior_std,
            "basis_count": d.basis_count,
            "padding_s": d.padding_s,
            "log_evidence": d.log_evidence,
        }),
    );
    root.insert("iwls".into(), json!({ "iterations": d.iwls_iterations, "converged": d.converged, "cost": d.cost, "condition_number": d.condition_number }));
    root.insert("noise".into(), noise_json(run));
    root.insert("detrend_terms".into(), json!(run.detrend_terms));
    root.insert("timings_ms".into(), Value::Object(timings));
    if let Some(errors) = &run.errors {
        root.insert("errors".into(), errors_json(errors));
    }
    if let Some(errors) = &run.impedance_errors {
        root.insert("impedance_errors".into(), impedance_errors_json(errors));
    }
    if let Some(truth) = &run.truth {
        root.insert("simulation".into(), json!({
            "saturated_fraction": truth.diagnostics.saturated_fraction,
            "max_velocity_deviation_rad_per_s": truth.diagnostics.max_velocity_deviation_rad_per_s,
        }));
    }
    root.insert(
        "largest_pole_real_part".into(),
        json!(finite(run.poles.largest_real_part())),
    );
    root.insert("lpv".into(), lpv_json(run));
    serde_json::to_string_pretty(&Value::Object(root)).unwrap_or_default()
}

/// summary.json's `coefficients`: each coefficient's value and std, or its range.
fn coefficients_json(run: &RunOutput) -> serde_json::Value {
    use serde_json::{Map, Value, json};
    let mut coefficients = Map::new();
    for (name, values, stds) in &run.coefficients {
        let varying = run.estimate.is_varying(name).unwrap_or(false);
        let mean = values.iter().sum::<f64>() / values.len() as f64;
        let std = stds.iter().sum::<f64>() / stds.len() as f64;
        let mut entry = Map::new();
        entry.insert("varying".into(), json!(varying));
        if varying {
            entry.insert("mean".into(), json!(mean));
            entry.insert(
                "min".into(),
                json!(values.iter().cloned().fold(f64::INFINITY, f64::min)),
            );
            entry.insert(
                "max".into(),
                json!(values.iter().cloned().fold(f64::NEG_INFINITY, f64::max)),
            );
            entry.insert("std_mean".into(), json!(std));
        } else {
            entry.insert("value".into(), json!(values[0]));
            entry.insert("std".into(), json!(stds[0]));
        }
        coefficients.insert(name.clone(), Value::Object(entry));
    }
    Value::Object(coefficients)
}

/// summary.json's `impedance_errors`: per time (state of charge) and over all points.
fn impedance_errors_json(errors: &super::impedance::ImpedanceErrors) -> serde_json::Value {
    use serde_json::json;
    let per_time: Vec<_> = errors
        .per_time
        .iter()
        .map(|e| {
            json!({
                "t_s": e.t_s,
                "soc": e.soc,
                "median_relative": e.median,
                "max_relative": e.max,
                "worst_hz": e.worst_hz,
            })
        })
        .collect();
    json!({
        "median_relative": errors.median,
        "max_relative": errors.max,
        "coverage_2sigma": errors.coverage,
        "coverage_2sigma_with_misfit": errors.coverage_with_misfit,
        "per_time": per_time,
    })
}

/// summary.json's `errors` against the truth.
fn errors_json(errors: &super::run::TruthErrors) -> serde_json::Value {
    use serde_json::{Map, Value, json};
    let mut e = Map::new();
    for (name, err, varying) in &errors.coefficients {
        let key = if *varying {
            format!("{name}_rms_relative")
        } else {
            format!("{name}_relative")
        };
        e.insert(key, json!(err));
    }
    e.insert(
        "poles_median_distance_relative".into(),
        json!(errors.poles_median),
    );
    e.insert("pole_scale".into(), json!(errors.pole_scale));
    for (name, z) in &errors.z_scores {
        e.insert(format!("{name}_error_in_posterior_std"), json!(z));
    }
    for (name, fraction) in &errors.coverage {
        e.insert(format!("{name}_coverage_2sigma"), json!(fraction));
    }
    Value::Object(e)
}

/// summary.json's `lpv`: the Fourier LPV fit of each varying coefficient.
fn lpv_json(run: &RunOutput) -> serde_json::Value {
    use serde_json::{Map, Value, json};
    let lpv: Map<String, Value> = run
        .lpv
        .iter()
        .map(|(name, fit)| {
            (
                name.clone(),
                json!({
                    "kind": match fit.kind {
                        ltvid_analysis::LpvKind::Fourier => "fourier",
                        ltvid_analysis::LpvKind::Polynomial { .. } => "polynomial",
                    },
                    "order": fit.order,
                    "coefficients": fit.coefficients,
                    "residual_rms": fit.residual_rms,
                }),
            )
        })
        .collect();
    Value::Object(lpv)
}

/// summary.json's `noise` section: the method, the noise path and what GTLS found.
fn noise_json(run: &RunOutput) -> serde_json::Value {
    let d = &run.estimate.diagnostics;
    let noise = &run.noise_path;
    serde_json::json!({
        "method": d.method,
        "weighting": d.weighting,
        "feedback": noise.description,
        "sensor_noise_std_estimated": d.sensor_noise_variance.map(f64::sqrt),
        "sensor_noise_std_true": noise.true_sensor_std,
        "sensor_noise_std_out_of_band": d.out_of_band_noise_variance.map(f64::sqrt),
        "out_of_band_floor_spread": d.out_of_band_floor_spread,
        "gtls_skipped": d.gtls_skipped,
        "gtls_passes": d.gtls_passes,
        "gtls_converged": d.gtls_converged,
        "gtls_last_change": finite(d.gtls_last_change),
        "controller_fit_relative_residual": noise.controller_fit_residual,
        "open_loop_relative_residual": noise.open_loop_residual,
    })
}

/// `None` for NaN or infinite values (JSON has no NaN).
fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}
