//! report.md: the run's numbers in words and tables, next to the paper's.

pub(crate) mod checks;

use std::fmt::Write as _;

use crate::pipeline::outputs::report::checks::{local_check, residual_tests, structure_search};
use crate::pipeline::run::RunOutput;

/// `value` with `digits` significant digits: fixed notation between 1e-3 and 1e5,
/// scientific outside (so that small coefficients do not print as `-0.0000`).
pub fn significant(value: f64, digits: usize) -> String {
    let digits = digits.max(1);
    let magnitude = value.abs();
    if magnitude == 0.0 || !value.is_finite() {
        return format!("{value}");
    }
    if (1e-3..1e5).contains(&magnitude) {
        let decimals = (digits as i32 - 1 - magnitude.log10().floor() as i32).max(0) as usize;
        format!("{value:.decimals$}")
    } else {
        format!("{value:.prec$e}", prec = digits - 1)
    }
}

/// report.md as a string: the warnings first, then the record and settings, the
/// coefficients, the fit, the errors against the truth and the paper's numbers when
/// simulated, the LPV fits, timings and figures.
pub fn report(run: &RunOutput, figures: &[String]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# {}: LTV identification report\n", run.name);
    warnings(&mut s, run);
    record(&mut s, run);
    coefficients(&mut s, run);
    structure_search(&mut s, run);
    fits(&mut s, run);
    residual_tests(&mut s, run);
    local_check(&mut s, run);
    truth_errors(&mut s, run);
    if let Some(baseline) = &run.baseline {
        s.push_str(&crate::pipeline::baselines::outputs::report_section(
            baseline,
            run.errors.as_ref().map(|e| e.coefficients.as_slice()),
            run.impedance_errors.as_ref().map(|e| [e.median, e.max]),
            run.errors
                .as_ref()
                .map(|e| e.poles_median)
                .filter(|p| p.is_finite()),
        ));
    }
    if let Some(np) = &run.nonparametric {
        s.push_str(&crate::pipeline::baselines::nonparametric::report_section(
            np,
        ));
    }
    if let Some(whole) = &run.whole_output {
        s.push_str(&whole.report_section(run.lpv_model.as_ref()));
    }
    impedance_errors(&mut s, run);
    next_to_the_paper(&mut s, run);
    lpv_timings_and_figures(&mut s, run, figures);
    s
}

/// A simulated battery: the frozen impedance against the truth, per state of charge.
fn impedance_errors(s: &mut String, run: &RunOutput) {
    let Some(errors) = &run.impedance_errors else {
        return;
    };
    let _ = writeln!(
        s,
        "\n## Frozen impedance against the truth (`impedance.csv` vs `truth_impedance.csv`)\n\n| t (s) | state of charge | median error | max error | at (Hz) |\n|---|---|---|---|---|"
    );
    for e in &errors.per_time {
        let _ = writeln!(
            s,
            "| {:.0} | {:.3} | {:.3} % | {:.2} % | {} |",
            e.t_s,
            e.soc,
            100.0 * e.median,
            100.0 * e.max,
            significant(e.worst_hz, 3)
        );
    }
    let _ = writeln!(
        s,
        "\nOver all points: median {:.3} %, max {:.2} %. The ±2σ bands of the noise (`re_std`, `im_std`) cover the truth at {:.1} % of the real and imaginary parts; with the model's misfit measured from the residual (`misfit_std`, `docs/method.md`), at {:.1} %.",
        100.0 * errors.median,
        100.0 * errors.max,
        100.0 * errors.coverage,
        100.0 * errors.coverage_with_misfit
    );
}

/// The warnings, or a line saying there are none.
fn warnings(s: &mut String, run: &RunOutput) {
    if run.warnings.is_empty() {
        let _ = writeln!(s, "No warnings.\n");
    } else {
        let _ = writeln!(s, "## Warnings\n");
        for w in &run.warnings {
            let _ = writeln!(s, "- **{}**: {}", w.code, w.message);
        }
        let _ = writeln!(s);
    }
}

