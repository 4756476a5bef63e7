//! `summary.json` of a run (`docs/experiment.md`, "Outputs of `cargo xtask run`"): every
//! number of the report in machine-readable form.

use crate::pipeline::run::RunOutput;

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
    let (hyperparameters, iwls) = estimator_json(d);
    root.insert("hyperparameters".into(), hyperparameters);
    root.insert("iwls".into(), iwls);
    root.insert("noise".into(), noise_json(run));
    root.insert("detrend_terms".into(), json!(run.detrend_terms));
    root.insert("slow_part".into(), json!(run.slow_part));
    root.insert("tones".into(), json!(run.tones));
    root.insert(
        "intersample_check".into(),
        json!(run.intersample_check.map(|c| json!({
            "declared_criterion": c.declared,
            "other": crate::pipeline::config::structure::intersample_name(c.other_intersample),
            "other_criterion": c.other,
            "other_passes_residual_tests": c.other_passes,
        }))),
    );
    root.insert("timings_ms".into(), Value::Object(timings));
    root.insert(
        "largest_pole_real_part".into(),
        json!(finite(run.poles.largest_real_part())),
    );
    root.insert("lpv".into(), lpv_json(run));
    optional_sections(run, &mut root);
    serde_json::to_string_pretty(&Value::Object(root)).unwrap_or_default()
}

/// The sections of summary.json that only some runs have (the keys are sorted: where they
/// are inserted does not change the file).
fn optional_sections(run: &RunOutput, root: &mut serde_json::Map<String, serde_json::Value>) {
    use serde_json::json;
    if run.baseline.is_some() || run.nonparametric.is_some() {
        root.insert(
            "baseline".into(),
            crate::pipeline::baselines::outputs::to_json(
                run.baseline.as_ref(),
                run.nonparametric.as_ref(),
            ),
        );
    }
    if let Some(whole) = &run.whole_output {
        root.insert("whole_output".into(), whole.to_json());
    }
    if let Some(search) = &run.structure_search {
        root.insert(
            "structure_search".into(),
            crate::pipeline::model::search::to_json(search),
        );
    }
    if let Some(check) = &run.excitation_period {
        root.insert("excitation_period".into(), period_json(check, run.ts));
    }
    for (key, tests) in [
        ("residual_tests", &run.residual_tests),
        ("residual_tests_validation", &run.validation_residual_tests),
    ] {
        if let Some(tests) = tests {
            root.insert(key.into(), residual_tests_json(tests));
        }
    }
    if !run.local_check_left_out_s.is_empty() {
        root.insert(
            "local_check_left_out_s".into(),
            serde_json::json!(run.local_check_left_out_s),
        );
    }
    if let Some(delay) = delay_json(run) {
        root.insert("delay".into(), delay);
    }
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
}

/// summary.json's `coefficients`: each coefficient's value and std, or its range.
fn coefficients_json(run: &RunOutput) -> serde_json::Value {
    use serde_json::{Map, Value, json};
    let mut coefficients = Map::new();
    for (name, values, stds) in &run.coefficients {
        let varying = run.is_varying(name);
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
fn impedance_errors_json(
    errors: &crate::pipeline::analyse::impedance::ImpedanceErrors,
) -> serde_json::Value {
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
fn errors_json(errors: &crate::pipeline::run::TruthErrors) -> serde_json::Value {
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

/// summary.json's `excitation_period`.
fn period_json(check: &crate::pipeline::data::period::PeriodCheck, ts: f64) -> serde_json::Value {
    let reading = check.reading.as_ref().ok();
    serde_json::json!({
        "signal": check.signal,
        "declared_s": check.period_s,
        "measured_s": reading.map(|r| r.measured_samples * ts),
        "time_scale": reading.map(|r| r.measured_samples / r.declared_samples),
        "correlation": reading.map(|r| r.correlation),
        "correlation_at_declared": reading.map(|r| r.correlation_at_declared),
        "not_checked": check.reading.as_ref().err(),
    })
}

/// summary.json's `residual_tests` (and `_validation`).
fn residual_tests_json(tests: &ltvid_analysis::ResidualTests) -> serde_json::Value {
    serde_json::json!({
        "input_correlation_max": tests.input_correlation,
        "input_correlation_lag_samples": tests.input_correlation_lag,
        "input_correlation_bound_99": tests.input_correlation_bound,
        "lags": tests.lags,
        "correlates_with_input": tests.correlates_with_input(),
        "peak_factor": tests.peak_factor,
        "peak_time_s": tests.peak_time_s,
        "outlier_bound": ltvid_analysis::residual::OUTLIER_PEAK_FACTOR,
    })
}

/// summary.json's `hyperparameters` and `iwls` from the estimate's diagnostics.
fn estimator_json(d: &ltvid_estimator::Diagnostics) -> (serde_json::Value, serde_json::Value) {
    (
        serde_json::json!({
            "length_scale_s": d.length_scale_s,
            "prior_std": d.prior_std,
            "basis_count": d.basis_count,
            "padding_s": d.padding_s,
            "log_evidence": d.log_evidence,
        }),
        serde_json::json!({
            "iterations": d.iwls_iterations,
            "converged": d.converged,
            "cost": d.cost,
            "condition_number": d.condition_number,
        }),
    )
}

/// summary.json's `delay`, only when a delay was given or estimated (the outputs of runs
/// without one stay as they were).
fn delay_json(run: &RunOutput) -> Option<serde_json::Value> {
    let delay = &run.delay;
    (delay.delay_s != 0.0 || delay.std_s.is_some()).then(|| {
        serde_json::json!({
            "delay_s": delay.delay_s,
            "std_s": delay.std_s,
            "samples": delay.delay_s / run.ts,
            "estimated": delay.std_s.is_some(),
        })
    })
}
