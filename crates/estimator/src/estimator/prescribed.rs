//! A model of the estimator's structure whose coefficients are **given**, not estimated:
//! the LTV model that an LPV model `a_n = g_n(p)` predicts along another record's
//! scheduling trajectory `p(t)` (`docs/method.md`, "The LPV model").
//!
//! Each varying coefficient's trajectory `a(t_k)`, given at every sample, is written as the
//! estimate's own representation `alpha + sum_j theta_j phi_j(t)` (the reduced-rank SE basis
//! of [`crate::basis`]) by least squares on the samples; the constant coefficients are
//! taken as given. The length scale of the basis is the first of the estimator's fixed one
//! (if any) and `T/2 .. T/32` (shorter than the fixed one) whose representation error is
//! within [`PRESCRIBED_TOLERANCE`] of the largest trajectory value, else the one closest;
//! the error is returned so that the caller can report it. The transient and smooth terms
//! are zero (a simulation of another record fits them with the coefficients frozen) and so
//! is the covariance: the model carries no posterior of its own; the caller propagates the
//! LPV model's. `examples/lpv_predict.rs` (in the workspace root) goes the whole way:
//! fit, LPV fit, prescribed model along a new `p(t)`, simulation and fit.
//!
//! ```
//! use ltvid_estimator::{Coefficient, LtvEstimator};
//! let (n, ts) = (2000, 0.1);
//! let u: Vec<f64> = (0..n).map(|k| (0.9 * k as f64 * ts).sin()).collect();
//! let y: Vec<f64> = (0..n).map(|k| (1.3 * k as f64 * ts).cos()).collect();
//! // a0 = g(p(t)) along a new scheduling trajectory p(t).
//! let p = |t: f64| 1.0 + 0.8 * (2.0 * std::f64::consts::PI * t / 150.0).sin();
//! let a0: Vec<f64> = (0..n).map(|k| 50.0 + 30.0 * p(k as f64 * ts).cos()).collect();
//! let estimator = LtvEstimator::builder()
//!     .orders(2, 0)
//!     .varying([Coefficient::a(0)])
//!     .band_hz(0.05, 2.0)
//!     .build()?;
//! let values = [
//!     (Coefficient::a(0), a0.as_slice()),
//!     (Coefficient::a(1), &[1.0]),
//!     (Coefficient::a(2), &[10.0]),
//! ];
//! let model = estimator.prescribed((&u, &y, ts), &values)?;
//! assert!(model.representation_error < 1e-4);
//! assert!((model.estimate.coefficient(Coefficient::a(0), 100.0)? - a0[1000]).abs() < 0.05);
//! # Ok::<(), ltvid_estimator::EstimatorError>(())
//! ```

use faer::Mat;
use faer::linalg::solvers::SolveLstsq;

use crate::error::{EstimatorError, Result};
use crate::estimate::{Diagnostics, LtvEstimate};
use crate::model::Coefficient;
use crate::problem::{Unknown, residuals};
use crate::settings::{Hyper, Settings};
use crate::spectra::Spectra;

/// The representation error (RMS over the samples relative to the largest `|a(t)|`) that
/// a basis must reach for the prescribed trajectories.
pub const PRESCRIBED_TOLERANCE: f64 = 1e-5;

/// Divisors of the record length tried for the basis's length scale when the estimator's
/// length scale is automatic (largest first).
const LENGTH_SCALE_DIVISORS: [f64; 8] = [2.0, 3.0, 5.0, 8.0, 12.0, 16.0, 24.0, 32.0];

/// A model with given coefficients on a record ([`LtvEstimator::prescribed`](crate::LtvEstimator::prescribed)).
#[derive(Debug)]
pub struct PrescribedModel {
    /// The model, usable wherever an estimate is (simulation, frozen responses, poles).
    pub estimate: LtvEstimate,
    /// The largest representation error of the varying trajectories (RMS relative to the
    /// trajectory's largest magnitude); 0 without varying coefficients.
    pub representation_error: f64,
}

