//! Frequency-domain simulation of an estimated LTV model and the fit metric.
//!
//! For an input `u`, find the band-limited `y_hat` (unknowns: the real and imaginary parts
//! of its DFT on the band bins) such that the estimated equation holds on those bins:
//!
//! ```text
//! A{y_hat}(k) = B{u}(k) - T(k),       k in the band,
//! ```
//!
//! with `A{y} = sum_n DFT{a_n(t) y^(n)}` in the estimator's adjoint-Leibniz form,
//! `B{u}` likewise, and `T` the transient polynomial plus smooth term, **not free** (a free
//! transient leaves a null space): on the estimation record `T` comes from the estimate, on
//! another record it is first fitted by least squares with the coefficients frozen.
//!
//! For a real band-limited `y_hat`, `DFT{g y_hat}(k) = (1/N) sum_{k'} [G(k - k') Y(k') +
//! G(k + k') conj(Y(k'))]` (circular indices, `G` the DFT of the sampled `g`), so the
//! system is real-linear in `(Re Y, Im Y)` and square: it is assembled densely and solved
//! by LU with partial pivoting (faer), factored once per estimate ([`Simulator`]). It stays bounded where the frozen model is unstable,
//! unlike a time-domain simulation.
//!
//! The fit (the paper's eq. 21) is `1 - RMS(y - y_hat) / RMS(y)` on the band, by Parseval
//! on the band bins.

use faer::Mat;
use faer::linalg::solvers::Solve;
use num_complex::Complex64;

use ltvid_estimator::{LtvEstimate, Side};
use ltvid_signals::RealDft;

use crate::error::{AnalysisError, Result, check_finite};

/// Where the transient and smooth terms of the simulation come from.
#[derive(Debug, Clone, Copy)]
pub enum Boundary<'a> {
    /// The estimate's own (only for the estimation record).
    FromEstimate,
    /// Fitted by least squares on this measured output with the coefficients frozen
    /// (validation records, or a model that was not estimated on this record).
    FitOn(&'a [f64]),
}

/// A simulated output on the band.
#[derive(Debug, Clone, PartialEq)]
pub struct Simulation {
    /// The band bins.
    pub bins: Vec<usize>,
    /// `Y_hat(k)` on the band bins (DFT normalisation of `ltvid_signals::dft`).
    pub spectrum: Vec<Complex64>,
    /// The band-limited `y_hat(t)` at the sample times.
    pub output: Vec<f64>,
}

/// The band-pass of `x` on the estimate's band (the measured counterpart of `y_hat`).
pub fn band_pass(estimate: &LtvEstimate, x: &[f64]) -> Result<Vec<f64>> {
    let n = estimate.samples();
    if x.len() != n {
        return Err(AnalysisError::LengthMismatch {
            what: "signal and estimation record",
            left: x.len(),
            right: n,
        });
    }
    let plan = RealDft::new(n);
    let full = plan.forward(x);
    let mut band = vec![Complex64::new(0.0, 0.0); plan.bins()];
    for k in &estimate.diagnostics.bins {
        band[*k] = full[*k];
    }
    Ok(plan.inverse(&band))
}

/// The factored simulation operator of one estimate: assembled and LU-factored once,
/// then applied to any number of inputs (estimation and validation records share it).
pub struct Simulator<'a> {
    estimate: &'a LtvEstimate,
    lu: faer::linalg::solvers::PartialPivLu<f64>,
}

impl<'a> Simulator<'a> {
    /// Assemble `A` on the band bins of `estimate` and factor it.
    pub fn new(estimate: &'a LtvEstimate) -> Result<Self> {
        let n = estimate.samples();
        let bins = &estimate.diagnostics.bins;
        let f = bins.len();
        let jw = estimate.band_jw();
        let plan = RealDft::new(n);
        let (na, _) = estimate.orders();
        let mut c = vec![Complex64::new(0.0, 0.0); f * f];
        let mut d = vec![Complex64::new(0.0, 0.0); f * f];
        let inv_n = 1.0 / n as f64;
        for order in 0..=na {
            let name = format!("a{order}");
            for i in 0..=order {
                let g = estimate.sampled_coefficient(&name, i)?;
                if g.iter().all(|v| *v == 0.0) {
                    continue;
                }
                let half = plan.forward(&g);
                // The full DFT of the real g, indexed circularly.
                let full: Vec<Complex64> = (0..n)
                    .map(|m| {
                        if m <= n / 2 {
                            half[m]
                        } else {
                            half[n - m].conj()
                        }
                    })
                    .collect();
                let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
                let binom = binomial(order, i);
                for (row, k) in bins.iter().enumerate() {
                    let factor = jw[row].powu((order - i) as u32) * (sign * binom * inv_n);
                    for (col, k2) in bins.iter().enumerate() {
                        c[row * f + col] += factor * full[(k + n - k2) % n];
                        d[row * f + col] += factor * full[(k + k2) % n];
                    }
                }
            }
        }
        // Real system in (a, b) with Y = a + j b: (C + D) a + j (C - D) b = rhs.
        let m = Mat::from_fn(2 * f, 2 * f, |r, col| {
            let (row, real_row) = (r / 2, r % 2 == 0);
            let (k2, is_a) = if col < f {
                (col, true)
            } else {
                (col - f, false)
            };
            let cc = c[row * f + k2];
            let dd = d[row * f + k2];
            let entry = if is_a {
                cc + dd
            } else {
                Complex64::new(0.0, 1.0) * (cc - dd)
            };
            if real_row { entry.re } else { entry.im }
        });
        Ok(Self {
            estimate,
            lu: m.partial_piv_lu(),
        })
    }

