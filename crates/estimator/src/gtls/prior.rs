//! The prior under noise: MacKay's update of each group's prior precision with the
//! corrected posterior, iterated inside a pass (see the parent module's docs).

use faer::Mat;

use super::{Gtls, Solved, Weighting};
use crate::error::{EstimatorError, Result};
use crate::problem::largest_log_ratio;
use crate::solve::spd_inverse;

/// Largest number of prior-std updates inside one pass.
const PRIOR_ITERATIONS: usize = 50;

impl Gtls<'_> {
    /// MacKay's update of each group's prior precision `1 / s^2`:
    /// `s^2 = sum_j theta_j^2 / u_j / gamma`, `gamma = sum_j (1 - Cov_jj / (s^2 u_j))`, with
    /// `u_j` the unit-std prior variance of basis function `j`.
    fn prior_update(&self, x: &[f64], covariance: &Mat<f64>, lambda_abs: &[f64]) -> Vec<f64> {
        let (energy, gamma) =
            self.estimator
                .group_statistics(self.problem, x, lambda_abs, covariance);
        (0..lambda_abs.len())
            .map(|g| {
                if gamma[g] > 0.0 && energy[g] > 0.0 && energy[g].is_finite() {
                    gamma[g] / energy[g]
                } else {
                    lambda_abs[g]
                }
            })
            .collect()
    }

    /// The evidence of the (biased) least-squares fit underrates the variation at low SNR:
    /// re-estimate each group's prior std by MacKay's fixed point with the corrected
    /// posterior (the noise level is known here), solving again after each update, until
    /// no precision moves by more than 1e-3 (in log).
    pub(super) fn tune_prior(
        &self,
        mut solution: (Vec<f64>, Solved),
        weighting: &mut Weighting,
        gram: &Mat<f64>,
    ) -> Result<(Vec<f64>, Solved)> {
        for _ in 0..PRIOR_ITERATIONS {
            let inverse = spd_inverse(&solution.1.h)?;
            let updated = self.prior_update(&solution.0, &inverse, &weighting.lambda_abs);
            let moved = largest_log_ratio(&updated, &weighting.lambda_abs);
            let previous = (weighting.precision.clone(), weighting.lambda_abs.clone());
            weighting.precision =
                self.estimator
                    .relative_precision(self.problem, &weighting.normal, &updated);
            weighting.lambda_abs = updated;
            match self.solve(weighting, gram) {
                Ok(next) => solution = next,
                // At high noise a looser prior can leave the corrected matrix indefinite:
                // keep the last prior that solved.
                Err(EstimatorError::Singular { .. }) => {
                    (weighting.precision, weighting.lambda_abs) = previous;
                    break;
                }
                Err(other) => return Err(other),
            }
            if moved < 1e-3 {
                break;
            }
        }
        Ok(solution)
    }
}