impl Settings {
    /// See [`LtvEstimator::prescribed`].
    pub(crate) fn prescribed(
        &self,
        (u, y, ts): (&[f64], &[f64], f64),
        values: &[(Coefficient, &[f64])],
    ) -> Result<PrescribedModel> {
        self.validate(u, y, ts)?;
        let n = u.len();
        let (na, nb) = (self.structure.na, self.structure.nb);
        let mut given: Vec<Option<&[f64]>> = vec![None; self.structure.free.len()];
        for (coefficient, value) in values {
            let c = coefficient.within(na, nb)?;
            let Some(i) = self.structure.free.iter().position(|(f, _)| *f == c) else {
                return Err(EstimatorError::FixedGiven(c.to_string()));
            };
            if given[i].is_some() {
                return Err(EstimatorError::DuplicateVarying(c.to_string()));
            }
            let expected = if self.structure.free[i].1 { n } else { 1 };
            if value.len() != expected {
                return Err(EstimatorError::LengthsDiffer {
                    what: "a prescribed coefficient and the record (1 value when constant)",
                    left: value.len(),
                    right: expected,
                });
            }
            crate::error::check_finite("a prescribed coefficient", value)?;
            given[i] = Some(value);
        }
        if let Some(i) = given.iter().position(Option::is_none) {
            return Err(EstimatorError::MissingValue(
                self.structure.free[i].0.to_string(),
            ));
        }
        let given: Vec<&[f64]> = given.into_iter().flatten().collect();
        let varying: Vec<usize> = (0..given.len())
            .filter(|i| self.structure.free[*i].1)
            .collect();
        let trajectories: Vec<&[f64]> = varying.iter().map(|i| given[*i]).collect();
        let (basis, weights, representation_error) =
            self.representation(&trajectories, n as f64 * ts, ts);
        let spectra = Spectra::new(n, ts, self.band_hz, self.intersample)?;
        let problem = self.problem(&spectra, u, y, &basis);
        let x: Vec<f64> = problem
            .unknowns
            .iter()
            .map(|unknown| match *unknown {
                Unknown::Constant(i) => match varying.iter().position(|v| *v == i) {
                    Some(k) => weights[k][0],
                    None => given[i][0],
                },
                Unknown::Deviation(i, j) => {
                    let k = varying.iter().position(|v| *v == i).expect("varying");
                    weights[k][j + 1]
                }
                Unknown::Transient(_) | Unknown::Smooth(_) | Unknown::Tone(..) => 0.0,
            })
            .collect();
        let residual = residuals(&problem, &x);
        let p = x.len();
        let diagnostics = self.prescribed_diagnostics(&spectra, &basis, p);
        Ok(PrescribedModel {
            estimate: LtvEstimate::new(
                self.clone(),
                spectra,
                basis,
                problem.unknowns,
                x,
                Mat::zeros(p, p),
                residual,
                diagnostics,
            ),
            representation_error,
        })
    }
}

impl Settings {
    /// The basis of the first length scale (the fixed one, then `T/2 .. T/32` below it)
    /// that represents every trajectory within [`PRESCRIBED_TOLERANCE`], else the closest:
    /// `(basis, [alpha, theta..] per trajectory, worst error)`.
    fn representation(
        &self,
        trajectories: &[&[f64]],
        record_s: f64,
        ts: f64,
    ) -> (crate::basis::HilbertSe, Vec<Vec<f64>>, f64) {
        let candidates: Vec<f64> = match self.length_scale {
            Hyper::Fixed(l) => std::iter::once(l)
                .chain(
                    LENGTH_SCALE_DIVISORS
                        .iter()
                        .map(|d| record_s / d)
                        .filter(|c| *c < l),
                )
                .collect(),
            Hyper::Auto => LENGTH_SCALE_DIVISORS.iter().map(|d| record_s / d).collect(),
        };
        let mut chosen: Option<(crate::basis::HilbertSe, Vec<Vec<f64>>, f64)> = None;
        for l in candidates {
            let basis = self.basis_for(record_s, l);
            let (weights, worst) = represent(trajectories, &basis, ts);
            if chosen.as_ref().is_none_or(|c| worst < c.2) {
                chosen = Some((basis, weights, worst));
            }
            if worst <= PRESCRIBED_TOLERANCE {
                break;
            }
        }
        chosen.expect("at least one length scale")
    }

    /// A prescribed model's diagnostics: no fit, so no cost, evidence or noise.
    fn prescribed_diagnostics(
        &self,
        spectra: &Spectra,
        basis: &crate::basis::HilbertSe,
        p: usize,
    ) -> Diagnostics {
        Diagnostics {
            method: self.method,
            weighting: self.weighting,
            iwls_iterations: 0,
            converged: true,
            last_relative_change: 0.0,
            cost: f64::NAN,
            noise_variance: vec![f64::NAN; spectra.bins.len()],
            condition_number: f64::NAN,
            log_evidence: f64::NAN,
            length_scale_s: basis.length_scale_s,
            prior_std: Vec::new(),
            basis_count: basis.count,
            padding_s: basis.padding_s,
            bins: spectra.bins.clone(),
            unknowns: p,
            sensor_noise_variance: None,
            out_of_band_noise_variance: None,
            out_of_band_floor_spread: None,
            gtls_skipped: true,
            gtls_passes: 0,
            gtls_converged: false,
            gtls_last_change: f64::NAN,
        }
    }
}

/// The most samples the representation is fitted on: the trajectories are slow (the
/// basis's highest frequency `cutoff / l` is far below the sampling rate), so every
/// `ceil(N / FIT_POINTS)`-th sample determines the weights as well as all of them.
const FIT_POINTS: usize = 4096;

