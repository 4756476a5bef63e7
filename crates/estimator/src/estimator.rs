//! The estimator: the regressors and the fit loop (first solve, then IWLS, then the
//! errors-in-variables passes).

use faer::Mat;
use num_complex::Complex64;
use rayon::prelude::*;

pub use crate::builder::{Hyper, Intersample, LtvEstimatorBuilder, Method};
pub use crate::spectra::binomial;

use crate::basis::{CoefficientBasis, HilbertSe};
use crate::error::{EstimatorError, Result, check_finite, check_sample_time};
use crate::estimate::{Diagnostics, LtvEstimate};
use crate::gtls::{Feedback, Gtls};
use crate::model::{Coefficient, ModelStructure, Side};
use crate::solve::{Normal, Solution};
use crate::spectra::Spectra;
use crate::tuning::Tuned;

/// Times at which the IWLS convergence test compares the coefficient trajectories.
const TRAJECTORY_POINTS: usize = 200;

/// What one unknown of the linear problem is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Unknown {
    /// The constant part `alpha` of free coefficient `c` (index into `free`).
    Constant(usize),
    /// Weight `theta_j` of free coefficient `c`'s deviation.
    Deviation(usize, usize),
    /// Transient term `tau_r` of `(j w / w_top)^r`.
    Transient(usize),
    /// Weight `zeta_j` of the smooth term.
    Smooth(usize),
}

/// A validated estimator; [`LtvEstimator::fit`] runs it on a record.
#[derive(Debug, Clone)]
pub struct LtvEstimator {
    pub(crate) structure: ModelStructure,
    pub(crate) band_hz: [f64; 2],
    pub(crate) length_scale: Hyper,
    pub(crate) prior_std: Hyper,
    pub(crate) iwls_iterations: usize,
    pub(crate) tolerance: f64,
    pub(crate) smooth_term: bool,
    pub(crate) transient_terms: usize,
    pub(crate) intersample: Intersample,
    pub(crate) padding_factor: f64,
    pub(crate) cutoff: f64,
    pub(crate) basis_count: Option<usize>,
    pub(crate) noise_window_bins: usize,
    pub(crate) method: Method,
    pub(crate) feedback: Feedback,
    pub(crate) sandwich: bool,
}

/// The columns of the linear problem for one basis.
pub(crate) struct Problem {
    pub unknowns: Vec<Unknown>,
    pub columns: Vec<Vec<Complex64>>,
    pub rhs: Vec<Complex64>,
    /// Unit-std prior variance `S(w_j)` of each regularised unknown (0 = flat prior).
    pub unit_variance: Vec<f64>,
}

impl LtvEstimator {
    /// A builder with the defaults (`na = 2`, `nb = 0`, `b0` fixed, all constant).
    pub fn builder() -> LtvEstimatorBuilder {
        LtvEstimatorBuilder::default()
    }

    /// The solution method.
    pub fn method(&self) -> Method {
        self.method
    }

    /// True when the prior std is tuned (not fixed by the user).
    pub(crate) fn prior_is_tuned(&self) -> bool {
        self.prior_std == Hyper::Auto
    }

    fn validate(&self, u: &[f64], y: &[f64], ts: f64) -> Result<()> {
        if u.len() != y.len() {
            return Err(EstimatorError::LengthMismatch {
                u: u.len(),
                y: y.len(),
            });
        }
        for (signal, x) in [("u", u), ("y", y)] {
            check_finite(signal, x)?;
        }
        check_sample_time(ts)?;
        let needed = 16.max(4 * (self.structure.na.max(self.structure.nb) + 2));
        if u.len() < needed {
            return Err(EstimatorError::TooFewSamples {
                samples: u.len(),
                needed,
            });
        }
        Ok(())
    }

    pub(crate) fn basis_for(&self, record_s: f64, length_scale_s: f64) -> HilbertSe {
        let basis = HilbertSe::new(record_s, length_scale_s, self.padding_factor, self.cutoff);
        match self.basis_count {
            Some(count) => basis.with_count(count),
            None => basis,
        }
    }

    /// The number of unknowns (columns) of the problem for `basis`, known before any
    /// column is built.
    pub(crate) fn unknown_count(&self, basis: &HilbertSe) -> usize {
        let free = self.structure.free.len();
        let varying = self.structure.free.iter().filter(|(_, v)| *v).count();
        let smooth = if self.smooth_term { basis.len() } else { 0 };
        free + varying * basis.len() + self.transient_terms + smooth
    }

