//! The checks a fit needs no experiment for (the Python package's `ltvid.fit`, which
//! builds its estimator from options): the problem's size, the passes' convergence, the
//! residual tests, a length scale the coefficients can follow the excitation with, and
//! non-finite results. The run's warnings (`crate::pipeline::checks::on_result`) use the
//! same sentences.

use ltvid_estimator::{Diagnostics, LtvEstimate};

use crate::pipeline::checks::{
    EQUATIONS_PER_UNKNOWN, ILL_CONDITIONED, lacks_excitation, record_residual_warnings,
    short_length_scale,
};
use crate::pipeline::warning::{Warning, WarningCode};

/// The diagnostics that are not finite, `name = value` (`non_finite_result`'s list).
pub(crate) fn non_finite_diagnostics(d: &Diagnostics) -> Vec<String> {
    [
        ("log evidence", d.log_evidence),
        ("cost", d.cost),
        ("condition number", d.condition_number),
    ]
    .iter()
    .filter(|(_, v)| !v.is_finite())
    .map(|(name, v)| format!("{name} = {v}"))
    .collect()
}

/// `few_equations`, `ill_conditioned`.
pub(crate) fn problem_size_warnings(d: &Diagnostics) -> Vec<Warning> {
    let mut out = Vec::new();
    let equations = 2.0 * d.bins.len() as f64;
    if equations < EQUATIONS_PER_UNKNOWN * d.unknowns as f64 {
        out.push(Warning::new(
            WarningCode::FewEquations,
            format!("the band holds {equations} real equations for {} unknowns (below {EQUATIONS_PER_UNKNOWN} per unknown): widen the band, lengthen the record, or use fewer transient terms", d.unknowns),
        ));
    }
    if d.condition_number > ILL_CONDITIONED {
        out.push(Warning::new(
            WarningCode::IllConditioned,
            format!("the normal equations have condition number {:.3e} (above {ILL_CONDITIONED:.0e}): coefficients trade off against each other; check the posterior std", d.condition_number),
        ));
    }
    out
}

/// The share of a coefficient's smallest posterior std its last IWLS step may reach and
/// still not count as moving.
pub const IWLS_STEP_IN_STD: f64 = 0.1;

/// True when the last IWLS pass moved every coefficient by less than
/// [`IWLS_STEP_IN_STD`] of its smallest posterior std over the record: the step `|da| <=
/// change * max |a|` (`change` the pass's largest relative change, a bound for every
/// coefficient) is below what the noise leaves undetermined, so more passes would change
/// nothing that can be told (the tolerance of 1e-5 of a coefficient's size is far below
/// its std on a noisy record). Evaluated on 64 points of the record.
fn moved_within_the_noise(estimate: &LtvEstimate) -> bool {
    let change = estimate.diagnostics.last_relative_change;
    if !change.is_finite() {
        return false;
    }
    let duration = estimate.duration_s();
    let times: Vec<f64> = (0..64)
        .map(|k| duration * (k as f64 + 0.5) / 64.0)
        .collect();
    estimate
        .coefficients()
        .into_iter()
        .filter(|c| *c != estimate.fixed())
        .all(|c| {
            let values: Result<Vec<f64>, _> =
                times.iter().map(|t| estimate.coefficient(c, *t)).collect();
            let stds: Result<Vec<f64>, _> = times
                .iter()
                .map(|t| estimate.coefficient_std(c, *t))
                .collect();
            let (Ok(values), Ok(stds)) = (values, stds) else {
                return false;
            };
            let size = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let floor = stds.iter().copied().fold(f64::INFINITY, f64::min);
            change * size <= IWLS_STEP_IN_STD * floor
        })
}

/// True when the errors-in-variables passes ran and stopped without converging (a 2-cycle
/// or the cap of passes): `gtls_not_converged`, and a quarter the local check leaves out.
pub(crate) fn gtls_unsettled(d: &Diagnostics) -> bool {
    d.method.errors_in_variables() && d.gtls_passes > 0 && !d.gtls_converged
}

/// `iwls_not_converged` (when IWLS passes were asked for, and the last one moved some
/// coefficient by more than [`IWLS_STEP_IN_STD`] of its std; `residual_failing`: the
/// residual tests fail, so more passes cannot help), `gtls_not_converged`.
pub(crate) fn pass_warnings(
    estimate: &LtvEstimate,
    iwls_asked: bool,
    residual_failing: bool,
) -> Vec<Warning> {
    let d = &estimate.diagnostics;
    let mut out = Vec::new();
    if iwls_asked && !d.converged && !moved_within_the_noise(estimate) {
        let advice = if residual_failing {
            "the residual tests fail (see their warnings): the model or the data is wrong, and more iterations will not fix it"
        } else {
            "raise iwls_iterations"
        };
        out.push(Warning::new(
            WarningCode::IwlsNotConverged,
            format!("IWLS stopped after {} passes with the coefficients still moving by {:.2e} (relative): {advice}",
                d.iwls_iterations, d.last_relative_change),
        ));
    }
    if gtls_unsettled(d) {
        out.push(Warning::new(
            WarningCode::GtlsNotConverged,
            format!("the errors-in-variables passes stopped after {} with the coefficients still moving by {:.2e} (relative)",
                d.gtls_passes, d.gtls_last_change),
        ));
    }
    out
}

/// The warnings of a fit of `estimate` to the input `u` (as given to the estimator), in
/// the order of a run's: the residual tests, non-finite results, the length scale, the
/// problem's size, the passes. `iwls_asked`: IWLS passes were asked for.
pub fn on_fit(estimate: &LtvEstimate, u: &[f64], iwls_asked: bool) -> Vec<Warning> {
    let d = &estimate.diagnostics;
    let tests = ltvid_analysis::residual_tests(estimate, u).ok();
    let mut out = tests
        .as_ref()
        .map_or_else(Vec::new, |t| record_residual_warnings(estimate, t, ""));
    let non_finite = non_finite_diagnostics(d);
    if !non_finite.is_empty() {
        out.push(Warning::new(
            WarningCode::NonFiniteResult,
            format!("non-finite results: {}", non_finite.join(", ")),
        ));
    }
    let record = estimate.samples() as f64 * estimate.sample_time_s();
    let f_min = d.bins.first().map_or(0.0, |k| *k as f64 / record);
    let varies = estimate
        .coefficients()
        .iter()
        .any(|c| estimate.is_varying(*c).unwrap_or(false));
    out.extend(short_length_scale(varies, d.length_scale_s, f_min));
    out.extend(problem_size_warnings(d));
    let failing = tests
        .as_ref()
        .is_some_and(|t| t.correlates_with_input() || t.has_outlier());
    out.extend(pass_warnings(estimate, iwls_asked, failing));
    out
}

/// Why a fit is refused when the input's RMS on the band is below `input_not_exciting`'s
/// share of its RMS (a zero or constant input identifies nothing); `None` when the input
/// has power in the band.
pub fn unexciting_input(u: &[f64], ts: f64, band_hz: [f64; 2]) -> Option<String> {
    lacks_excitation(u, u, ts, band_hz).map(|(in_band, rms)| {
        format!(
            "the input has no power in the band [{}, {}] Hz (its RMS there is {in_band:.3e} of {rms:.3e}): a zero or constant input identifies nothing; are u and y in the right order?",
            band_hz[0], band_hz[1]
        )
    })
}
