//! The posterior queries of an estimate: the sensitivity rows of a coefficient, its std
//! and covariances at given times, and the covariance of linear functionals of its
//! trajectory (the parent module holds the estimate; see `docs/method.md`, section 3).

use super::LtvEstimate;
use crate::error::{EstimatorError, Result};
use crate::model::Coefficient;
use crate::problem::Unknown;

impl LtvEstimate {
    /// Sensitivity row `v` with `coefficient(t) = v . x`.
    pub(super) fn row(&self, c: Coefficient, t: f64) -> Option<Vec<f64>> {
        let index = self.free_index(c)?;
        Some(
            self.unknowns
                .iter()
                .map(|u| match *u {
                    Unknown::Constant(i) if i == index => 1.0,
                    Unknown::Deviation(i, j) if i == index => self.basis.eval(j, t, 0),
                    _ => 0.0,
                })
                .collect(),
        )
    }

    /// `vi' Cov vj` with the posterior covariance of the unknowns.
    pub(super) fn bilinear(&self, vi: &[f64], vj: &[f64]) -> f64 {
        vi.iter()
            .enumerate()
            .filter(|(_, a)| **a != 0.0)
            .map(|(i, a)| {
                vj.iter()
                    .enumerate()
                    .map(|(j, b)| a * self.covariance[(i, j)] * b)
                    .sum::<f64>()
            })
            .sum()
    }

    /// The posterior standard deviation of the coefficient at `t` (0 for the fixed one).
    pub fn coefficient_std(&self, coefficient: impl Into<Coefficient>, t: f64) -> Result<f64> {
        let c = self.within(coefficient)?;
        Ok(match self.row(c, t) {
            None => 0.0,
            Some(v) => self.bilinear(&v, &v).max(0.0).sqrt(),
        })
    }

    /// The posterior covariance of `k` linear functionals of one coefficient's trajectory,
    /// `q_r = sum_i projection[r][i] * coefficient(times[i])` (for example the weights of a
    /// least-squares fit of the trajectory, an LPV fit's basis weights): `M Cov M'` with
    /// `M = projection V`, `V` the sensitivity rows at `times`, so the correlation of the
    /// posterior in time is kept (not independent points). All zero for the fixed
    /// coefficient. Errors: a coefficient the model lacks, a projection row of another length than
    /// `times`.
    pub fn projected_covariance(
        &self,
        coefficient: impl Into<Coefficient>,
        times: &[f64],
        projection: &[Vec<f64>],
    ) -> Result<Vec<Vec<f64>>> {
        let c = self.within(coefficient)?;
        let k = projection.len();
        if let Some(bad) = projection.iter().find(|r| r.len() != times.len()) {
            return Err(EstimatorError::LengthsDiffer {
                what: "projection row and times",
                left: bad.len(),
                right: times.len(),
            });
        }
        let p = self.unknowns.len();
        let mut m = vec![vec![0.0; p]; k];
        for (i, t) in times.iter().enumerate() {
            let Some(v) = self.row(c, *t) else {
                return Ok(vec![vec![0.0; k]; k]);
            };
            for (row, weights) in m.iter_mut().zip(projection) {
                let w = weights[i];
                if w != 0.0 {
                    row.iter_mut().zip(&v).for_each(|(a, b)| *a += w * b);
                }
            }
        }
        Ok((0..k)
            .map(|r| (0..k).map(|s| self.bilinear(&m[r], &m[s])).collect())
            .collect())
    }

    /// Posterior covariance at time `t` of all coefficients, in the order of
    /// [`LtvEstimate::coefficients`] (rows and columns of the fixed coefficient are zero).
    pub fn coefficient_covariance(&self, t: f64) -> Vec<Vec<f64>> {
        let (na, nb) = self.orders();
        let coefficients: Vec<Coefficient> = (0..=na)
            .map(Coefficient::a)
            .chain((0..=nb).map(Coefficient::b))
            .collect();
        let rows: Vec<Option<Vec<f64>>> = coefficients.iter().map(|c| self.row(*c, t)).collect();
        rows.iter()
            .map(|ri| {
                rows.iter()
                    .map(|rj| match (ri, rj) {
                        (Some(vi), Some(vj)) => self.bilinear(vi, vj),
                        _ => 0.0,
                    })
                    .collect()
            })
            .collect()
    }
}