/// The record, the band, the hyperparameters and the method.
fn record(s: &mut String, run: &RunOutput) {
    let d = &run.estimate.diagnostics;
    let delay = &run.delay;
    match delay.std_s {
        Some(std) => {
            let _ = writeln!(
                s,
                "Delay of the output behind the input, estimated: {:.4} s ({:.3} samples) ± {:.1e} s.\n",
                delay.delay_s,
                delay.delay_s / run.ts,
                std
            );
        }
        None if delay.delay_s != 0.0 => {
            let _ = writeln!(
                s,
                "Delay of the output behind the input, given: {} s.\n",
                delay.delay_s
            );
        }
        None => {}
    }
    let _ = writeln!(
        s,
        "Record: {} samples at {} Hz. Band: bins {}..={} ({} bins). Length scale {:.1} s, prior std [{}], J = {}, IWLS passes {} (converged: {}).\n",
        run.t.len(),
        1.0 / run.ts,
        d.bins[0],
        d.bins.last().unwrap_or(&0),
        d.bins.len(),
        d.length_scale_s,
        d.prior_std
            .iter()
            .map(|v| significant(*v, 4))
            .collect::<Vec<_>>()
            .join(", "),
        d.basis_count,
        d.iwls_iterations,
        d.converged
    );
    let _ = writeln!(s, "{}\n", noise_line(run));
    if let Some(slow_part) = &run.slow_part {
        let _ = writeln!(s, "{}\n", slow_part.report_line());
    }
    if let Some(line) = crate::pipeline::slow::tones::tones_line(&run.tones) {
        let _ = writeln!(s, "{line}\n");
    }
}

/// The coefficients with their posterior std.
fn coefficients(s: &mut String, run: &RunOutput) {
    let _ = writeln!(
        s,
        "## Coefficients\n\nThe posterior std and the ±2σ bands hold the sensor noise's effect (calibrated: docs/benchmarks.md), not the model's misfit (a nonlinear plant's linearisation error, friction's describing function, unmodelled dynamics): on the shipped simulations the band of a varying coefficient holds its truth at 0 to 73 % of the times (docs/benchmarks.md); when simulated, this run's share is in the errors below.\n\n| coefficient | estimate | posterior std |\n|---|---|---|"
    );
    for (name, values, stds) in &run.coefficients {
        if run.is_varying(name) {
            let lo = values.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = values.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let _ = writeln!(
                s,
                "| {name}(t) | varies in [{}, {}] | mean {:.3e} |",
                significant(lo, 5),
                significant(hi, 5),
                stds.iter().sum::<f64>() / stds.len() as f64
            );
        } else {
            let _ = writeln!(
                s,
                "| {name} | {} | {:.3e} |",
                significant(values[0], 7),
                stds[0]
            );
        }
    }
}

/// The fits on the estimation and validation records.
fn fits(s: &mut String, run: &RunOutput) {
    match run.fit_estimation {
        Some(fit) => {
            let how = if run.noise_path.loop_controller.is_some() {
                "closed-loop simulation through the controller"
            } else {
                "open-loop simulation"
            };
            let _ = writeln!(
                s,
                "\n## Fit (paper's eq. 21, on the band; {how}, docs/method.md)\n\n- estimation record: {fit:.4}"
            );
            if let Some(largest) = run.open_loop_unstable() {
                let _ = writeln!(
                    s,
                    "- the model is unstable on part of the record (a frozen pole's real part reaches {largest:.3}) and was simulated in open loop, which drifts where a loop held the plant: the fit is low for the simulation, not only for the model; for a closed loop, `[data] reference` (and `controller`) simulate it through the loop"
                );
            }
            if let Some(open) = run.fit_open_loop {
                let _ = writeln!(
                    s,
                    "- open-loop simulation of the estimation record, for comparison: {open:.4} (ill-conditioned where the frozen plant is marginal or unstable: a small equation error is amplified by 1/A there)"
                );
            } else if run.noise_path.loop_controller.is_some() {
                let _ = writeln!(
                    s,
                    "- open-loop simulation of the estimation record, for comparison: not computed (its GMRES did not converge and the band is above the dense limit: the open loop is ill-conditioned where the frozen plant is unstable)"
                );
            }
        }
        None if run.simulated.1.is_empty() => {
            let _ = writeln!(
                s,
                "\n## Fit\n\nNot computed: the frequency-domain simulation was skipped (warning `fit_not_computed` above says why)."
            );
        }
        None => {
            let _ = writeln!(
                s,
                "\n## Fit\n\nNot computed in large-signal mode: the band-limited simulation cannot represent the large non-periodic trend that leaks into the band."
            );
        }
    }
    if let Some(v) = run.fit_validation {
        let _ = writeln!(
            s,
            "- validation record (another multisine realisation): {v:.4}"
        );
    }
}

