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
//! by preconditioned GMRES (the operator applied by FFTs, a sparse LU of its banded part as
//! preconditioner) or by a dense LU with partial pivoting (faer); see [`Method`]. It stays bounded where the frozen model is unstable,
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

mod system;

use system::{BandSystem, Solver, Term, operator_terms};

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
    /// GMRES operator applications (`None`: solved densely, by choice or as a fallback).
    pub iterations: Option<usize>,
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
    let plan = RealDft::cached(n);
    let full = plan.forward(x);
    let mut band = vec![Complex64::new(0.0, 0.0); plan.bins()];
    for k in &estimate.diagnostics.bins {
        band[*k] = full[*k];
    }
    Ok(plan.inverse(&band))
}

/// The most bins of a dense simulation system (`2F x 2F` reals: 128 MiB at this bound,
/// factored in place): beyond it, a GMRES that does not converge ends in
/// [`AnalysisError::SimulationTooLarge`] instead of a dense fallback (a record of 10^4 s
/// over [0.01, 4] Hz has 40 000 bins: 51 GB dense).
pub const MAX_DENSE_BINS: usize = 2048;

/// [`AnalysisError::SimulationTooLarge`] for `bins` bins after GMRES's `report`.
fn too_large(bins: usize, iterations: usize, residual: f64) -> AnalysisError {
    AnalysisError::SimulationTooLarge {
        bins,
        limit: MAX_DENSE_BINS,
        iterations,
        residual,
        gib: (2.0 * bins as f64).powi(2) * 8.0 / (1u64 << 30) as f64,
    }
}

/// How [`Simulator`] solves the band system.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// Dense LU of the full `2F x 2F` real system (`O(F^3)`).
    Dense,
    /// Matrix-free GMRES (operator by FFTs) preconditioned by a sparse LU of the part of
    /// the operator within `bandwidth` bins of the diagonal; falls back to dense when it
    /// does not converge to `tolerance` within `max_iterations`.
    Iterative {
        /// Half-width in bins of the banded preconditioner.
        bandwidth: usize,
        /// Relative residual to reach.
        tolerance: f64,
        /// Operator applications allowed.
        max_iterations: usize,
    },
}

impl Default for Method {
    fn default() -> Self {
        Method::Iterative {
            bandwidth: 24,
            tolerance: 1e-10,
            max_iterations: 300,
        }
    }
}

/// The simulation operator of one estimate, prepared once (assembled and factored, or its
/// preconditioner factored) and applied to any number of inputs (estimation and validation
/// records share it).
pub struct Simulator<'a> {
    estimate: &'a LtvEstimate,
    terms: Vec<Term>,
    plan: RealDft,
    method: Method,
    solver: Solver,
}

impl<'a> Simulator<'a> {
    /// Prepare with the default method (preconditioned GMRES).
    pub fn new(estimate: &'a LtvEstimate) -> Result<Self> {
        Self::with_method(estimate, Method::default())
    }

    /// Prepare with an explicit method.
    pub fn with_method(estimate: &'a LtvEstimate, method: Method) -> Result<Self> {
        let plan = RealDft::cached(estimate.samples());
        let terms = operator_terms(estimate, &plan)?;
        let system = BandSystem {
            terms: &terms,
            bins: &estimate.diagnostics.bins,
            n: estimate.samples(),
        };
        let solver = match method {
            Method::Dense if system.bins.len() > MAX_DENSE_BINS => {
                return Err(too_large(system.bins.len(), 0, f64::NAN));
            }
            Method::Dense => system.dense(),
            Method::Iterative { bandwidth, .. } => system.banded_lu(bandwidth)?,
        };
        Ok(Self {
            estimate,
            terms,
            plan,
            method,
            solver,
        })
    }

    /// `A{y_hat}` on the band for the interleaved real vector `(Re Y_0, Im Y_0, ...)`,
    /// matrix-free: one inverse FFT and one FFT per term.
    fn apply(&self, v: &[f64]) -> Vec<f64> {
        let bins = &self.estimate.diagnostics.bins;
        let mut half = vec![Complex64::new(0.0, 0.0); self.plan.bins()];
        for (j, k) in bins.iter().enumerate() {
            half[*k] = Complex64::new(v[2 * j], v[2 * j + 1]);
        }
        let y = self.plan.inverse(&half);
        let mut out = vec![0.0; 2 * bins.len()];
        for t in &self.terms {
            let product: Vec<f64> = t.g.iter().zip(&y).map(|(a, b)| a * b).collect();
            let spectrum = self.plan.forward(&product);
            for (j, k) in bins.iter().enumerate() {
                let value = t.factor[j] * spectrum[*k];
                out[2 * j] += value.re;
                out[2 * j + 1] += value.im;
            }
        }
        out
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
        let rhs: Vec<f64> = input_side
            .iter()
            .zip(&transient)
            .flat_map(|(b, t)| {
                let v = b - t;
                [v.re, v.im]
            })
            .collect();
        let mut iterations = None;
        let solution: Vec<f64> = match (&self.solver, self.method) {
            (Solver::Dense(lu), _) => {
                let b = Mat::from_fn(2 * f, 1, |r, _| rhs[r]);
                let x = lu.solve(&b);
                (0..2 * f).map(|r| x[(r, 0)]).collect()
            }
            (
                Solver::Iterative { preconditioner },
                Method::Iterative {
                    tolerance,
                    max_iterations,
                    ..
                },
            ) => {
                let precondition = |v: &[f64]| -> Vec<f64> {
                    let b = Mat::from_fn(v.len(), 1, |r, _| v[r]);
                    let x = preconditioner.solve(&b);
                    (0..v.len()).map(|r| x[(r, 0)]).collect()
                };
                let apply = |v: &[f64]| self.apply(v);
                let (x, report) = crate::krylov::gmres(
                    &apply,
                    &precondition,
                    &rhs,
                    tolerance,
                    40,
                    max_iterations,
                );
                if report.converged {
                    iterations = Some(report.iterations);
                    x
                } else if f > MAX_DENSE_BINS {
                    return Err(too_large(f, report.iterations, report.relative_residual));
                } else {
                    // Fall back to the dense solve (correct, slower).
                    return Simulator::with_method(estimate, Method::Dense)?.simulate(u, boundary);
                }
            }
            (Solver::Iterative { .. }, Method::Dense) => unreachable!("solver matches method"),
        };
        let spectrum: Vec<Complex64> = (0..f)
            .map(|k| Complex64::new(solution[2 * k], solution[2 * k + 1]))
            .collect();
        if spectrum
            .iter()
            .any(|v| !(v.re.is_finite() && v.im.is_finite()))
        {
            return Err(AnalysisError::SimulationSingular);
        }
        let mut half = vec![Complex64::new(0.0, 0.0); self.plan.bins()];
        for (k, v) in bins.iter().zip(&spectrum) {
            half[*k] = *v;
        }
        Ok(Simulation {
            bins,
            output: self.plan.inverse(&half),
            spectrum,
            iterations,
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
        .map_err(|_| AnalysisError::TransientSingular)?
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
