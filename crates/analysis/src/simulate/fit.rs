//! A simulated output, the transient of another record, and the fit metric (see the
//! parent module's docs).

use faer::Mat;
use faer::linalg::solvers::Solve;
use num_complex::Complex64;

use ltvid_estimator::{LtvEstimate, Side};
use ltvid_signals::RealDft;

use crate::error::{AnalysisError, Result, check_finite, check_record_signal};

/// A simulated output on the band.
#[derive(Debug, Clone, PartialEq)]
pub struct Simulation {
    /// The band bins.
    pub bins: Vec<usize>,
    /// `Y_hat(k)` on the band bins (DFT normalisation of `ltvid_signals::dft`).
    pub spectrum: Vec<Complex64>,
    /// The band-limited `y_hat(t)` at the sample times.
    pub output: Vec<f64>,
    /// GMRES operator applications (`None`: solved densely, by choice or as a fallback).
    pub iterations: Option<usize>,
}

/// Least-squares transient and smooth term of a record `(u, y)` with the estimated
/// coefficients frozen: minimise `|A{y} - B{u} + T|^2` over `T` in the span of the
/// estimate's transient and smooth columns. Returns `T` on the band.
pub fn fit_boundary(estimate: &LtvEstimate, u: &[f64], y: &[f64]) -> Result<Vec<Complex64>> {
    fit_boundary_weighted(estimate, u, y, None)
}

/// [`fit_boundary`] with per-bin weights `w_k` (minimise `sum_k w_k |A{y} - B{u} + T|_k^2`;
/// `None`: all 1), as the estimator weighs the bins (`1 / sigma_k^2`).
pub fn fit_boundary_weighted(
    estimate: &LtvEstimate,
    u: &[f64],
    y: &[f64],
    weights: Option<&[f64]>,
) -> Result<Vec<Complex64>> {
    equation_error_and_boundary(estimate, u, y, weights).map(|(_, boundary)| boundary)
}

/// `A{y} - B{u}` of the record `(u, y)` with the coefficients frozen, and the terms `T` of
/// [`fit_boundary_weighted`]: the record's residual is their sum.
pub(crate) fn equation_error_and_boundary(
    estimate: &LtvEstimate,
    u: &[f64],
    y: &[f64],
    weights: Option<&[f64]>,
) -> Result<(Vec<Complex64>, Vec<Complex64>)> {
    check_finite("output", y)?;
    if y.len() != u.len() {
        return Err(AnalysisError::LengthMismatch {
            what: "input and output",
            left: u.len(),
            right: y.len(),
        });
    }
    let a = estimate.apply_operator(Side::Output, y)?;
    let b = estimate.apply_operator(Side::Input, u)?;
    let error: Vec<Complex64> = a.iter().zip(&b).map(|(a, b)| a - b).collect();
    let target: Vec<Complex64> = error.iter().map(|e| -e).collect();
    let columns = estimate.boundary_and_smooth_columns();
    let p = columns.len();
    if p == 0 {
        let zero = vec![Complex64::new(0.0, 0.0); target.len()];
        return Ok((error, zero));
    }
    let weight = |k: usize| weights.map_or(1.0, |w| w[k]);
    let gram = |x: &[Complex64], y: &[Complex64]| -> f64 {
        x.iter()
            .zip(y)
            .enumerate()
            .map(|(k, (a, b))| weight(k) * (a.re * b.re + a.im * b.im))
            .sum()
    };
    let diag: Vec<f64> = columns
        .iter()
        .map(|c| gram(c, c).sqrt().max(f64::MIN_POSITIVE))
        .collect();
    // Jacobi-scaled normal equations with a 1e-10 ridge (the smooth and transient columns
    // are nearly collinear at the low bins).
    let h = Mat::from_fn(p, p, |i, j| {
        gram(&columns[i], &columns[j]) / (diag[i] * diag[j]) + if i == j { 1e-10 } else { 0.0 }
    });
    let rhs = Mat::from_fn(p, 1, |i, _| gram(&columns[i], &target) / diag[i]);
    let z = h
        .llt(faer::Side::Lower)
        .map_err(|_| AnalysisError::TransientSingular)?
        .solve(&rhs);
    let boundary = (0..target.len())
        .map(|k| (0..p).map(|i| columns[i][k] * (z[(i, 0)] / diag[i])).sum())
        .collect();
    Ok((error, boundary))
}

/// The fit `1 - RMS(y - y_hat) / RMS(y)` on the band bins (a fraction; 1 is perfect).
pub fn fit_on_band(estimate: &LtvEstimate, y: &[f64], simulation: &Simulation) -> Result<f64> {
    let n = estimate.samples();
    check_record_signal("output", "output and estimation record", y, n)?;
    let full = RealDft::cached(n).forward(y);
    let mut err = 0.0;
    let mut power = 0.0;
    for (k, v) in simulation.bins.iter().zip(&simulation.spectrum) {
        err += (full[*k] - v).norm_sqr();
        power += full[*k].norm_sqr();
    }
    if power == 0.0 {
        return Err(AnalysisError::NoPowerInBand);
    }
    Ok(1.0 - (err / power).sqrt())
}
