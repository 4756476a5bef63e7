//! Errors-in-variables refinement: regularised generalised total least squares (GTLS) with
//! the noise Gram of the regressors built from the model's frozen symbols
//! (`docs/method.md`, section "Noisy measurements").
//!
//! Notation: `Phi = [columns, phi_fix]` on the band bins, `x~ = [x; 1]`, `E = Phi x~`,
//! `W = diag(w_k)` (on the real and the imaginary row of each bin),
//! `M = Re(Phi' W Phi) + blkdiag(S^-1, 0)`. Each signal column is
//! `sum_i alpha_i (j w)^{p_i} FFT[chi_i . x]` with `x = y` or `u`; its frozen symbol is
//! `g_c(k, t) = sum_i alpha_i (j w_k)^{p_i} chi_i(t)`. White sensor noise `n` (variance
//! `sigma^2`) on the measured output reaches column `c` as `T_c g_c n` with `T_y = 1`,
//! `T_u = 0` in open loop and `T_y = S = A / (A + B F C)`, `T_u = -F C S` in closed loop
//! (`F` the input's intersample factor, `C` the controller). Then
//! `E[Re(Phi_n' W Phi_n)] = sigma^2 G` with the unit noise Gram
//!
//! ```text
//! G_cd = Re sum_k w_k sum_{samples t} conj(T_c g_c)(k, t) (T_d g_d)(k, t),
//! ```
//!
//! exact in open loop (`E[conj(FFT[chi n]) FFT[chi' n]] = sigma^2 sum_t chi chi'`) and a
//! frozen-symbol approximation in closed loop. The sum over samples is a Gauss-Legendre
//! quadrature over the record (the integrands are smooth), and the sum over bins is done
//! once per node for the moments `sum_k w_k conj(T_s (j w)^p) T_s' (j w)^p'`, so `G` costs
//! `nodes x bins x (na + nb + 2)^2`, not `nodes x bins x P^2`.
//!
//! Each pass: weights `w_k = 2 / v_k` with `v_k` the local mean of `|E_k|^2 / (1 - h_k)`
//! (`h_k` the bin's mean leverage), then `G`, the noise level `lambda = 1 / mu_max` with
//! `mu_max` the largest eigenvalue of `L^-1 G L^-T` (`M = L L'`, Jacobi-scaled), and the
//! solve `(Re(A' W A) + S^-1 - lambda G_AA) x = Re(A' W r) + lambda G_A,fix` (`r = -phi_fix`).
//! The passes stop when no coefficient trajectory `a_n(t)` moves by more than
//! [`TOLERANCE`] of its largest magnitude, and, not converged, at a 2-cycle
//! ([`CYCLE_SHARE`]) or after [`MAX_PASSES`].

use faer::{Mat, Par};
use num_complex::Complex64;

use crate::basis::HilbertSe;
use crate::dense::{Cholesky, product, symmetric_eigenvalues};
use crate::error::{EstimatorError, Result};
use crate::problem::{
    Problem, coefficient_trajectories, largest_change, local_mean, output_error_weights, residuals,
};
pub use crate::settings::Feedback;
use crate::settings::{BinWeighting, Settings};
use crate::solve::{BLOCK_BINS, Normal, scaled_condition, solve_spd, spd_inverse};
use crate::spectra::Spectra;

mod cycle;
#[cfg(test)]
mod fixture;
mod gram;
mod prior;
mod sandwich;
mod symbols;

pub use cycle::CYCLE_SHARE;
pub(crate) use sandwich::BinVariance;

use cycle::is_cycling;

use symbols::{ColumnSymbol, Quadrature, column_symbols, symbol_terms};

/// Largest number of GTLS passes.
pub const MAX_PASSES: usize = 20;
/// The passes stop when no coefficient trajectory moves by more than this fraction of its
/// largest magnitude.
pub const TOLERANCE: f64 = 1e-5;

/// What the refinement returns.
pub(crate) struct Refined {
    pub x: Vec<f64>,
    pub covariance: Mat<f64>,
    /// `v_k = E|E_k|^2` per bin (the weights are `2 / v_k`).
    pub noise_variance: Vec<f64>,
    /// Estimated variance of the sensor noise per sample, `lambda`.
    pub sensor_variance: f64,
    pub passes: usize,
    pub converged: bool,
    pub last_change: f64,
    pub condition: f64,
    /// Prior std of each varying coefficient after the passes.
    pub prior_std: Vec<f64>,
}

