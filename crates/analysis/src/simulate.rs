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
//! In closed loop `u = C (r - y)` with `C` known, [`Simulator::closed_loop`] solves
//! `A{y_hat} + B{C y_hat} = B{w} - T` with `w = u + C y` (`C r` for the right controller):
//! the error `(A + B C)^-1 E` stays bounded where the open loop's `A^-1 E` does not (a
//! frozen integrator, an unstable segment). See `docs/method.md`, "The fit".
//!
//! The fit (the paper's eq. 21) is `1 - RMS(y - y_hat) / RMS(y)` on the band, by Parseval
//! on the band bins.

use faer::Mat;
use faer::linalg::solvers::Solve;
use num_complex::Complex64;

use std::f64::consts::PI;

use ltvid_estimator::{Controller, LtvEstimate, Side};
use ltvid_signals::RealDft;

use crate::error::{AnalysisError, Result, check_record_signal};

mod fit;
mod system;

pub(crate) use fit::equation_error_and_boundary;
pub use fit::{Simulation, fit_boundary, fit_boundary_weighted, fit_on_band};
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
    let bins = &estimate.diagnostics.bins;
    Ok(plan.inverse_on_bins(bins, bins.iter().map(|k| full[*k])))
}

/// The most bins of a dense simulation system (`2F x 2F` reals: 128 MiB at this bound,
/// factored in place): beyond it, a GMRES that does not converge ends in
/// [`AnalysisError::SimulationTooLarge`] instead of a dense fallback (a record of 10^4 s
/// over [0.01, 4] Hz has 40 000 bins: 51 GB dense).
pub const MAX_DENSE_BINS: usize = 2048;

/// The relative residual a GMRES solution that missed its tolerance is still taken at when
/// no dense fallback is allowed (above [`MAX_DENSE_BINS`]): the simulated output is then
/// accurate to about this share, far below any fit's resolution or a record's noise. Below
/// the dense bound the dense solve is taken instead, as before.
pub const ACCEPTED_RESIDUAL: f64 = 1e-6;

/// The banded preconditioner's half-width in bins when GMRES did not converge with the
/// method's own: a coefficient that moves within a record couples bins as far apart as
/// its spectrum is wide (a length scale `l` over a record `T` reaches about `3 T / l`
/// bins), and a preconditioner that leaves those couplings out can stall GMRES. Tried
/// before the dense fallback, which it spares above [`MAX_DENSE_BINS`].
pub const WIDE_BANDWIDTH: usize = 64;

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
    /// does not converge to `tolerance` within `max_iterations` (or stagnates: a restart
    /// cycle's rate would not get there, see [`crate::krylov::gmres`]).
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
            bandwidth: 8,
            tolerance: 1e-10,
            max_iterations: 300,
        }
    }
}

