//! The scheduling variables' own error in a prediction's bands (`docs/method.md`, "The
//! scheduling variable's own error"). A prediction reads the model at the record's
//! scheduling signal `p(t)`; where `p` is itself off (a state of charge counted from a
//! current of a drifting gain, an angle taken from a trend that missed part of the slow
//! motion), every coefficient and the whole output are read at the wrong point. With the
//! std `sigma_p` of that error the prediction is read again at `p + sigma_p` (the error taken
//! as one shift over the record, as a counting error or a missed remainder is), and the
//! difference is added to the band in quadrature: `var g += (g(p + sigma_p) - g(p))^2`, and
//! likewise for the whole output and the second variable.
//!
//! `sigma_p` is `[data] scheduling_std` when given; for a model scheduled on the output's
//! slow trend, the output's slow remainder (what the trend left in the small signal,
//! `crate::pipeline::slow::leakage`) otherwise; zero for a column without a std. The
//! identification record's own declared std (`lpv.json`'s `scheduling_std`) is added in
//! quadrature: a shift of its `p` moved every point the maps were fitted to, so the maps
//! are off by their slope times it wherever they are read. (The identification record's
//! trend remainder is not: along the record it varies, and the maps, fitted through many
//! points of `p`, average it as noise in `p` rather than carry it as one shift.)

use crate::pipeline::PipelineError;
use crate::pipeline::analyse::full_output::whole_output_along;
use crate::pipeline::analyse::lpv_model::LpvModel;
use crate::pipeline::analyse::scheduling::Scheduling;
use crate::pipeline::config::ExperimentConfig;
use crate::pipeline::slow::leakage::SlowPartReading;

/// The std of each scheduling signal's own error on this record and on the model's
/// identification record, in quadrature (module docs): `[p, q]`, zero where none is known.
pub(crate) fn scheduling_errors(
    model: &LpvModel,
    config: &ExperimentConfig,
    slow_part: Option<&SlowPartReading>,
) -> [f64; 2] {
    let given = config.data.as_ref().and_then(|d| d.scheduling_stds());
    let remainder = slow_part
        .and_then(|s| s.output)
        .map(|o| o.remainder_rms)
        .filter(|_| model.scheduling == "output_trend");
    let first = given.map(|s| s[0]).or(remainder).unwrap_or(0.0);
    let second = given.map_or(0.0, |s| s[1]);
    let [model_first, model_second] = model.scheduling_std.unwrap_or([0.0, 0.0]);
    [first.hypot(model_first), second.hypot(model_second)]
}

/// The signal `p` (or `q`) shifted by `sigma`.
fn shifted(signal: &[f64], sigma: f64) -> Vec<f64> {
    signal.iter().map(|v| v + sigma).collect()
}

/// Each coefficient's std at each sample widened by the scheduling errors `sigma` along
/// `(p, q)`: `per_sample` the coefficients' `(name, values, stds)` at the record's own
/// points, in the order of `LpvModel::coefficients_at`. Errors: those of the model's
/// evaluation.
pub(crate) fn widen_coefficients(
    model: &LpvModel,
    (p, q): Scheduling<'_>,
    sigma: [f64; 2],
    per_sample: &mut [super::Trajectory],
) -> Result<(), PipelineError> {
    for k in 0..p.len() {
        let at = (p[k], q.map(|q| q[k]));
        let moves = [
            (sigma[0] > 0.0).then(|| (at.0 + sigma[0], at.1)),
            (sigma[1] > 0.0 && at.1.is_some()).then(|| (at.0, at.1.map(|v| v + sigma[1]))),
        ];
        for point in moves.into_iter().flatten() {
            let there = model.coefficients_at(point, true)?;
            for ((_, values, stds), moved) in per_sample.iter_mut().zip(&there) {
                stds[k] = stds[k].hypot(moved.1 - values[k]);
            }
        }
    }
    Ok(())
}

/// The whole output's std `y_std` widened by the scheduling errors `sigma` (module docs),
/// `y_full` the whole output along the record's own `(p, q)`. Errors: a response that
/// diverges.
pub(crate) fn widen_whole(
    model: &LpvModel,
    (u, (p, q), ts): (&[f64], Scheduling<'_>, f64),
    sigma: [f64; 2],
    (y_full, y_std): (&[f64], &mut [f64]),
) -> Result<(), PipelineError> {
    let mut add = |moved: Vec<f64>| {
        for ((std, a), b) in y_std.iter_mut().zip(y_full).zip(moved) {
            *std = std.hypot(b - a);
        }
    };
    if sigma[0] > 0.0 {
        add(whole_output_along(
            model,
            (u, (&shifted(p, sigma[0]), q), ts),
        )?);
    }
    if let (Some(q), true) = (q, sigma[1] > 0.0) {
        add(whole_output_along(
            model,
            (u, (p, Some(&shifted(q, sigma[1]))), ts),
        )?);
    }
    Ok(())
}