/// The GTLS machinery for one problem.
pub(crate) struct Gtls<'a> {
    estimator: &'a Settings,
    spectra: &'a Spectra,
    problem: &'a Problem,
    basis: &'a HilbertSe,
    feedback: &'a Feedback,
    symbols: Vec<ColumnSymbol>,
    /// Nodes of the Gram's quadrature, and per node and column the terms `(pair, coefficient)`.
    nodes: Quadrature,
    terms: Vec<Vec<Vec<(usize, f64)>>>,
    /// `F C` on the band bins (closed loop), else empty.
    loop_gain_factor: Vec<Complex64>,
    /// Number of `(side, power)` pairs: `na + 1 + nb + 1`.
    pairs: usize,
}

/// One GTLS solve: the noise level `lambda` and `H = G0 + S^-1 - lambda G_AA`.
struct Solved {
    lambda: f64,
    h: Mat<f64>,
}

/// The weights of one pass and the normal equations and prior precisions they give.
struct Weighting {
    weights: Vec<f64>,
    normal: Normal,
    /// Absolute prior precision `1 / s^2` of each group of varying coefficients.
    lambda_abs: Vec<f64>,
    precision: Vec<f64>,
}

impl<'a> Gtls<'a> {
    pub(crate) fn new(
        estimator: &'a Settings,
        spectra: &'a Spectra,
        problem: &'a Problem,
        basis: &'a HilbertSe,
    ) -> Self {
        let structure = &estimator.structure;
        let feedback = &estimator.feedback;
        let symbols = column_symbols(structure, problem);
        let panels = (2 * basis.len()).max(24);
        let nodes = Quadrature::new(spectra.n, spectra.ts, panels);
        let terms = nodes
            .times
            .iter()
            .map(|t| {
                symbols
                    .iter()
                    .map(|s| symbol_terms(*s, *t, basis, structure.na))
                    .collect()
            })
            .collect();
        let loop_gain_factor = match feedback {
            Feedback::Open => Vec::new(),
            Feedback::Closed(c) => spectra
                .jw
                .iter()
                .zip(&spectra.input_factor)
                .map(|(s, f)| f * c.response(s.im, spectra.ts))
                .collect(),
        };
        Self {
            estimator,
            spectra,
            problem,
            basis,
            feedback,
            symbols,
            nodes,
            terms,
            loop_gain_factor,
            pairs: structure.na + structure.nb + 2,
        }
    }

    /// Every free coefficient's trajectory at the quadrature nodes.
    fn trajectories(&self, x: &[f64]) -> Vec<Vec<f64>> {
        coefficient_trajectories(
            self.estimator,
            self.problem,
            self.basis,
            x,
            &self.nodes.times,
        )
    }

    /// Mean leverage `h_k = (w_k / 2) Re(a_k^H H^-1 a_k)` of each bin's two real rows.
    fn leverage(&self, weights: &[f64], inverse: &Mat<f64>) -> Vec<f64> {
        // By blocks of bins: the products with H^-1 are as large as the columns.
        let columns = &self.problem.columns;
        let (f, p) = (weights.len(), columns.len());
        let mut out = Vec::with_capacity(f);
        for start in (0..f).step_by(BLOCK_BINS) {
            let rows = (f - start).min(BLOCK_BINS);
            let re = Mat::from_fn(rows, p, |k, c| columns[c][start + k].re);
            let im = Mat::from_fn(rows, p, |k, c| columns[c][start + k].im);
            let (re_h, im_h) = (
                product(re.as_ref(), inverse.as_ref()),
                product(im.as_ref(), inverse.as_ref()),
            );
            out.extend((0..rows).map(|k| {
                let quad: f64 = (0..p)
                    .map(|c| re_h[(k, c)] * re[(k, c)] + im_h[(k, c)] * im[(k, c)])
                    .sum();
                0.5 * weights[start + k] * quad
            }));
        }
        out
    }

