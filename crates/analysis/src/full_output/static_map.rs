//! The static map `h(p)`: the output's slow part as a function of the scheduling variable
//! (a cell's open-circuit voltage of its state of charge), a linear spline on `M` equally
//! spaced knots whose weights `c` minimise the penalised least squares (a P-spline, Eilers
//! and Marx 1996)
//!
//! ```text
//! ||y - B c||^2 + lambda ||D c||^2,
//! ```
//!
//! with `B` the hat functions at the points and `D` the second differences, `lambda` the
//! minimiser of the generalised cross-validation `n RSS / (n - tr H)^2` (Craven and Wahba
//! 1979) on a logarithmic grid, `H = B (B'B + lambda D'D)^-1 B'`. The std at the knots is
//! the posterior's, `sigma^2 diag (B'B + lambda D'D)^-1` with `sigma^2 = RSS / (n - tr H)`:
//! it assumes residuals independent between points, which a dynamic model's misfit is not
//! (read it as a floor).

use nalgebra::{DMatrix, DVector};

use crate::error::{AnalysisError, Result, check_finite};

/// A static map tabulated at increasing knots, linear between them and extended linearly
/// by its end segments beyond them.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticMap {
    /// The knots, increasing.
    pub p: Vec<f64>,
    /// The map's values there.
    pub y: Vec<f64>,
    /// Their std (0 for a map given without one).
    pub std: Vec<f64>,
}

impl StaticMap {
    /// A map from its table: at least two strictly increasing finite knots, as many finite
    /// values and non-negative stds.
    pub fn new(p: Vec<f64>, y: Vec<f64>, std: Vec<f64>) -> Result<Self> {
        check_finite("static map knots", &p)?;
        check_finite("static map values", &y)?;
        check_finite("static map stds", &std)?;
        for (what, other) in [
            ("static map values", y.len()),
            ("static map stds", std.len()),
        ] {
            if other != p.len() {
                return Err(AnalysisError::LengthMismatch {
                    what,
                    left: other,
                    right: p.len(),
                });
            }
        }
        if p.len() < 2 || p.windows(2).any(|w| w[1] <= w[0]) {
            return Err(AnalysisError::FitFailed {
                what: "static map",
                reason: "needs at least two strictly increasing knots".into(),
            });
        }
        if std.iter().any(|s| *s < 0.0) {
            return Err(AnalysisError::FitFailed {
                what: "static map",
                reason: "a std is negative".into(),
            });
        }
        Ok(Self { p, y, std })
    }

    /// The segment of `p` and its weight on the segment's right knot (below 0 or above 1
    /// beyond the ends).
    fn segment(&self, p: f64) -> (usize, f64) {
        let last = self.p.len() - 2;
        let j = self
            .p
            .partition_point(|k| *k <= p)
            .saturating_sub(1)
            .min(last);
        (j, (p - self.p[j]) / (self.p[j + 1] - self.p[j]))
    }

    /// `h(p)`.
    pub fn eval(&self, p: f64) -> f64 {
        let (j, w) = self.segment(p);
        (1.0 - w) * self.y[j] + w * self.y[j + 1]
    }

    /// The std of `h(p)`, interpolated as the values (held at the ends' beyond them).
    pub fn std_at(&self, p: f64) -> f64 {
        let (j, w) = self.segment(p);
        let w = w.clamp(0.0, 1.0);
        (1.0 - w) * self.std[j] + w * self.std[j + 1]
    }

    /// `p` lies between the first and the last knot.
    pub fn covers(&self, p: f64) -> bool {
        p >= self.p[0] && p <= self.p[self.p.len() - 1]
    }
}

/// A fitted static map and what chose it.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticMapFit {
    /// The map, with the posterior std at its knots.
    pub map: StaticMap,
    /// The smoothing weight GCV chose.
    pub lambda: f64,
    /// `tr H`, the map's effective number of parameters.
    pub effective_parameters: f64,
    /// RMS of `y - h(p)` over the points.
    pub residual_rms: f64,
}

