//! Hyperparameters: the prior precisions of the unknowns and the evidence search over the
//! prior std (see `solve.rs` for the evidence).

use crate::builder::{Hyper, LtvEstimator};
use crate::error::Result;
use crate::problem::{Problem, Unknown};
use crate::solve::{Normal, golden_min};

/// Relative weight of the smooth term's prior: in column-normalised coordinates its
/// precision is this fraction of one column's data information (scaled by the SE decay).
const SMOOTH_PRIOR_RELATIVE: f64 = 1e-6;

/// What the evidence search returns for one weight set.
pub(crate) struct Tuned {
    /// Relative prior precision scale of each group of varying coefficients.
    pub lambda: Vec<f64>,
    /// Noise precision scale `omega`.
    pub omega: f64,
    /// Log evidence at these values.
    pub log_evidence: f64,
}

impl LtvEstimator {
    /// Relative prior precisions `r_e` for the given per-coefficient `lambda` (auto) or
    /// fixed prior std and `omega`.
    pub(crate) fn relative_precision(
        &self,
        problem: &Problem,
        normal: &Normal,
        lambda: &[f64],
    ) -> Vec<f64> {
        let first_unit = problem
            .unknowns
            .iter()
            .zip(&problem.unit_variance)
            .find(|(u, _)| matches!(u, Unknown::Smooth(0)))
            .map_or(1.0, |(_, v)| *v);
        problem
            .unknowns
            .iter()
            .enumerate()
            .map(|(e, unknown)| match unknown {
                Unknown::Deviation(c, _) => lambda[self.group(*c)] / problem.unit_variance[e],
                Unknown::Smooth(_) => {
                    SMOOTH_PRIOR_RELATIVE * first_unit
                        / (problem.unit_variance[e] * normal.scale[e] * normal.scale[e])
                }
                _ => 0.0,
            })
            .collect()
    }

    /// Index of free coefficient `c` among the varying ones.
    pub(crate) fn group(&self, c: usize) -> usize {
        self.structure.free[..c].iter().filter(|(_, v)| *v).count()
    }

    fn groups(&self) -> usize {
        self.structure.free.iter().filter(|(_, v)| *v).count()
    }

    /// Hyperparameters for one weight set.
    /// `omega_fixed` is the absolute noise precision scale when the prior std is fixed.
    pub(crate) fn tune(
        &self,
        problem: &Problem,
        normal: &Normal,
        omega_fixed: Option<f64>,
        warm_start: Option<&[f64]>,
    ) -> Result<Tuned> {
        let groups = self.groups();
        match (self.prior_std, omega_fixed) {
            (Hyper::Fixed(s), Some(omega)) => {
                let lambda = vec![1.0 / (omega * s * s); groups];
                let r = self.relative_precision(problem, normal, &lambda);
                let sol = normal.solve(&r)?;
                Ok(Tuned {
                    log_evidence: normal.log_evidence(&sol, &r, omega),
                    lambda,
                    omega,
                })
            }
            (Hyper::Fixed(s), None) => {
                // First pass with a fixed prior: estimate omega from the residual of a
                // weak-prior solve, then use the user's prior.
                let weak = vec![1e-6 / (s * s); groups];
                let r = self.relative_precision(problem, normal, &weak);
                let sol = normal.solve(&r)?;
                let omega = normal.profiled_omega(&sol, &r);
                self.tune(problem, normal, Some(omega), None)
            }
            (Hyper::Auto, _) => {
                let log_lambda = self.search_prior(problem, normal, warm_start);
                let lambda: Vec<f64> = log_lambda.iter().map(|v| 10f64.powf(*v)).collect();
                let r = self.relative_precision(problem, normal, &lambda);
                let sol = normal.solve(&r)?;
                let omega = normal.profiled_omega(&sol, &r);
                Ok(Tuned {
                    log_evidence: normal.log_evidence(&sol, &r, omega),
                    lambda,
                    omega,
                })
            }
        }
    }

    /// The evidence search over `log10 lambda` of each group of varying coefficients: a
    /// scan around the centre (cold: 24 decades in steps of one; warm: 2 decades in steps
    /// of a half), then 16 golden-section steps, swept over the groups (3 sweeps when
    /// there are several).
    fn search_prior(
        &self,
        problem: &Problem,
        normal: &Normal,
        warm_start: Option<&[f64]>,
    ) -> Vec<f64> {
        let groups = self.groups();
        // Centre of the search: prior information equal to one column's data
        // information for the first basis function of each group.
        let cold: Vec<f64> = (0..groups)
            .map(|g| {
                let e = problem
                    .unknowns
                    .iter()
                    .position(|u| matches!(u, Unknown::Deviation(c, 0) if self.group(*c) == g))
                    .expect("each group has a first function");
                (problem.unit_variance[e] / (normal.scale[e] * normal.scale[e])).log10()
            })
            .collect();
        // A cold start scans 24 decades in steps of one; a warm start (the previous
        // IWLS pass) 2 decades in steps of a half. Then 16 golden-section steps (to 2e-3 decades).
        let (mut log_lambda, half_width, step) = match warm_start {
            Some(previous) => (
                previous.iter().map(|l| l.log10()).collect::<Vec<_>>(),
                2,
                0.5,
            ),
            None => (cold, 12, 1.0),
        };
        let objective = |ll: &[f64]| -> f64 {
            let lambda: Vec<f64> = ll.iter().map(|v| 10f64.powf(*v)).collect();
            let r = self.relative_precision(problem, normal, &lambda);
            match normal.solve(&r) {
                Ok(sol) => {
                    let omega = normal.profiled_omega(&sol, &r);
                    -normal.log_evidence(&sol, &r, omega)
                }
                Err(_) => f64::INFINITY,
            }
        };
        let sweeps = if groups > 1 { 3 } else { 1 };
        for _ in 0..sweeps {
            for g in 0..groups {
                let centre = log_lambda[g];
                let mut best = (centre, f64::INFINITY);
                for offset in -half_width..=half_width {
                    let mut trial = log_lambda.clone();
                    trial[g] = centre + step * offset as f64;
                    let v = objective(&trial);
                    if v < best.1 {
                        best = (trial[g], v);
                    }
                }
                let (arg, _) = golden_min(
                    |x| {
                        let mut trial = log_lambda.clone();
                        trial[g] = x;
                        objective(&trial)
                    },
                    best.0 - step,
                    best.0 + step,
                    16,
                );
                log_lambda[g] = arg;
            }
        }
        log_lambda
    }
}