    /// One GTLS solve at fixed weights: the estimate, `lambda` and `H`.
    fn solve(&self, weighting: &Weighting, gram: &Mat<f64>) -> Result<(Vec<f64>, Solved)> {
        let (normal, precision) = (&weighting.normal, &weighting.precision);
        let p = normal.scale.len();
        // Augmented M, Jacobi-scaled, with a tiny ridge (noiseless data make it singular).
        let m_aug = |i: usize, j: usize| -> f64 {
            match (i < p, j < p) {
                (true, true) => normal.g0[(i, j)] + if i == j { precision[i] } else { 0.0 },
                (true, false) => -normal.rhs[i],
                (false, true) => -normal.rhs[j],
                (false, false) => normal.b0,
            }
        };
        let d: Vec<f64> = (0..=p).map(|i| 1.0 / m_aug(i, i).sqrt()).collect();
        let ms = Mat::from_fn(p + 1, p + 1, |i, j| {
            d[i] * m_aug(i, j) * d[j] + if i == j { 1e-13 } else { 0.0 }
        });
        let gs = Mat::from_fn(p + 1, p + 1, |i, j| d[i] * gram[(i, j)] * d[j]);
        let llt = Cholesky::new(ms.as_ref()).ok_or(EstimatorError::Singular {
            condition: f64::INFINITY,
            hint: "the augmented normal matrix of the errors-in-variables solve is not positive definite",
        })?;
        let l = llt.l();
        let mut x = gs.clone();
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(l, x.as_mut(), Par::Seq);
        let mut k = x.transpose().to_owned();
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(l, k.as_mut(), Par::Seq);
        let k_sym = Mat::from_fn(p + 1, p + 1, |i, j| 0.5 * (k[(i, j)] + k[(j, i)]));
        let mu_max = symmetric_eigenvalues(k_sym.as_ref())
            .and_then(|ev| ev.last().copied())
            .unwrap_or(0.0);
        let lambda = if mu_max > 0.0 && mu_max.is_finite() {
            1.0 / mu_max
        } else {
            0.0
        };
        let regularised = normal.regularised(precision);
        let h = Mat::from_fn(p, p, |i, j| regularised[(i, j)] - lambda * gram[(i, j)]);
        let rhs: Vec<f64> = (0..p)
            .map(|i| normal.rhs[i] + lambda * gram[(i, p)])
            .collect();
        let x = solve_spd(&h, &rhs)?;
        Ok((x, Solved { lambda, h }))
    }

    /// The weights `2 / v_k` for the next pass at estimate `x`: `v_k` the local mean of
    /// `|E_k|^2 / (1 - h_k)` with the leverage at the current weights. `None` for an exact
    /// fit (nothing to weight or correct).
    fn reweighted(&self, x: &[f64], current: &Weighting) -> Result<Option<Vec<f64>>> {
        let inverse = spd_inverse(&current.normal.regularised(&current.precision))?;
        let leverage = self.leverage(&current.weights, &inverse);
        let raw: Vec<f64> = residuals(self.problem, x)
            .iter()
            .zip(&leverage)
            .map(|(e, h)| e.norm_sqr() / (1.0 - h.clamp(0.0, 0.5)))
            .collect();
        if self.estimator.weighting == BinWeighting::OutputError {
            // The output-error shape `c_k / D_k` of this estimate, scaled by the noise level
            // `s^2 = mean_k shape_k |E_k|^2 / (1 - h_k)`: variance `s^2 / shape_k`.
            let times = &self.nodes.times;
            let shape = output_error_weights(
                self.estimator,
                self.problem,
                self.basis,
                self.spectra,
                Some(x),
                times,
            );
            let level = shape.iter().zip(&raw).map(|(w, e)| w * e).sum::<f64>() / raw.len() as f64;
            if !(level > 0.0 && level.is_finite()) {
                return Ok(None);
            }
            return Ok(Some(shape.iter().map(|w| 2.0 * w / level).collect()));
        }
        let variance = local_mean(&raw, self.estimator.noise_window_bins);
        if variance.iter().any(|v| !(*v > 0.0 && v.is_finite())) {
            return Ok(None);
        }
        Ok(Some(variance.iter().map(|v| 2.0 / v).collect()))
    }

    /// The normal equations and prior precisions for `weights` and `lambda_abs`.
    fn weighting(&self, weights: Vec<f64>, lambda_abs: Vec<f64>) -> Result<Weighting> {
        let normal = Normal::new(&self.problem.columns, &self.problem.rhs, &weights)?;
        let precision = self
            .estimator
            .relative_precision(self.problem, &normal, &lambda_abs);
        Ok(Weighting {
            weights,
            normal,
            lambda_abs,
            precision,
        })
    }

    /// One pass after the first at new `weights` from estimate `x`: the solve, with the
    /// prior re-tuned when it is tuned, and the pass's weighting.
    fn reweighted_pass(
        &self,
        weights: Vec<f64>,
        current: &Weighting,
        x: &[f64],
    ) -> Result<((Vec<f64>, Solved), Weighting)> {
        let mut candidate = self.weighting(weights, current.lambda_abs.clone())?;
        let gram = self.gram(&augmented(x), &candidate.weights);
        let mut solution = self.solve(&candidate, &gram)?;
        if self.estimator.prior_is_tuned() {
            solution = self.tune_prior(solution, &mut candidate, &gram)?;
        }
        Ok((solution, candidate))
    }