/// The hat functions on `knots` at `p`: `(left knot, weight on the right one)`.
pub(crate) fn hat(knots: &[f64], p: f64) -> (usize, f64) {
    let step = knots[1] - knots[0];
    let last = knots.len() - 2;
    let j = (((p - knots[0]) / step).floor().max(0.0) as usize).min(last);
    (j, ((p - knots[j]) / step).clamp(0.0, 1.0))
}

/// `M` equally spaced knots over the range of `p`.
pub(crate) fn knots_over(p: &[f64], count: usize) -> Result<Vec<f64>> {
    let lo = p.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = p.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) || count < 3 {
        return Err(AnalysisError::FitFailed {
            what: "static map",
            reason: format!(
                "the scheduling variable does not vary ([{lo}, {hi}]) or fewer than 3 knots"
            ),
        });
    }
    Ok((0..count)
        .map(|j| lo + (hi - lo) * j as f64 / (count - 1) as f64)
        .collect())
}

/// `D'D` of second differences on the first `knots` of `size` unknowns (the others
/// unpenalised).
pub(crate) fn second_difference_penalty(knots: usize, size: usize) -> DMatrix<f64> {
    let mut penalty = DMatrix::zeros(size, size);
    for j in 0..knots.saturating_sub(2) {
        let row = [(j, 1.0), (j + 1, -2.0), (j + 2, 1.0)];
        for (a, va) in row {
            for (b, vb) in row {
                penalty[(a, b)] += va * vb;
            }
        }
    }
    penalty
}

/// The penalised least squares `min ||y - X c||^2 + lambda c' P c` from its normal
/// equations, `lambda` chosen by GCV on a logarithmic grid about `tr X'X / tr P`.
pub(crate) struct Penalised {
    pub coefficients: DVector<f64>,
    pub lambda: f64,
    pub trace: f64,
    pub rss: f64,
    /// `(X'X + lambda P)^-1`.
    pub inverse: DMatrix<f64>,
}

pub(crate) fn penalised_by_gcv(
    xtx: &DMatrix<f64>,
    xty: &DVector<f64>,
    yty: f64,
    n: usize,
    penalty: &DMatrix<f64>,
) -> Result<Penalised> {
    let scale = xtx.trace() / penalty.trace().max(f64::MIN_POSITIVE);
    let mut best: Option<(f64, Penalised)> = None;
    for step in -16..=12 {
        let lambda = scale * 10f64.powf(step as f64 * 0.5);
        let system = xtx + penalty * lambda;
        let Some(cholesky) = system.cholesky() else {
            continue;
        };
        let inverse = cholesky.inverse();
        let coefficients = &inverse * xty;
        let rss =
            (yty - 2.0 * coefficients.dot(xty) + coefficients.dot(&(xtx * &coefficients))).max(0.0);
        let trace = (&inverse * xtx).trace();
        let dof = n as f64 - trace;
        if dof <= 0.0 {
            continue;
        }
        let gcv = n as f64 * rss / (dof * dof);
        if best.as_ref().is_none_or(|(g, _)| gcv < *g) {
            best = Some((
                gcv,
                Penalised {
                    coefficients,
                    lambda,
                    trace,
                    rss,
                    inverse,
                },
            ));
        }
    }
    best.map(|(_, fit)| fit).ok_or(AnalysisError::FitFailed {
        what: "penalised least squares",
        reason: "singular at every smoothing weight".into(),
    })
}