/// `[alpha, theta_1..theta_J]` of each of `targets` by least squares on evenly spaced
/// samples (at most [`FIT_POINTS`]; one QR of the design for all of them), and the
/// largest RMS misfit there relative to its target's `max |target|`.
fn represent(targets: &[&[f64]], basis: &crate::basis::HilbertSe, ts: f64) -> (Vec<Vec<f64>>, f64) {
    let Some(n) = targets.first().map(|t| t.len()) else {
        return (Vec::new(), 0.0);
    };
    let step = n.div_ceil(FIT_POINTS).max(1);
    let rows: Vec<usize> = (0..n).step_by(step).collect();
    let design = Mat::from_fn(rows.len(), basis.len() + 1, |r, c| {
        if c == 0 {
            1.0
        } else {
            basis.eval(c - 1, rows[r] as f64 * ts, 0)
        }
    });
    let rhs = Mat::from_fn(rows.len(), targets.len(), |r, k| targets[k][rows[r]]);
    let solution = design.qr().solve_lstsq(&rhs);
    let fitted = &design * &solution;
    let mut worst = 0.0_f64;
    let mut weights = Vec::with_capacity(targets.len());
    for (k, target) in targets.iter().enumerate() {
        weights.push((0..=basis.len()).map(|c| solution[(c, k)]).collect());
        let scale = target
            .iter()
            .fold(0.0_f64, |m, v| m.max(v.abs()))
            .max(1e-300);
        let rms = ((0..rows.len())
            .map(|r| (fitted[(r, k)] - rhs[(r, k)]).powi(2))
            .sum::<f64>()
            / rows.len() as f64)
            .sqrt();
        worst = worst.max(rms / scale);
    }
    (weights, worst)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::LtvEstimator;
    use std::f64::consts::PI;

    /// `a2 y'' + a1 y' + a0(t) y = u` on [0.1, 2] Hz.
    fn second_order_with_a0_varying() -> LtvEstimator {
        LtvEstimator::builder()
            .orders(2, 0)
            .varying([Coefficient::a(0)])
            .band_hz(0.1, 2.0)
            .build()
            .unwrap()
    }

    /// A slow trajectory is represented to the tolerance and read back at the samples.
    #[test]
    fn represents_a_slow_trajectory_and_reads_it_back() {
        let (n, ts) = (4000, 0.1);
        let t: Vec<f64> = (0..n).map(|k| k as f64 * ts).collect();
        let u: Vec<f64> = t.iter().map(|t| (2.0 * PI * 0.7 * t).sin()).collect();
        let y = u.clone();
        let a0: Vec<f64> = t
            .iter()
            .map(|t| 9.81 * (0.3 + 1.2 * (2.0 * PI * t / 300.0).sin()).cos())
            .collect();
        let estimator = second_order_with_a0_varying();
        let model = estimator
            .prescribed(
                (&u, &y, ts),
                &[
                    (Coefficient::a(0), &a0),
                    (Coefficient::a(1), &[0.5]),
                    (Coefficient::a(2), &[2.0]),
                ],
            )
            .unwrap();
        assert!(
            model.representation_error <= PRESCRIBED_TOLERANCE,
            "{}",
            model.representation_error
        );
        let back = model
            .estimate
            .sampled_coefficient(Coefficient::a(0), 0)
            .unwrap();
        let worst = back
            .iter()
            .zip(&a0)
            .map(|(b, a)| (b - a).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-3, "worst {worst}");
        assert_eq!(
            model.estimate.coefficient(Coefficient::a(1), 10.0).unwrap(),
            0.5
        );
        assert_eq!(
            model.estimate.coefficient(Coefficient::a(2), 10.0).unwrap(),
            2.0
        );
        assert_eq!(
            model.estimate.coefficient(Coefficient::b(0), 10.0).unwrap(),
            1.0
        );
    }

    #[test]
    fn names_a_missing_or_misshaped_coefficient() {
        let (n, ts) = (400, 0.1);
        let u: Vec<f64> = (0..n).map(|k| (k as f64 * 0.3).sin()).collect();
        let estimator = second_order_with_a0_varying();
        let missing = estimator
            .prescribed(
                (&u, &u, ts),
                &[(Coefficient::a(0), &u), (Coefficient::a(1), &[0.5])],
            )
            .unwrap_err();
        assert!(missing.to_string().contains("a2"), "{missing}");
        let short = estimator
            .prescribed(
                (&u, &u, ts),
                &[
                    (Coefficient::a(0), &[1.0]),
                    (Coefficient::a(1), &[0.5]),
                    (Coefficient::a(2), &[1.0]),
                ],
            )
            .unwrap_err();
        assert!(short.to_string().contains("lengths differ"), "{short}");
        let fixed = estimator
            .prescribed(
                (&u, &u, ts),
                &[
                    (Coefficient::a(0), &u),
                    (Coefficient::a(1), &[0.5]),
                    (Coefficient::a(2), &[1.0]),
                    (Coefficient::b(0), &[1.0]),
                ],
            )
            .unwrap_err();
        assert!(fixed.to_string().contains("b0"), "{fixed}");
    }
}