    /// The reported covariance at estimate `x`: `H^-1`, or the sandwich, whose bins'
    /// variances come from the weights (residual weighting) or from the sensor noise
    /// `lambda` through the frozen `A` (output-error weighting, whose weights are a cost).
    fn covariance(
        &self,
        x: &[f64],
        weighting: &Weighting,
        lambda: f64,
        h: &Mat<f64>,
        sandwich: bool,
    ) -> Result<Mat<f64>> {
        let h_inverse = spd_inverse(h)?;
        if !sandwich {
            return Ok(h_inverse);
        }
        let bin_variance = if self.estimator.weighting == BinWeighting::OutputError {
            BinVariance::Sensor(lambda)
        } else {
            BinVariance::Weights
        };
        Ok(self.sandwich(
            x,
            &weighting.weights,
            bin_variance,
            &weighting.precision,
            &h_inverse,
        ))
    }

    /// The first pass: it keeps the least-squares weights, so that a noiseless record, where
    /// `lambda ~ 0`, keeps its least-squares estimate; `None` when its noise level exceeds
    /// `lambda_bound`.
    fn first_pass(
        &self,
        weighting: &Weighting,
        x: &[f64],
        lambda_bound: Option<f64>,
    ) -> Result<Option<(Vec<f64>, Solved)>> {
        let gram = self.gram(&augmented(x), &weighting.weights);
        let solution = self.solve(weighting, &gram)?;
        Ok((!lambda_bound.is_some_and(|bound| solution.1.lambda > bound)).then_some(solution))
    }

    /// Run the passes from the least-squares estimate `x0` with absolute weights `w0`;
    /// `None` when the first pass's noise level exceeds `lambda_bound` (the noise check:
    /// the residual is not sensor noise, so no pass is worth running).
    pub(crate) fn refine(
        &self,
        x0: &[f64],
        w0: &[f64],
        lambda_abs: &[f64],
        sandwich: bool,
        lambda_bound: Option<f64>,
    ) -> Result<Option<Refined>> {
        let mut weighting = self.weighting(w0.to_vec(), lambda_abs.to_vec())?;
        let mut x = x0.to_vec();
        let mut trajectories = self.trajectories(&x);
        // The trajectories two passes back: a 2-cycle returns near them.
        let mut two_back: Option<Vec<Vec<f64>>> = None;
        let (mut passes, mut converged, mut last_change) = (0, false, f64::NAN);
        let mut solved = None;
        for pass in 0..MAX_PASSES {
            let solution = if pass == 0 {
                match self.first_pass(&weighting, &x, lambda_bound)? {
                    Some(solution) => solution,
                    None => return Ok(None),
                }
            } else {
                let Some(weights) = self.reweighted(&x, &weighting)? else {
                    break;
                };
                match self.reweighted_pass(weights, &weighting, &x) {
                    Ok((solution, candidate)) => {
                        weighting = candidate;
                        solution
                    }
                    // At high noise the reweighted correction can leave the matrix
                    // indefinite: keep the last pass that solved (not converged).
                    Err(EstimatorError::Singular { .. }) => break,
                    Err(other) => return Err(other),
                }
            };
            passes += 1;
            let next_trajectories = self.trajectories(&solution.0);
            last_change = largest_change(&trajectories, &next_trajectories);
            let cycling = two_back
                .as_ref()
                .is_some_and(|older| is_cycling(older, &next_trajectories, last_change));
            two_back = Some(std::mem::replace(&mut trajectories, next_trajectories));
            x = solution.0;
            solved = Some(solution.1);
            if last_change < TOLERANCE {
                converged = true;
                break;
            }
            if cycling {
                break;
            }
        }
        let Solved { lambda, h } = solved.expect("the first pass never stops before its solve");
        let condition = scaled_condition(&h);
        if condition.is_nan() || condition >= 1e14 {
            return Err(EstimatorError::Singular {
                condition,
                hint: "collinear regressors after the errors-in-variables correction",
            });
        }
        let covariance = self.covariance(&x, &weighting, lambda, &h, sandwich)?;
        let variance: Vec<f64> = weighting.weights.iter().map(|w| 2.0 / w).collect();
        Ok(Some(Refined {
            prior_std: weighting
                .lambda_abs
                .iter()
                .map(|l| 1.0 / l.sqrt())
                .collect(),
            x,
            covariance,
            noise_variance: variance,
            sensor_variance: lambda,
            passes,
            converged,
            last_change,
            condition,
        }))
    }
}

/// `[x; 1]`: the estimate with the fixed coefficient's 1.
pub(super) fn augmented(x: &[f64]) -> Vec<f64> {
    let mut x_aug = x.to_vec();
    x_aug.push(1.0);
    x_aug
}