/// Fit `h(p)` to the points `(p_i, y_i)` on `knots` equally spaced knots (module docs).
/// Errors: unequal lengths, non-finite points, fewer points than `2 knots`, a `p` that does
/// not vary.
pub fn fit_static_map(p: &[f64], y: &[f64], knots: usize) -> Result<StaticMapFit> {
    check_finite("scheduling variable", p)?;
    check_finite("static map output", y)?;
    if p.len() != y.len() {
        return Err(AnalysisError::LengthMismatch {
            what: "scheduling variable and output",
            left: p.len(),
            right: y.len(),
        });
    }
    if p.len() < 2 * knots {
        return Err(AnalysisError::FitFailed {
            what: "static map",
            reason: format!("{} points are too few for {knots} knots", p.len()),
        });
    }
    let grid = knots_over(p, knots)?;
    let mut xtx = DMatrix::zeros(knots, knots);
    let mut xty = DVector::zeros(knots);
    for (pi, yi) in p.iter().zip(y) {
        let (j, w) = hat(&grid, *pi);
        let entries = [(j, 1.0 - w), (j + 1, w)];
        for (a, va) in entries {
            xty[a] += va * yi;
            for (b, vb) in entries {
                xtx[(a, b)] += va * vb;
            }
        }
    }
    let yty: f64 = y.iter().map(|v| v * v).sum();
    let penalty = second_difference_penalty(knots, knots);
    let fit = penalised_by_gcv(&xtx, &xty, yty, p.len(), &penalty)?;
    let sigma2 = fit.rss / (p.len() as f64 - fit.trace);
    let std = (0..knots)
        .map(|j| (sigma2 * fit.inverse[(j, j)]).max(0.0).sqrt())
        .collect();
    Ok(StaticMapFit {
        map: StaticMap::new(grid, fit.coefficients.iter().copied().collect(), std)?,
        lambda: fit.lambda,
        effective_parameters: fit.trace,
        residual_rms: (fit.rss / p.len() as f64).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// An OCV-like curve with a knee and a plateau, plus white noise of 2 mV: the P-spline
    /// follows it within a few noise stds, its posterior std covers the error at about the
    /// nominal rate, and the smoothing is neither the interpolant nor the straight line.
    #[test]
    fn a_noisy_curve_is_recovered_within_its_band() {
        let curve = |p: f64| 3.4 + 0.6 * p + 0.05 * (8.0 * p).tanh() - 0.2 * (-30.0 * p).exp();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let noise = Normal::new(0.0, 0.002).unwrap();
        let p: Vec<f64> = (0..20_000)
            .map(|i| 0.05 + 0.9 * i as f64 / 19_999.0)
            .collect();
        let y: Vec<f64> = p
            .iter()
            .map(|v| curve(*v) + noise.sample(&mut rng))
            .collect();
        let fit = fit_static_map(&p, &y, 40).unwrap();
        let mut within = 0;
        for (k, v) in fit.map.p.iter().enumerate().skip(1).take(38) {
            let error = fit.map.y[k] - curve(*v);
            assert!(error.abs() < 1e-3, "knot {v}: {error}");
            within += usize::from(error.abs() < 2.0 * fit.map.std[k]);
        }
        assert!(within >= 28, "{within} of 38 knots within 2 std");
        assert!(
            (fit.residual_rms - 0.002).abs() < 1e-4,
            "{}",
            fit.residual_rms
        );
        assert!(fit.effective_parameters > 5.0 && fit.effective_parameters < 39.0);
        // Between knots and beyond the ends: linear.
        let mid = 0.5 * (fit.map.p[3] + fit.map.p[4]);
        assert!((fit.map.eval(mid) - 0.5 * (fit.map.y[3] + fit.map.y[4])).abs() < 1e-15);
        let slope = (fit.map.y[1] - fit.map.y[0]) / (fit.map.p[1] - fit.map.p[0]);
        let below = fit.map.eval(fit.map.p[0] - 0.01);
        assert!((below - (fit.map.y[0] - 0.01 * slope)).abs() < 1e-12);
    }

    #[test]
    fn a_constant_scheduling_variable_and_short_records_are_errors() {
        assert!(fit_static_map(&[1.0; 100], &[0.0; 100], 10).is_err());
        assert!(fit_static_map(&[0.0, 1.0, 2.0], &[0.0; 3], 10).is_err());
        assert!(StaticMap::new(vec![0.0, 0.0], vec![1.0, 1.0], vec![0.0; 2]).is_err());
    }
}
