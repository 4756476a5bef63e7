//! The errors of an estimate against a simulated experiment's truth (the coefficients over the middle 80 %, the constants in posterior std, the frozen poles).

use num_complex::Complex64;

use ltvid_estimator::{Coefficient, LtvEstimate};
use ltvid_sim::Truth;

use crate::pipeline::analyse::Analysed;
use crate::pipeline::data::truth::SimulatedTruth;

/// Errors of the estimate against the truth (simulations only).
#[derive(Debug, Clone, PartialEq)]
pub struct TruthErrors {
    /// Per coefficient `(name, error)`: relative error for constants, RMS error over the
    /// middle 80 % relative to `max |truth|` for varying ones.
    pub coefficients: Vec<(String, f64, bool)>,
    /// Median distance of the frozen poles to the true slow-trajectory poles over the
    /// middle 80 %, relative to `pole_scale`.
    pub poles_median: f64,
    /// `sqrt(max |a0| / a2)` of the truth (for the pendulum `sqrt(g / l)`).
    pub pole_scale: f64,
    /// Per constant coefficient `(name, (estimate - truth) / posterior std)`.
    pub z_scores: Vec<(String, f64)>,
    /// Per varying coefficient `(name, fraction)`: the share of the output grid's points in
    /// the middle 80 % where the ±2σ posterior band holds the truth.
    pub coverage: Vec<(String, f64)>,
}

/// `sqrt(max |a0| / mean a2)` of a second-order truth (the pendulum's `sqrt(g / l)`): the
/// scale the frozen poles' errors are relative to.
pub(crate) fn pole_scale(truth: &Truth) -> f64 {
    let n = truth.y_slow.len();
    let a0_max = truth.coefficients[0]
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let a2_mean = truth.coefficients[2].iter().sum::<f64>() / n as f64;
    (a0_max / a2_mean).sqrt()
}

/// The distance of the pole `p` to the nearest true frozen pole at sample `i`.
pub(crate) fn pole_distance(p: Complex64, truth: &Truth, i: usize) -> f64 {
    truth.poles[i]
        .iter()
        .map(|q| (p - q).norm())
        .fold(f64::INFINITY, f64::min)
}

/// Errors of values of `a0`..`a2` at sample indices against the truth, as the LTV
/// estimate's are measured: for each `(name, points)` with `points` `(sample, value)`, the
/// RMS over the points in the middle 80 % of `value - truth`, relative to `max |truth|`
/// when `varying(name)`, else of `value - mean truth` relative to the mean (the windows'
/// values at their centres, a prediction on its grid).
pub(crate) fn errors_at(
    points: &[(String, Vec<(usize, f64)>)],
    truth: &Truth,
    varying: &dyn Fn(&str) -> bool,
) -> Vec<(String, f64)> {
    let n = truth.y_slow.len();
    let (lo, hi) = (n / 10, n - n / 10);
    let mut errors = Vec::new();
    for (order, series) in truth.coefficients.iter().enumerate().take(3) {
        let name = Coefficient::a(order).to_string();
        let Some((_, values)) = points.iter().find(|p| p.0 == name) else {
            continue;
        };
        let mean = series[lo..hi].iter().sum::<f64>() / (hi - lo) as f64;
        let is_varying = varying(&name);
        let scale = if is_varying {
            series.iter().fold(0.0f64, |m, v| m.max(v.abs()))
        } else {
            mean.abs()
        };
        let squares: Vec<f64> = values
            .iter()
            .filter(|(i, _)| (lo..hi).contains(i))
            .map(|(i, v)| (v - if is_varying { series[*i] } else { mean }).powi(2))
            .collect();
        if !squares.is_empty() {
            let rms = (squares.iter().sum::<f64>() / squares.len() as f64).sqrt();
            errors.push((name, rms / scale));
        }
    }
    errors
}

