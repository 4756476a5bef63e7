//! The least-squares stage of [`LtvEstimator::fit`]: the first solve under the chosen bin
//! weights, then the reweighting passes (IWLS from the residual, or the output error's
//! weights) until the coefficient trajectories stop moving (`docs/method.md`, "IWLS").

use faer::Mat;

use super::TRAJECTORY_POINTS;
use crate::basis::HilbertSe;
use crate::error::Result;
use crate::gtls::{BinVariance, Gtls};
use crate::problem::{
    Problem, coefficient_trajectories, largest_change, local_mean, output_error_weights, residuals,
};
use crate::settings::Settings;
use crate::settings::{BinWeighting, Hyper};
use crate::solve::{Normal, Solution};
use crate::spectra::Spectra;
use crate::tuning::Tuned;

impl Settings {
    /// IWLS weights from the residual of `x`: `sigma_k^2` by a local mean of `|E_k|^2`,
    /// relative weights `1 / sigma_k^2` normalised to mean precision 1, and the absolute
    /// noise precision scale a fixed prior needs; `None` for an exact fit.
    fn residual_weights(&self, problem: &Problem, x: &[f64]) -> Option<(Vec<f64>, Option<f64>)> {
        let residual = residuals(problem, x);
        let sigma2 = local_mean(
            &residual.iter().map(|e| e.norm_sqr()).collect::<Vec<_>>(),
            self.noise_window_bins,
        );
        if sigma2.iter().any(|v| !(*v > 0.0 && v.is_finite())) {
            return None;
        }
        let mean_precision = sigma2.iter().map(|v| 1.0 / v).sum::<f64>() / sigma2.len() as f64;
        let w0 = sigma2.iter().map(|v| 1.0 / (v * mean_precision)).collect();
        let fixed_omega = match self.prior_std {
            Hyper::Fixed(_) => Some(2.0 * mean_precision),
            Hyper::Auto => None,
        };
        Some((w0, fixed_omega))
    }

    /// First solve, then the reweighting passes (IWLS or the output error).
    pub(super) fn least_squares(
        &self,
        problem: &Problem,
        basis: &HilbertSe,
        spectra: &Spectra,
    ) -> Result<LeastSquares> {
        let record_s = spectra.n as f64 * spectra.ts;
        let times: Vec<f64> = (0..TRAJECTORY_POINTS)
            .map(|i| record_s * i as f64 / (TRAJECTORY_POINTS - 1) as f64)
            .collect();
        let mut w0 = match self.weighting {
            BinWeighting::Residual | BinWeighting::Auto => vec![1.0; problem.rhs.len()],
            BinWeighting::OutputError => {
                output_error_weights(self, problem, basis, spectra, None, &times)
            }
        };
        let mut normal = Normal::new(&problem.columns, &problem.rhs, &w0)?;
        let mut tuned = self.tune(problem, &normal, None, None)?;
        let mut r = self.relative_precision(problem, &normal, &tuned.lambda);
        let mut solution: Solution = normal.solve(&r)?;
        let mut iterations = 0;
        let mut converged = self.iwls_iterations == 0;
        let mut last_change = f64::NAN;
        let mut trajectories = coefficient_trajectories(self, problem, basis, &solution.x, &times);
        for _ in 0..self.iwls_iterations {
            let (weights, fixed_omega) = match self.weighting {
                // (`Auto` is resolved by the builder; taken as residual here.)
                BinWeighting::Residual | BinWeighting::Auto => {
                    match self.residual_weights(problem, &solution.x) {
                        Some(next) => next,
                        // An exact fit: nothing to reweight, so it is a fixed point.
                        None => {
                            converged = true;
                            break;
                        }
                    }
                }
                BinWeighting::OutputError => (
                    output_error_weights(self, problem, basis, spectra, Some(&solution.x), &times),
                    None,
                ),
            };
            w0 = weights;
            normal = Normal::new(&problem.columns, &problem.rhs, &w0)?;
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

    /// Least squares under the output-error weights, which are a chosen cost and not
    /// inverse variances: the sandwich covariance with each bin's variance from the residual
    /// level through the frozen `A`.
    pub(super) fn output_error_ls(
        &self,
        ls: LeastSquares,
        spectra: &Spectra,
        problem: &Problem,
        basis: &HilbertSe,
    ) -> (Vec<f64>, Mat<f64>) {
        let weights = ls.absolute_weights();
        let precision: Vec<f64> = ls.r.iter().map(|r| ls.tuned.omega * r).collect();
        let (x, h_inverse) = ls.estimate();
        let covariance = Gtls::new(self, spectra, problem, basis).sandwich(
            &x,
            &weights,
            BinVariance::Residual,
            &precision,
            &h_inverse,
        );
        (x, covariance)
    }
}

/// The state the least-squares stage ends in.
pub(super) struct LeastSquares {
    /// Relative weights (mean precision 1).
    pub(super) w0: Vec<f64>,
    pub(super) normal: Normal,
    pub(super) tuned: Tuned,
    /// Relative prior precisions.
    pub(super) r: Vec<f64>,
    pub(super) solution: Solution,
    pub(super) iterations: usize,
    pub(super) converged: bool,
    pub(super) last_change: f64,
}

impl LeastSquares {
    /// The absolute weights `omega w0_k` (`2 / sigma_k^2` on each real row).
    pub(super) fn absolute_weights(&self) -> Vec<f64> {
        self.w0.iter().map(|w| self.tuned.omega * w).collect()
    }

    /// The least-squares estimate and its posterior covariance, as the method's result.
    pub(super) fn estimate(self) -> (Vec<f64>, Mat<f64>) {
        let covariance = self.normal.covariance(&self.solution, self.tuned.omega);
        (self.solution.x, covariance)
    }
}