    /// Build the columns for `basis`.
    pub(crate) fn problem(
        &self,
        spectra: &Spectra,
        u: &[f64],
        y: &[f64],
        basis: &HilbertSe,
    ) -> Problem {
        let signal = |side: Side| if side == Side::Output { y } else { u };
        let mut unknowns = Vec::new();
        let mut columns = Vec::new();
        let mut unit_variance = Vec::new();
        let (y_dft, u_dft) = rayon::join(
            || spectra.band_dft(y, Side::Output),
            || spectra.band_dft(u, Side::Input),
        );
        let plain = |c: Coefficient| -> Vec<Complex64> {
            let x = if c.side == Side::Output {
                &y_dft
            } else {
                &u_dft
            };
            x.iter()
                .zip(&spectra.jw)
                .map(|(v, s)| v * s.powu(c.order as u32) * c.sign())
                .collect()
        };
        for (index, (c, varying)) in self.structure.free.iter().enumerate() {
            unknowns.push(Unknown::Constant(index));
            columns.push(plain(*c));
            unit_variance.push(0.0);
            if *varying {
                let deviation: Vec<Vec<Complex64>> = (0..basis.len())
                    .into_par_iter()
                    .map(|j| {
                        let g = |i: usize| basis.sample(j, i, spectra.n, spectra.ts);
                        spectra
                            .product_dft(&g, signal(c.side), c.order, c.side)
                            .into_iter()
                            .map(|v| v * c.sign())
                            .collect()
                    })
                    .collect();
                for (j, col) in deviation.into_iter().enumerate() {
                    unknowns.push(Unknown::Deviation(index, j));
                    columns.push(col);
                    unit_variance.push(basis.prior_variance(j, 1.0));
                }
            }
        }
        let w_top = spectra.jw.last().map_or(1.0, |s| s.im);
        for r in 0..self.transient_terms {
            unknowns.push(Unknown::Transient(r));
            columns.push(
                spectra
                    .jw
                    .iter()
                    .map(|s| (s / w_top).powu(r as u32))
                    .collect(),
            );
            unit_variance.push(0.0);
        }
        if self.smooth_term {
            let smooth: Vec<Vec<Complex64>> = (0..basis.len())
                .into_par_iter()
                .map(|j| {
                    basis
                        .sampled_dft(j, &spectra.bins, spectra.n, spectra.ts)
                        .into_iter()
                        .map(|v| -v)
                        .collect()
                })
                .collect();
            for (j, col) in smooth.into_iter().enumerate() {
                unknowns.push(Unknown::Smooth(j));
                columns.push(col);
                unit_variance.push(basis.prior_variance(j, 1.0));
            }
        }
        let fixed = self.structure.fixed;
        let rhs = plain(fixed).into_iter().map(|v| -v).collect();
        Problem {
            unknowns,
            columns,
            rhs,
            unit_variance,
        }
    }

    /// Estimate the model from `u`, `y` sampled at `ts` seconds.
    pub fn fit(&self, u: &[f64], y: &[f64], ts: f64) -> Result<LtvEstimate> {
        self.validate(u, y, ts)?;
        let n = u.len();
        let record_s = n as f64 * ts;
        let spectra = Spectra::new(n, ts, self.band_hz, self.intersample)?;
        let bins = spectra.bins.len();
        let candidates: Vec<f64> = match (
            self.length_scale,
            self.structure.has_varying() || self.smooth_term,
        ) {
            (Hyper::Fixed(l), _) => vec![l],
            (Hyper::Auto, true) => [2.0, 3.0, 5.0, 8.0, 12.0]
                .iter()
                .map(|d| record_s / d)
                .collect(),
            (Hyper::Auto, false) => vec![record_s / 5.0],
        };
        let mut best: Option<(f64, HilbertSe, Problem)> = None;
        let ones = vec![1.0; bins];
        for l in candidates.iter().copied() {
            let basis = self.basis_for(record_s, l);
            // Checked before the columns are built: a tiny length scale means a huge basis
            // (5e4 FFTs and > 1 GB for 0.01 s on the pendulum).
            let p = self.unknown_count(&basis);
            let uses_basis = self.structure.has_varying() || self.smooth_term;
            if 2 * bins < p && !uses_basis {
                return Err(EstimatorError::TooFewEquations {
                    bins,
                    equations: 2 * bins,
                    unknowns: p,
                });
            }
            if 2 * bins < p {
                return Err(EstimatorError::BasisTooLarge {
                    length_scale_s: l,
                    basis_count: basis.len(),
                    equations: 2 * bins,
                    unknowns: p,
                });
            }
            let problem = self.problem(&spectra, u, y, &basis);
            debug_assert_eq!(problem.columns.len(), p);
            let evidence = if candidates.len() > 1 {
                let normal = Normal::new(&problem.columns, &problem.rhs, &ones)?;
                self.tune(&problem, &normal, None, None)?.log_evidence
            } else {
                0.0
            };
            if best.as_ref().is_none_or(|b| evidence > b.0) {
                best = Some((evidence, basis, problem));
            }
        }
        let (_, basis, problem) = best.expect("at least one length scale");
        self.iterate(spectra, basis, problem)
    }