/// Errors against the truth (simulations).
fn truth_errors(s: &mut String, run: &RunOutput) {
    if let Some(errors) = &run.errors {
        let _ = writeln!(
            s,
            "\n## Errors against the truth (slow trajectory, middle 80 %)\n\n| quantity | error |\n|---|---|"
        );
        for (name, err, varying) in &errors.coefficients {
            if *varying {
                let _ = writeln!(
                    s,
                    "| {name}(t), RMS / max abs truth | {:.3} % |",
                    100.0 * err
                );
            } else {
                let _ = writeln!(s, "| {name}, relative | {err:.2e} |");
            }
        }
        let _ = writeln!(
            s,
            "| frozen poles, median distance / {:.3} | {:.3} % |",
            errors.pole_scale,
            100.0 * errors.poles_median
        );
        for (name, z) in &errors.z_scores {
            let _ = writeln!(s, "| {name}, error in posterior std | {z:+.2} |");
        }
        for (name, fraction) in &errors.coverage {
            let _ = writeln!(
                s,
                "| {name}(t), share of the grid where ±2σ holds the truth | {:.0} % |",
                100.0 * fraction
            );
        }
    }
}

/// The paper's numbers next to this run's (simulations).
fn next_to_the_paper(s: &mut String, run: &RunOutput) {
    if let Some(truth) = &run.truth {
        let value = |name: &str| {
            run.coefficients
                .iter()
                .find(|c| c.0 == name)
                .map_or(f64::NAN, |c| c.1[0])
        };
        let _ = writeln!(
            s,
            "\n## Next to the paper\n\n| quantity | this run | paper |\n|---|---|---|"
        );
        if truth.system == "pendulum" {
            let _ = writeln!(
                s,
                "| pendulum a2 (truth m l = 10) | {:.5} | 9.9993 (relative error 7e-5) |",
                value("a2")
            );
            let _ = writeln!(
                s,
                "| pendulum a1 (truth xi l = 1) | {:.5} | 1.0009 (error 9e-4) |",
                value("a1")
            );
            let poles = run.errors.as_ref().map_or(f64::NAN, |e| e.poles_median);
            let _ = writeln!(
                s,
                "| frozen poles vs the truth | median distance {:.3} % of sqrt(g/l) | agree (figure) |",
                100.0 * poles
            );
        } else {
            let fit = run
                .fit_estimation
                .map_or("-".to_string(), |f| format!("{f:.3}"));
            let _ = writeln!(
                s,
                "| fit on the estimation record | {fit} (simulated stand-in) | about 0.5 (real robot) |"
            );
            let _ = writeln!(
                s,
                "| a1 against the angle | see the LPV fit below | roughly periodic (friction) |"
            );
        }
    }
}

