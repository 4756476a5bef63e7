//! The estimate against local fits of the same model: a coefficient declared constant
//! that truly varies (a closed loop's fit and residual test do not see it), or a varying
//! coefficient whose trajectory cannot follow the record (a length scale far longer than
//! the record), leaves the quarters of the record telling another story.
//!
//! The record is cut into [`QUARTERS`] equal parts and the run's model (its structure and
//! settings) is fitted to each. For every coefficient but the fixed one, the quarter's
//! estimate (its mean over the quarter) is compared with the run's estimate's mean over the
//! same quarter; `local_fit_disagrees` is raised when some quarter differs by more than
//! [`LOCAL_SHARE`] of the coefficient's scale (the largest `|a_n(t)|` of the run's estimate
//! or of the quarters') and by more than [`LOCAL_STD`] of the quarter's posterior std. A
//! quarter whose errors-in-variables passes did not settle (a cycle between two estimates,
//! or the cap of passes) tells no story of its own and is left out of the comparison (the
//! run's `local_check_left_out_s`, in summary.json and report.md). The
//! check is skipped when a quarter is shorter than `1 / f_min` or the record longer than
//! [`MAX_CHECKED_SAMPLES`] (its cost is about one more fit of the whole record).

use ltvid_estimator::{Coefficient, Feedback, LtvEstimate};

use crate::pipeline::baselines::frozen_config;
use crate::pipeline::checks::fit::gtls_unsettled;
use crate::pipeline::config::ExperimentConfig;
use crate::pipeline::model::estimator::estimator;
use crate::pipeline::warning::{Warning, WarningCode};

/// How many parts the record is cut into.
pub const QUARTERS: usize = 4;

/// A quarter differs by more than this share of the coefficient's scale.
pub const LOCAL_SHARE: f64 = 0.1;

/// ... and by more than this many of its posterior std.
pub const LOCAL_STD: f64 = 5.0;

/// Records longer than this are not checked.
pub const MAX_CHECKED_SAMPLES: usize = 2_000_000;

/// The mean of `estimate`'s coefficient `c` over the samples `range` (every 16th).
fn mean_over(
    estimate: &LtvEstimate,
    c: Coefficient,
    range: std::ops::Range<usize>,
    offset: usize,
) -> Option<f64> {
    let ts = estimate.sample_time_s();
    let points: Vec<f64> = range
        .step_by(16)
        .filter_map(|i| estimate.coefficient(c, (i - offset) as f64 * ts).ok())
        .collect();
    (!points.is_empty()).then(|| points.iter().sum::<f64>() / points.len() as f64)
}

/// `local_fit_disagrees` for each coefficient some quarter's own fit contradicts (module
/// docs), and the start (s) of each quarter left out of the comparison; nothing when the
/// check does not apply or a quarter cannot be fitted.
pub fn local_warnings(
    config: &ExperimentConfig,
    estimate: &LtvEstimate,
    (u, y, ts): (&[f64], &[f64], f64),
    feedback: &Feedback,
) -> (Vec<Warning>, Vec<f64>) {
    let n = u.len();
    let quarter = n / QUARTERS;
    if n > MAX_CHECKED_SAMPLES || (quarter as f64 * ts) * config.estimator.band_hz[0] < 1.0 {
        return (Vec::new(), Vec::new());
    }
    let Some(locals) = quarter_fits(config, estimate, (u, y, ts), feedback) else {
        return (Vec::new(), Vec::new());
    };
    // A quarter whose errors-in-variables passes did not converge is one state of a cycle
    // or of a creep, no fit of its own to compare.
    let (unsettled, settled): (Vec<_>, Vec<_>) = locals
        .iter()
        .partition(|(_, local)| gtls_unsettled(&local.diagnostics));
    let left_out = unsettled
        .iter()
        .map(|(range, _)| range.start as f64 * ts)
        .collect();
    (comparisons(estimate, &settled, ts), left_out)
}

/// The warnings of the settled quarters' comparisons (module docs).
fn comparisons(
    estimate: &LtvEstimate,
    settled: &[&(std::ops::Range<usize>, LtvEstimate)],
    ts: f64,
) -> Vec<Warning> {
    let mut out = Vec::new();
    for c in estimate.coefficients() {
        if c == estimate.fixed() {
            continue;
        }
        let mut rows = Vec::new();
        for (range, local) in settled.iter().copied() {
            let centre = (range.end - range.start) as f64 * 0.5 * ts;
            let (Some(global), Some(own), Ok(std)) = (
                mean_over(estimate, c, range.clone(), 0),
                mean_over(local, c, range.clone(), range.start),
                local.coefficient_std(c, centre),
            ) else {
                return out;
            };
            rows.push((range.start as f64 * ts, global, own, std));
        }
        let scale = estimate
            .sampled_coefficient(c, 0)
            .map(|s| s.iter().step_by(16).fold(0.0f64, |m, v| m.max(v.abs())))
            .unwrap_or(0.0)
            .max(rows.iter().fold(0.0f64, |m, r| m.max(r.2.abs())));
        let worst = rows
            .iter()
            .filter(|(_, global, own, std)| {
                let gap = (own - global).abs();
                gap > LOCAL_SHARE * scale && gap > LOCAL_STD * std
            })
            .max_by(|a, b| (a.2 - a.1).abs().total_cmp(&(b.2 - b.1).abs()));
        if let Some((start, global, own, std)) = worst {
            let declared = match estimate.is_varying(c).unwrap_or(false) {
                true => {
                    "varying: its trajectory cannot follow the record (a length scale too long for how fast it moves?)"
                }
                false => {
                    "declared constant: it varies along the record (let it vary, `[model] varying`)"
                }
            };
            out.push(Warning::new(
                WarningCode::LocalFitDisagrees,
                format!(
                    "{c} is {global:.4e} on average over the quarter from t = {start:.1} s, but {own:.4e} ± {std:.1e} fitted on that quarter alone: {declared}; the coefficients and their bands are not to be trusted"
                ),
            ));
        }
    }
    out
}

/// The run's model fitted to each quarter of the record, with the quarter's samples; `None`
/// when one cannot be fitted.
fn quarter_fits(
    config: &ExperimentConfig,
    estimate: &LtvEstimate,
    (u, y, ts): (&[f64], &[f64], f64),
    feedback: &Feedback,
) -> Option<Vec<(std::ops::Range<usize>, LtvEstimate)>> {
    let quarter = u.len() / QUARTERS;
    // A length scale beyond a quarter lets nothing vary within one: fit the quarters
    // with every coefficient constant (the estimator may refuse such a length scale on a
    // quarter).
    let frozen;
    let quarter_config = match estimate.diagnostics.length_scale_s > quarter as f64 * ts {
        true => {
            frozen = frozen_config(config);
            &frozen
        }
        false => config,
    };
    let Ok(fit) = estimator(quarter_config, feedback.clone()) else {
        return None;
    };
    let mut locals = Vec::with_capacity(QUARTERS);
    for k in 0..QUARTERS {
        let range = k * quarter..(k + 1) * quarter;
        match fit.fit(&u[range.clone()], &y[range.clone()], ts) {
            Ok(local) => locals.push((range, local)),
            Err(_) => return None,
        }
    }
    Some(locals)
}