    /// The least-squares stage, then the method's refinement; assemble the estimate.
    fn iterate(&self, spectra: Spectra, basis: HilbertSe, problem: Problem) -> Result<LtvEstimate> {
        let ls = self.least_squares(&problem, &basis, spectra.n as f64 * spectra.ts)?;
        let condition = ls.normal.condition(&ls.r);
        if condition.is_nan() || condition >= 1e14 {
            return Err(EstimatorError::Singular {
                condition,
                hint: "collinear regressors: too few excited bins, an unidentifiable coefficient, or too many transient terms",
            });
        }
        let omega = ls.tuned.omega;
        let mut diagnostics = Diagnostics {
            method: self.method,
            iwls_iterations: ls.iterations,
            converged: ls.converged,
            last_relative_change: ls.last_change,
            cost: 0.0,
            noise_variance: ls.w0.iter().map(|w| 2.0 / (omega * w)).collect(),
            condition_number: condition,
            log_evidence: ls.tuned.log_evidence,
            length_scale_s: basis.length_scale_s,
            prior_std: ls
                .tuned
                .lambda
                .iter()
                .map(|l| 1.0 / (omega * l).sqrt())
                .collect(),
            basis_count: basis.count,
            padding_s: basis.padding_s,
            bins: spectra.bins.clone(),
            unknowns: problem.columns.len(),
            sensor_noise_variance: None,
            gtls_passes: 0,
            gtls_converged: false,
            gtls_last_change: f64::NAN,
        };
        let (x, covariance) = self.refine(ls, &spectra, &problem, &basis, &mut diagnostics)?;
        let residual = residuals(&problem, &x);
        diagnostics.cost = residual
            .iter()
            .zip(&diagnostics.noise_variance)
            .map(|(e, s2)| 2.0 * e.norm_sqr() / s2)
            .sum();
        Ok(LtvEstimate::new(
            self.clone(),
            spectra,
            basis,
            problem.unknowns,
            x,
            covariance,
            residual,
            diagnostics,
        ))
    }

    /// First solve with one noise level, then IWLS reweighting.
    fn least_squares(
        &self,
        problem: &Problem,
        basis: &HilbertSe,
        record_s: f64,
    ) -> Result<LeastSquares> {
        let bins = problem.rhs.len();
        let mut w0 = vec![1.0; bins];
        let mut normal = Normal::new(&problem.columns, &problem.rhs, &w0)?;
        let mut tuned = self.tune(problem, &normal, None, None)?;
        let mut r = self.relative_precision(problem, &normal, &tuned.lambda);
        let mut solution: Solution = normal.solve(&r)?;
        let mut iterations = 0;
        let mut converged = self.iwls_iterations == 0;
        let mut last_change = f64::NAN;
        let times: Vec<f64> = (0..TRAJECTORY_POINTS)
            .map(|i| record_s * i as f64 / (TRAJECTORY_POINTS - 1) as f64)
            .collect();
        let mut trajectories = coefficient_trajectories(self, problem, basis, &solution.x, &times);
        for _ in 0..self.iwls_iterations {
            let residual = residuals(problem, &solution.x);
            // sigma_k^2 = E|E_k|^2 by a local mean; weights w_k = 2 / sigma_k^2.
            let sigma2 = local_mean(
                &residual.iter().map(|e| e.norm_sqr()).collect::<Vec<_>>(),
                self.noise_window_bins,
            );
            if sigma2.iter().any(|v| !(*v > 0.0 && v.is_finite())) {
                break; // an exact fit: nothing to reweight
            }
            let mean_precision = sigma2.iter().map(|v| 1.0 / v).sum::<f64>() / bins as f64;
            w0 = sigma2.iter().map(|v| 1.0 / (v * mean_precision)).collect();
            normal = Normal::new(&problem.columns, &problem.rhs, &w0)?;
            let fixed_omega = match self.prior_std {
                Hyper::Fixed(_) => Some(2.0 * mean_precision),
                Hyper::Auto => None,
            };
            tuned = self.tune(problem, &normal, fixed_omega, Some(&tuned.lambda))?;
            r = self.relative_precision(problem, &normal, &tuned.lambda);
            let next = normal.solve(&r)?;
            iterations += 1;
            let next_trajectories = coefficient_trajectories(self, problem, basis, &next.x, &times);
            let change = largest_change(&trajectories, &next_trajectories);
            trajectories = next_trajectories;
            solution = next;
            last_change = change;
            if change < self.tolerance {
                converged = true;
                break;
            }
        }
        Ok(LeastSquares {
            w0,
            normal,
            tuned,
            r,
            solution,
            iterations,
            converged,
            last_change,
        })
    }