    /// Simulate the model for the input `u` (same length as the estimation record).
    pub fn simulate(&self, u: &[f64], boundary: Boundary<'_>) -> Result<Simulation> {
        let estimate = self.estimate;
        let n = estimate.samples();
        check_finite("input", u)?;
        if u.len() != n {
            return Err(AnalysisError::LengthMismatch {
                what: "input and estimation record",
                left: u.len(),
                right: n,
            });
        }
        let bins = estimate.diagnostics.bins.clone();
        let f = bins.len();
        let input_side = estimate.apply_operator(Side::Input, u)?;
        let transient = match boundary {
            Boundary::FromEstimate => estimate.boundary_and_smooth(),
            Boundary::FitOn(y) => fit_boundary(estimate, u, y)?,
        };
        let rhs: Vec<Complex64> = input_side
            .iter()
            .zip(&transient)
            .map(|(b, t)| b - t)
            .collect();
        let b = Mat::from_fn(2 * f, 1, |r, _| {
            if r % 2 == 0 {
                rhs[r / 2].re
            } else {
                rhs[r / 2].im
            }
        });
        let solution = self.lu.solve(&b);
        let spectrum: Vec<Complex64> = (0..f)
            .map(|k| Complex64::new(solution[(k, 0)], solution[(f + k, 0)]))
            .collect();
        if spectrum
            .iter()
            .any(|v| !(v.re.is_finite() && v.im.is_finite()))
        {
            return Err(AnalysisError::Singular(
                "the frequency-domain simulation system is singular".into(),
            ));
        }
        let plan = RealDft::new(n);
        let mut half = vec![Complex64::new(0.0, 0.0); plan.bins()];
        for (k, v) in bins.iter().zip(&spectrum) {
            half[*k] = *v;
        }
        Ok(Simulation {
            bins,
            output: plan.inverse(&half),
            spectrum,
        })
    }
}

/// Simulate the estimated model for the input `u` (assembles and factors the operator;
/// use [`Simulator`] to simulate several inputs with one factorisation).
pub fn simulate_output(
    estimate: &LtvEstimate,
    u: &[f64],
    boundary: Boundary<'_>,
) -> Result<Simulation> {
    Simulator::new(estimate)?.simulate(u, boundary)
}

fn binomial(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

/// Least-squares transient and smooth term of a record `(u, y)` with the estimated
/// coefficients frozen: minimise `|A{y} - B{u} + T|^2` over `T` in the span of the
/// estimate's transient and smooth columns. Returns `T` on the band.
pub fn fit_boundary(estimate: &LtvEstimate, u: &[f64], y: &[f64]) -> Result<Vec<Complex64>> {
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
    let target: Vec<Complex64> = a.iter().zip(&b).map(|(a, b)| b - a).collect();
    let columns = estimate.boundary_and_smooth_columns();
    let p = columns.len();
    if p == 0 {
        return Ok(vec![Complex64::new(0.0, 0.0); target.len()]);
    }
    let gram = |x: &[Complex64], y: &[Complex64]| -> f64 {
        x.iter()
            .zip(y)
            .map(|(a, b)| a.re * b.re + a.im * b.im)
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
        .map_err(|_| AnalysisError::Singular("transient least squares is singular".into()))?
        .solve(&rhs);
    Ok((0..target.len())
        .map(|k| (0..p).map(|i| columns[i][k] * (z[(i, 0)] / diag[i])).sum())
        .collect())
}

/// The fit `1 - RMS(y - y_hat) / RMS(y)` on the band bins (a fraction; 1 is perfect).
pub fn fit_on_band(estimate: &LtvEstimate, y: &[f64], simulation: &Simulation) -> Result<f64> {
    check_finite("output", y)?;
    let n = estimate.samples();
    if y.len() != n {
        return Err(AnalysisError::LengthMismatch {
            what: "output and estimation record",
            left: y.len(),
            right: n,
        });
    }
    let full = RealDft::new(n).forward(y);
    let mut err = 0.0;
    let mut power = 0.0;
    for (k, v) in simulation.bins.iter().zip(&simulation.spectrum) {
        err += (full[*k] - v).norm_sqr();
        power += full[*k].norm_sqr();
    }
    if power == 0.0 {
        return Err(AnalysisError::Singular(
            "the output has no power in the band".into(),
        ));
    }
    Ok(1.0 - (err / power).sqrt())
}
