//! report.md's sections on the checks of a run: the structure search's table and the
//! residual tests (a leaf of `report.rs`).

use std::fmt::Write as _;

use crate::pipeline::run::RunOutput;

/// The candidates of a structure search, the chosen one first in bold.
pub(crate) fn structure_search(s: &mut String, run: &RunOutput) {
    let Some(search) = &run.structure_search else {
        return;
    };
    let _ = writeln!(
        s,
        "\n## Structure (chosen among {} candidates, docs/method.md \"Choosing the structure\")\n\nCriterion `C = 2F ln(RSS/2F) + p ln(2F)` of the output error on the band (lower is better); among the candidates within {} of the lowest, the fewest unknowns. Left out while any other is: a candidate whose simulated output does not fit (fit <= 0), then one whose frozen poles and zeros cancel while its residual test fails (an extra order that follows the misfit), then one whose reweighting passes did not settle. The residual test is shown, and ranked on only with a cancelling pair.\n\n| structure | unknowns | C | misfit | penalty | fit (estimation) | fit (validation) | max rho (bound) | poles and zeros cancel | passes settled | time (ms) |\n|---|---|---|---|---|---|---|---|---|---|---|",
        search.candidates.len(),
        crate::pipeline::model::search::UNDECIDED_MARGIN
    );
    for (i, row) in search.candidates.iter().enumerate() {
        let mark = if i == search.chosen { "**" } else { "" };
        match row {
            Ok(c) => {
                let _ = writeln!(
                    s,
                    "| {mark}{}{mark} | {} | {:.1} | {:.1} | {:.1} | {:.4} | {} | {:.2} ({:.2}){} | {} | {} | {:.0} |",
                    c.structure.label(),
                    c.unknowns,
                    c.criterion(),
                    c.misfit_term,
                    c.penalty_term,
                    c.fit_estimation,
                    c.fit_validation
                        .map(|v| format!("{v:.4}"))
                        .unwrap_or_else(|| "-".into()),
                    c.input_correlation.0,
                    c.input_correlation.1,
                    if c.residual_passes { "" } else { " FAILS" },
                    match c.cancels {
                        Some(true) => "yes",
                        Some(false) => "no",
                        None => "-",
                    },
                    if c.settled { "yes" } else { "no" },
                    c.time_ms
                );
            }
            Err((structure, why)) => {
                let _ = writeln!(
                    s,
                    "| {} | failed: {why} | | | | | | | | | |",
                    structure.label()
                );
            }
        }
    }
    if let (Some(margin), Some(runner)) = (search.margin(), search.runner_up)
        && let Ok(r) = &search.candidates[runner]
    {
        let _ = writeln!(
            s,
            "\nRunner-up: {} (criterion {:+.1} against the chosen one; its prediction differs by {} of the chosen one's misfit){}.",
            r.structure.label(),
            margin,
            search
                .runner_up_difference()
                .map(|d| format!("{:.1} %", 100.0 * d))
                .unwrap_or_else(|| "-".into()),
            search
                .runner_up_left_out()
                .map(|why| format!("; left out: {why}"))
                .unwrap_or_default()
        );
    }
}

/// The model-validation tests of the residual, after the excitation's period.
pub(crate) fn residual_tests(s: &mut String, run: &RunOutput) {
    let Some(t) = &run.residual_tests else {
        return;
    };
    let verdict = |bad: bool| if bad { "FAILS" } else { "passes" };
    let period = match &run.excitation_period {
        Some(check) => match &check.reading {
            Ok(r) => {
                format!(
                    "- excitation's period: the {} repeats every {:.4} s for the declared {} s (time scale {:.6}, correlation {:.3}): {}",
                    check.signal,
                    r.measured_samples * run.ts,
                    check.period_s,
                    r.measured_samples / r.declared_samples,
                    r.correlation,
                    verdict(
                        r.differs()
                            || r.correlation
                                < crate::pipeline::data::period::PERIOD_MIN_CORRELATION
                    )
                ) + "\n"
            }
            Err(why) => format!("- excitation's period: not checked ({why})\n"),
        },
        None => String::new(),
    };
    let _ = writeln!(
        s,
        "\n## Residual tests (docs/method.md)\n\n{period}- cross-correlation with past inputs: max |rho| = {:.2} at lag {} samples, 99 % bound {:.2} over {} lags: {}\n- outliers: peak factor {:.1} at t = {:.2} s, bound {}: {}",
        t.input_correlation,
        t.input_correlation_lag,
        t.input_correlation_bound,
        t.lags,
        verdict(t.correlates_with_input()),
        t.peak_factor,
        t.peak_time_s,
        ltvid_analysis::residual::OUTLIER_PEAK_FACTOR,
        verdict(t.has_outlier())
    );
    if let Some(v) = &run.validation_residual_tests {
        let _ = writeln!(
            s,
            "- on the validation record (coefficients frozen, transient and smooth terms refitted; a reading, not a test: docs/method.md): max |rho| = {:.2} at lag {} samples, peak factor {:.1}",
            v.input_correlation, v.input_correlation_lag, v.peak_factor
        );
    }
}

/// The quarters the local check left out (`local_fit_disagrees`), when it left any: a
/// paragraph of its own, since the check runs with or without the residual tests.
pub(crate) fn local_check(s: &mut String, run: &RunOutput) {
    if run.local_check_left_out_s.is_empty() {
        return;
    }
    let starts: Vec<String> = run
        .local_check_left_out_s
        .iter()
        .map(|t| format!("{t:.1}"))
        .collect();
    let _ = writeln!(
        s,
        "\nLocal check (the record's quarters fitted alone, `local_fit_disagrees`): the quarter(s) from t = {} s left out, their errors-in-variables passes did not converge (docs/method.md \"Passes\"); the other quarters were compared.",
        starts.join(", ")
    );
}