/// The LPV fits, the timings and the figures.
fn lpv_timings_and_figures(s: &mut String, run: &RunOutput, figures: &[String]) {
    if !run.lpv.is_empty() {
        let _ = writeln!(s, "\n## LPV fits against the scheduling variable\n");
        for (name, fit) in &run.lpv {
            let line = match fit.kind {
                ltvid_analysis::LpvKind::Fourier => {
                    let (c1, s1) = fit.harmonic(1);
                    format!(
                        "{name}(theta) = {} + {} cos(theta) + {} sin(theta) + ... ({} harmonics by BIC",
                        significant(fit.coefficients[0], 5),
                        significant(c1, 5),
                        significant(s1, 5),
                        fit.order
                    )
                }
                ltvid_analysis::LpvKind::Polynomial { .. } => format!(
                    "{name}(p) = {} in powers of x = (p - centre) / half range (degree {} by BIC",
                    fit.coefficients
                        .iter()
                        .map(|c| significant(*c, 5))
                        .collect::<Vec<_>>()
                        .join(", "),
                    fit.order
                ),
            };
            let second = fit.second.map_or(String::new(), |b| {
                format!(
                    "; and the second scheduling variable q in powers to {} of z = (q - {}) / {}, {}",
                    b.degree,
                    significant(b.centre, 5),
                    significant(b.half_range, 4),
                    if b.tensor {
                        "times each term above"
                    } else {
                        "added"
                    }
                )
            });
            let _ = writeln!(
                s,
                "- {line}{second}, residual RMS {:.3e})",
                fit.residual_rms
            );
        }
    }
    let _ = writeln!(s, "\n## Timings (ms)\n");
    for (k, v) in &run.timings_ms {
        let _ = writeln!(s, "- {k}: {v:.0}");
    }
    if !figures.is_empty() {
        let _ = writeln!(s, "\n## Figures\n");
        for f in figures {
            let _ = writeln!(s, "![{f}]({f}.png)\n");
        }
    }
}

/// The report's line on the method and the noise path.
fn noise_line(run: &RunOutput) -> String {
    let d = &run.estimate.diagnostics;
    let noise = &run.noise_path;
    let floor = d.out_of_band_noise_variance.map_or(String::new(), |v| {
        format!("; white-noise floor above the band {:.3e}", v.sqrt())
    });
    let method = match d.method {
        ltvid_estimator::Method::Gtls if d.gtls_skipped => format!(
            "least squares, kept by the noise check (the errors-in-variables noise level was over {} times the output's white-noise floor above the band, {:.3e}: the residual is model error, not sensor noise)",
            ltvid_estimator::NOISE_FLOOR_RATIO,
            d.out_of_band_noise_variance.unwrap_or(0.0).sqrt()
        ),
        ltvid_estimator::Method::Gtls => {
            format!(
                "errors-in-variables (GTLS, {} passes, converged: {}); estimated sensor noise std {}{}",
                d.gtls_passes,
                d.gtls_converged,
                d.sensor_noise_variance
                    .map_or("-".into(), |v| format!("{:.3e}", v.sqrt())),
                noise
                    .true_sensor_std
                    .map_or(String::new(), |t| format!(" (simulated: {t:.3e})")),
            ) + &floor
        }
        ltvid_estimator::Method::Ls => "least squares (biased when the output is noisy)".into(),
        other => format!("{other:?}"),
    };
    let weighting = match d.weighting {
        ltvid_estimator::BinWeighting::OutputError => {
            "output error (Sanathanan-Koerner over log-frequency)"
        }
        _ => "residual (IWLS)",
    };
    let checked = match (noise.controller_fit_residual, &noise.feedback) {
        (Some(residual), _) => format!(
            " The controller against the record: u - C (r - y) keeps {:.2} % of the input's norm.",
            100.0 * residual
        ),
        (None, ltvid_estimator::Feedback::Closed(_)) if run.truth.is_none() => {
            " The controller is not checked against the data (no [data] reference).".into()
        }
        _ => String::new(),
    };
    format!(
        "Method: {method}. Bin weighting: {weighting}. Fixed to 1: {}. Noise path: {}.{checked}",
        run.estimate.fixed(),
        noise.description
    )
}

#[cfg(test)]
mod tests {
    use super::significant;

    #[test]
    fn small_and_large_values_keep_their_significant_digits() {
        assert_eq!(significant(-3.2e-6, 5), "-3.2000e-6");
        assert_eq!(significant(98.1234567, 5), "98.123");
        assert_eq!(significant(0.0123456, 3), "0.0123");
        assert_eq!(significant(1.5e7, 3), "1.50e7");
        assert_eq!(significant(0.0, 4), "0");
    }
}