    /// The final estimate and covariance of the method from the least-squares stage.
    fn refine(
        &self,
        ls: LeastSquares,
        spectra: &Spectra,
        problem: &Problem,
        basis: &HilbertSe,
        diagnostics: &mut Diagnostics,
    ) -> Result<(Vec<f64>, Mat<f64>)> {
        let omega = ls.tuned.omega;
        // An exact fit (zero residual) has infinite weights: no noise to correct.
        let exact_fit = ls.w0.iter().any(|w| !(omega * w).is_finite());
        if self.method == Method::Ls || exact_fit {
            if self.method == Method::Gtls {
                diagnostics.sensor_noise_variance = Some(0.0);
                diagnostics.gtls_converged = true;
            }
            let covariance = ls.normal.covariance(&ls.solution, omega);
            return Ok((ls.solution.x, covariance));
        }
        // Absolute weights and prior precisions (omega = 1): w_k = 2 / sigma_k^2.
        let weights: Vec<f64> = ls.w0.iter().map(|w| omega * w).collect();
        let lambda_abs: Vec<f64> = ls.tuned.lambda.iter().map(|l| omega * l).collect();
        let gtls = Gtls::new(self, spectra, problem, basis);
        let refined = gtls.refine(&ls.solution.x, &weights, &lambda_abs, self.sandwich)?;
        diagnostics.prior_std = refined.prior_std;
        diagnostics.noise_variance = refined.noise_variance;
        diagnostics.condition_number = refined.condition;
        diagnostics.sensor_noise_variance = Some(refined.sensor_variance);
        diagnostics.gtls_passes = refined.passes;
        diagnostics.gtls_converged = refined.converged;
        diagnostics.gtls_last_change = refined.last_change;
        Ok((refined.x, refined.covariance))
    }
}

/// The state the least-squares stage ends in.
struct LeastSquares {
    /// Relative weights (mean precision 1).
    w0: Vec<f64>,
    normal: Normal,
    tuned: Tuned,
    /// Relative prior precisions.
    r: Vec<f64>,
    solution: Solution,
    iterations: usize,
    converged: bool,
    last_change: f64,
}

/// `E_k(x) = sum_c x_c A_c(k) - b(k)`.
pub(crate) fn residuals(problem: &Problem, x: &[f64]) -> Vec<Complex64> {
    (0..problem.rhs.len())
        .map(|k| {
            problem
                .columns
                .iter()
                .zip(x)
                .map(|(col, v)| col[k] * v)
                .sum::<Complex64>()
                - problem.rhs[k]
        })
        .collect()
}

pub(crate) fn local_mean(values: &[f64], window: usize) -> Vec<f64> {
    let n = values.len();
    let half = window / 2;
    let mut prefix = vec![0.0; n + 1];
    for i in 0..n {
        prefix[i + 1] = prefix[i] + values[i];
    }
    (0..n)
        .map(|i| {
            let lo = i.saturating_sub(half);
            let hi = (i + half + 1).min(n);
            (prefix[hi] - prefix[lo]) / (hi - lo) as f64
        })
        .collect()
}

/// Every free coefficient's trajectory `a(t) = constant + sum_j x_j phi_j(t)` at `times`
/// (seconds from the record's start).
pub(crate) fn coefficient_trajectories(
    estimator: &LtvEstimator,
    problem: &Problem,
    basis: &HilbertSe,
    x: &[f64],
    times: &[f64],
) -> Vec<Vec<f64>> {
    let free = estimator.structure.free.len();
    let mut out = vec![vec![0.0; times.len()]; free];
    for (q, t) in times.iter().enumerate() {
        for (unknown, value) in problem.unknowns.iter().zip(x) {
            match *unknown {
                Unknown::Constant(i) => out[i][q] += value,
                Unknown::Deviation(i, j) => out[i][q] += value * basis.eval(j, *t, 0),
                _ => {}
            }
        }
    }
    out
}

/// The largest change of any trajectory relative to its largest magnitude: the
/// convergence measure of the IWLS and GTLS passes (the raw parameter vector is not one:
/// the constant and the first basis function are nearly collinear and trade weight).
pub(crate) fn largest_change(old: &[Vec<f64>], new: &[Vec<f64>]) -> f64 {
    old.iter()
        .zip(new)
        .map(|(old, new)| {
            let size = old.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let moved = old
                .iter()
                .zip(new)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            moved / size.max(f64::MIN_POSITIVE)
        })
        .fold(0.0, f64::max)
}