/// The simulation operator of one estimate, prepared once (assembled and factored, or its
/// preconditioner factored) and applied to any number of inputs (estimation and validation
/// records share it). In closed loop ([`Simulator::closed_loop`]) the operator is
/// `A + B C`, with the controller `C` acting on the simulated output.
pub struct Simulator<'a> {
    estimate: &'a LtvEstimate,
    terms: Vec<Term>,
    /// Closed loop: the input side's terms and `C(j w_k)` on the band bins.
    loop_terms: Vec<Term>,
    loop_gain: Vec<Complex64>,
    controller: Option<Controller>,
    plan: RealDft,
    /// The buffers of the operator product's inverse (the signal) and forward transforms,
    /// reused by every product (on a long record a buffer allocated per product costs its
    /// page faults every time).
    buffers: std::sync::Mutex<[ltvid_signals::DftBuffers; 2]>,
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
        Self::build(estimate, method, None)
    }

    /// Prepare the closed loop `u = C (r - y)` with the default method: simulate with
    /// [`Simulator::simulate_loop`]. Well-conditioned where the open-loop model is not
    /// (a frozen integrator, an unstable segment), since the loop is stable.
    pub fn closed_loop(estimate: &'a LtvEstimate, controller: &Controller) -> Result<Self> {
        Self::closed_loop_with_method(estimate, controller, Method::default())
    }

    /// [`Simulator::closed_loop`] with an explicit method.
    pub fn closed_loop_with_method(
        estimate: &'a LtvEstimate,
        controller: &Controller,
        method: Method,
    ) -> Result<Self> {
        Self::build(estimate, method, Some(controller.clone()))
    }

    fn build(
        estimate: &'a LtvEstimate,
        method: Method,
        controller: Option<Controller>,
    ) -> Result<Self> {
        let plan = RealDft::cached(estimate.samples());
        let terms = operator_terms(estimate, &plan, Side::Output);
        let ts = estimate.sample_time_s();
        let (loop_terms, loop_gain) = match &controller {
            Some(c) => (
                operator_terms(estimate, &plan, Side::Input),
                estimate
                    .band_jw()
                    .iter()
                    .map(|s| c.response(s.im, ts))
                    .collect(),
            ),
            None => (Vec::new(), Vec::new()),
        };
        let system = BandSystem {
            terms: &terms,
            loop_terms: &loop_terms,
            loop_gain: &loop_gain,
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
            loop_terms,
            loop_gain,
            controller,
            buffers: std::sync::Mutex::new([plan.buffers(), plan.buffers()]),
            plan,
            method,
            solver,
        })
    }

    /// `A{y_hat}` (closed loop: `A{y_hat} + B{C y_hat}`) on the band for the interleaved
    /// real vector `(Re Y_0, Im Y_0, ...)`, matrix-free: FFTs per term.
    fn apply(&self, v: &[f64]) -> Vec<f64> {
        let bins = &self.estimate.diagnostics.bins;
        let mut out = vec![0.0; 2 * bins.len()];
        let mut guard = self
            .buffers
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner());
        let [signal, product] = &mut *guard;
        let sides: [(&[Term], Option<&[Complex64]>); 2] = [
            (&self.terms, None),
            (&self.loop_terms, Some(&self.loop_gain)),
        ];
        for (terms, gain) in sides {
            if terms.is_empty() {
                continue;
            }
            let values = (0..bins.len()).map(|j| {
                let value = Complex64::new(v[2 * j], v[2 * j + 1]);
                gain.map_or(value, |g| value * g[j])
            });
            self.plan.inverse_on_bins_in_place(bins, values, signal);
            for t in terms {
                for ((slot, a), b) in product.input.iter_mut().zip(&t.g).zip(&signal.input) {
                    *slot = a * b;
                }
                self.plan.forward_in_place(product);
                for (j, k) in bins.iter().enumerate() {
                    let value = t.factor[j] * product.spectrum[*k];
                    out[2 * j] += value.re;
                    out[2 * j + 1] += value.im;
                }
            }
        }
        out
    }

    /// Simulate the open-loop model for the input `u` (same length as the estimation
    /// record). Panics on a closed-loop simulator (use [`Simulator::simulate_loop`]).
    pub fn simulate(&self, u: &[f64], boundary: Boundary<'_>) -> Result<Simulation> {
        assert!(
            self.controller.is_none(),
            "a closed-loop simulator simulates with simulate_loop"
        );
        let n = self.estimate.samples();
        check_record_signal("input", "input and estimation record", u, n)?;
        let input_side = self.estimate.apply_operator(Side::Input, u)?;
        self.solve(input_side, self.transient(u, boundary)?)
    }

    /// Simulate the closed loop on the record `(u, y)`: the loop's external input is
    /// `w = u + C y` (`C r` when `u = C (r - y)`), and `y_hat` solves
    /// `A{y_hat} + B{C y_hat} = B{w} - T` on the band, which `y_hat = y` satisfies exactly
    /// when the model is exact. Panics on an open-loop simulator.
    pub fn simulate_loop(
        &self,
        u: &[f64],
        y: &[f64],
        boundary: Boundary<'_>,
    ) -> Result<Simulation> {
        let controller = self
            .controller
            .as_ref()
            .expect("an open-loop simulator simulates with simulate");
        let n = self.estimate.samples();
        check_record_signal("input", "input and estimation record", u, n)?;
        check_record_signal("output", "output and estimation record", y, n)?;
        // w = u + C y, C applied bin by bin on the whole spectrum (C(0) left out: the
        // record's mean carries no loop dynamics and an integrator is infinite there).
        let ts = self.estimate.sample_time_s();
        let mut spectrum = self.plan.forward(y);
        spectrum[0] = Complex64::new(0.0, 0.0);
        for (k, value) in spectrum.iter_mut().enumerate().skip(1) {
            *value *= controller.response(2.0 * PI * k as f64 / (n as f64 * ts), ts);
        }
        let w: Vec<f64> = u
            .iter()
            .zip(self.plan.inverse(&spectrum))
            .map(|(a, b)| a + b)
            .collect();
        let input_side = self.estimate.apply_operator(Side::Input, &w)?;
        self.solve(input_side, self.transient(u, boundary)?)
    }

    /// `T` on the band: the estimate's, or fitted on the record `(u, y)`.
    fn transient(&self, u: &[f64], boundary: Boundary<'_>) -> Result<Vec<Complex64>> {
        match boundary {
            Boundary::FromEstimate => Ok(self.estimate.boundary_and_smooth()),
            Boundary::FitOn(y) => fit_boundary(self.estimate, u, y),
        }
    }

    /// [`Simulator::solve`] by another method.
    fn again(
        &self,
        method: Method,
        input_side: Vec<Complex64>,
        transient: Vec<Complex64>,
    ) -> Result<Simulation> {
        Simulator::build(self.estimate, method, self.controller.clone())?
            .solve(input_side, transient)
    }

    /// Solve the band system for `rhs = input_side - transient`.
    fn solve(&self, input_side: Vec<Complex64>, transient: Vec<Complex64>) -> Result<Simulation> {
        let bins = self.estimate.diagnostics.bins.clone();
        let f = bins.len();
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
                    bandwidth,
                    tolerance,
                    max_iterations,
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
                let close_enough = report.relative_residual <= ACCEPTED_RESIDUAL;
                if !report.converged && bandwidth < WIDE_BANDWIDTH && WIDE_BANDWIDTH < f {
                    // Couplings further from the diagonal than the band: widen it first.
                    let wider = Method::Iterative {
                        bandwidth: WIDE_BANDWIDTH,
                        tolerance,
                        max_iterations,
                    };
                    return self.again(wider, input_side, transient);
                }
                if report.converged || (f > MAX_DENSE_BINS && close_enough) {
                    iterations = Some(report.iterations);
                    x
                } else if f > MAX_DENSE_BINS {
                    return Err(too_large(f, report.iterations, report.relative_residual));
                } else {
                    // Fall back to the dense solve (correct, slower).
                    return self.again(Method::Dense, input_side, transient);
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
        Ok(Simulation {
            output: self.plan.inverse_on_bins(&bins, spectrum.iter().copied()),
            bins,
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