/// The truth in the estimate's normalisation: the simulators' coefficients have the
/// input's gain `b0 = 1`; an estimate with `a_k` fixed to 1 (`k <= 2`) has every
/// coefficient divided by the true `a_k(t)`, and so must the truth before the two are
/// compared (`None`: no change, `b0` or a coefficient the truth lacks is fixed). The frozen
/// poles do not depend on it.
pub(crate) fn normalised_truth(truth: &Truth, fixed: Coefficient) -> Option<Truth> {
    let order = (0..3).find(|k| Coefficient::a(*k) == fixed)?;
    let divisor = truth.coefficients[order].clone();
    if divisor.iter().any(|v| *v == 0.0 || !v.is_finite()) {
        return None;
    }
    let mut out = truth.clone();
    for series in out.coefficients.iter_mut() {
        series.iter_mut().zip(&divisor).for_each(|(v, d)| *v /= d);
    }
    Some(out)
}

pub(crate) fn truth_errors(
    estimate: &LtvEstimate,
    truth: &SimulatedTruth,
    analysed: &Analysed,
    ts: f64,
) -> TruthErrors {
    let (poles, grid) = (&analysed.poles, &analysed.grid);
    let normalised = normalised_truth(&truth.truth, estimate.fixed());
    let truth = normalised.as_ref().unwrap_or(&truth.truth);
    let n = truth.y_slow.len();
    let (lo, hi) = (n / 10, n - n / 10);
    let mut coefficients = Vec::new();
    let mut z_scores = Vec::new();
    let mut coverage = Vec::new();
    let (na, _) = estimate.orders();
    // The fixed coefficient is 1 by construction, as its normalised truth: no error row.
    for order in (0..=na.min(2)).filter(|k| Coefficient::a(*k) != estimate.fixed()) {
        let coefficient = Coefficient::a(order);
        let name = coefficient.to_string();
        let series = &truth.coefficients[order];
        let varying = estimate.is_varying(coefficient).unwrap_or(false);
        if varying {
            let scale = series.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let se: f64 = (lo..hi)
                .map(|i| {
                    (estimate
                        .coefficient(coefficient, i as f64 * ts)
                        .unwrap_or(f64::NAN)
                        - series[i])
                        .powi(2)
                })
                .sum();
            // The band on the output grid, as the analysis stage evaluated it.
            let (_, values, stds) = analysed
                .coefficients
                .iter()
                .find(|c| c.0 == name)
                .expect("every coefficient is on the grid");
            let middle: Vec<usize> = (0..grid.len())
                .filter(|g| (lo..hi).contains(&grid[*g]))
                .collect();
            let held = middle
                .iter()
                .filter(|g| (values[**g] - series[grid[**g]]).abs() <= 2.0 * stds[**g])
                .count();
            coverage.push((name.clone(), held as f64 / middle.len().max(1) as f64));
            coefficients.push((name, (se / (hi - lo) as f64).sqrt() / scale, true));
        } else {
            let mean = series[lo..hi].iter().sum::<f64>() / (hi - lo) as f64;
            let value = estimate.coefficient(coefficient, 0.0).unwrap_or(f64::NAN);
            let std = estimate
                .coefficient_std(coefficient, 0.0)
                .unwrap_or(f64::NAN);
            z_scores.push((name.clone(), (value - mean) / std));
            coefficients.push((name, (value - mean) / mean, false));
        }
    }
    let pole_scale = pole_scale(truth);
    let mut distances = Vec::new();
    for (g, i) in grid.iter().enumerate() {
        if *i < lo || *i >= hi {
            continue;
        }
        for branch in &poles.branches {
            distances.push(pole_distance(branch[g], truth, *i) / pole_scale);
        }
    }
    distances.sort_by(f64::total_cmp);
    TruthErrors {
        coefficients,
        poles_median: distances
            .get(distances.len() / 2)
            .copied()
            .unwrap_or(f64::NAN),
        pole_scale,
        z_scores,
        coverage,
    }
}
