//! Normal equations, the regularised solve, the evidence and the posterior.
//!
//! With complex regressor columns `A_c(k)`, right-hand side `b(k)` and per-bin weights
//! `w_k = omega w0_k` on the real and the imaginary row of each bin, the real normal
//! matrix is `H = omega G0 + diag(p)` with `G0_cd = sum_k w0_k Re(conj(A_c(k)) A_d(k))`
//! and `g0_c = sum_k w0_k Re(conj(A_c(k)) b(k))`; `p_e = omega r_e` is the prior
//! precision of unknown `e` (0 for the flat-prior unknowns). Everything is solved in
//! Jacobi-scaled coordinates (`d_c = 1 / sqrt(G0_cc + r_c)`) by a faer Cholesky.
//!
//! **Evidence** (restricted marginal likelihood, flat-prior unknowns integrated out):
//!
//! ```text
//! -2 ln p = -2 sum_k ln(omega w0_k) - sum_{e reg} ln(omega r_e) + ln det H
//!           + omega (b0 - g0' x) + (m - P_flat) ln(2 pi),      b0 = sum_k w0_k |b(k)|^2,
//! ```
//!
//! `m = 2F` real rows. With `r` fixed, the `omega` that maximises it is
//! `omega* = (m - P_flat) / (b0 - g0' x)`, in closed form (the solution `x` does not depend
//! on `omega` when the prior precisions scale with it).

use faer::Mat;
use num_complex::Complex64;

use crate::dense::{
    Cholesky, add_lower_gram, add_transposed_product, mirror_lower, symmetric_eigenvalues,
};
use crate::error::{EstimatorError, Result};

/// Bins per block of the real regressor matrix built on the fly (2 x 1024 rows: 2.6 MB at
/// 160 columns).
pub(crate) const BLOCK_BINS: usize = 1024;

/// Weighted normal equations of one weight set.
pub(crate) struct Normal {
    /// `G0` (P x P).
    pub g0: Mat<f64>,
    /// `g0`.
    pub rhs: Vec<f64>,
    /// `b0`.
    pub b0: f64,
    /// Column scales `d_c`.
    pub scale: Vec<f64>,
    /// `sum_k ln w0_k` (each bin counts twice in the evidence: real and imaginary row).
    pub log_weights: f64,
    /// Number of real rows `2F`.
    pub rows: usize,
}

impl Normal {
    pub(crate) fn new(columns: &[Vec<Complex64>], b: &[Complex64], w0: &[f64]) -> Result<Self> {
        let (p, f) = (columns.len(), w0.len());
        // Real rows (Re, Im of each bin) scaled by sqrt(w0): G0 = A' A and g0 = A' b by
        // faer's matrix products, accumulated over blocks of bins so that the real matrix
        // (2F x P, as large as the columns) is never built whole: one block is refilled.
        let root: Vec<f64> = w0.iter().map(|w| w.sqrt()).collect();
        let (mut g0, mut g) = (Mat::<f64>::zeros(p, p), Mat::<f64>::zeros(p, 1));
        let most = 2 * f.min(BLOCK_BINS);
        let (mut a, mut bw) = (Mat::<f64>::zeros(most, p), Mat::<f64>::zeros(most, 1));
        let fill = |target: &mut [f64], values: &[Complex64], start: usize| {
            for (i, (pair, v)) in target.chunks_exact_mut(2).zip(values).enumerate() {
                (pair[0], pair[1]) = (root[start + i] * v.re, root[start + i] * v.im);
            }
        };
        for start in (0..f).step_by(BLOCK_BINS) {
            let bins = (f - start).min(BLOCK_BINS);
            for (c, column) in columns.iter().enumerate() {
                fill(a.col_as_slice_mut(c), &column[start..start + bins], start);
            }
            fill(bw.col_as_slice_mut(0), &b[start..start + bins], start);
            let (a_rows, b_rows) = (a.as_ref().subrows(0, 2 * bins), bw.subrows(0, 2 * bins));
            add_lower_gram(&mut g0, a_rows);
            add_transposed_product(&mut g, a_rows, b_rows);
        }
        mirror_lower(&mut g0);
        let rhs: Vec<f64> = (0..p).map(|i| g[(i, 0)]).collect();
        let b0 = b.iter().zip(w0).map(|(y, w)| w * y.norm_sqr()).sum();
        let scale = jacobi_scale(
            (0..p).map(|c| g0[(c, c)]),
            "a regressor column is zero on the band (no excitation, or a coefficient the data cannot see)",
        )?;
        Ok(Self {
            g0,
            rhs,
            b0,
            scale,
            log_weights: w0.iter().map(|w| w.ln()).sum(),
            rows: 2 * w0.len(),
        })
    }
}

/// A regularised solution for relative prior precisions `r` (`p = omega r`).
pub(crate) struct Solution {
    /// The estimate (unscaled).
    pub x: Vec<f64>,
    /// `b0 - g0' x`: weighted residual plus prior penalty, per unit `omega`.
    pub penalised_cost: f64,
    /// `ln det (G0 + diag r)` (unscaled).
    pub log_det: f64,
    /// Cholesky factor of the scaled `G0 + diag r`, for the posterior.
    factor: Cholesky,
    /// The symmetric scaling used: `1 / sqrt(G0_ee + r_e)`.
    scale: Vec<f64>,
}

impl Normal {
    pub(crate) fn solve(&self, relative_precision: &[f64]) -> Result<Solution> {
        let (d, factor) = scaled_cholesky(
            &self.regularised(relative_precision),
            "the normal matrix is not positive definite (collinear regressors)",
        )?;
        let p = d.len();
        let rhs = Mat::from_fn(p, 1, |i, _| d[i] * self.rhs[i]);
        let z = factor.solve(&rhs);
        let x: Vec<f64> = (0..p).map(|i| d[i] * z[(i, 0)]).collect();
        if x.iter().any(|v| !v.is_finite()) {
            return Err(EstimatorError::Singular {
                condition: f64::INFINITY,
                hint: "the solve produced non-finite values",
            });
        }
        let l = factor.l();
        let log_det = (0..p).map(|i| 2.0 * l[(i, i)].ln()).sum::<f64>()
            - d.iter().map(|v| 2.0 * v.ln()).sum::<f64>();
        let penalised_cost = self.b0 - self.rhs.iter().zip(&x).map(|(g, v)| g * v).sum::<f64>();
        Ok(Solution {
            x,
            penalised_cost,
            log_det,
            factor,
            scale: d,
        })
    }

    /// `ln p` at precision `omega` (see the module docs).
    pub(crate) fn log_evidence(
        &self,
        solution: &Solution,
        relative_precision: &[f64],
        omega: f64,
    ) -> f64 {
        self.log_evidence_of(
            solution.log_det,
            solution.penalised_cost,
            relative_precision,
            omega,
        )
    }

    /// [`Self::log_evidence`] from a solution's `ln det (G0 + diag r)` and penalised cost
    /// `b0 - g0' x`.
    pub(crate) fn log_evidence_of(
        &self,
        log_det: f64,
        penalised_cost: f64,
        relative_precision: &[f64],
        omega: f64,
    ) -> f64 {
        let p = self.scale.len();
        let regularised: Vec<f64> = relative_precision
            .iter()
            .copied()
            .filter(|r| *r > 0.0)
            .collect();
        let flat = p - regularised.len();
        let minus_two = -(self.rows as f64) * omega.ln()
            - 2.0 * self.log_weights
            - regularised.iter().map(|r| (omega * r).ln()).sum::<f64>()
            + p as f64 * omega.ln()
            + log_det
            + omega * penalised_cost
            + (self.rows - flat) as f64 * (2.0 * std::f64::consts::PI).ln();
        -0.5 * minus_two
    }

    /// The `omega` maximising the evidence when the prior precisions scale with it.
    pub(crate) fn profiled_omega(&self, solution: &Solution, relative_precision: &[f64]) -> f64 {
        self.profiled_omega_of(solution.penalised_cost, relative_precision)
    }

    /// [`Self::profiled_omega`] from a solution's penalised cost `b0 - g0' x`.
    pub(crate) fn profiled_omega_of(&self, penalised_cost: f64, relative_precision: &[f64]) -> f64 {
        let flat = relative_precision.iter().filter(|r| **r == 0.0).count();
        (self.rows - flat) as f64 / penalised_cost.max(f64::MIN_POSITIVE)
    }

    /// Posterior covariance `(omega (G0 + diag r))^{-1}` (unscaled).
    pub(crate) fn covariance(&self, solution: &Solution, omega: f64) -> Mat<f64> {
        let inv = solution.factor.inverse();
        let d = &solution.scale;
        let p = d.len();
        Mat::from_fn(p, p, |i, j| d[i] * inv[(i, j)] * d[j] / omega)
    }

    /// `G0 + diag r`: the regularised normal matrix (unscaled).
    pub(crate) fn regularised(&self, relative_precision: &[f64]) -> Mat<f64> {
        let p = self.scale.len();
        Mat::from_fn(p, p, |i, j| {
            self.g0[(i, j)] + if i == j { relative_precision[i] } else { 0.0 }
        })
    }

    /// Condition number of the Jacobi-scaled `G0 + diag r`.
    pub(crate) fn condition(&self, relative_precision: &[f64]) -> f64 {
        scaled_condition(&self.regularised(relative_precision))
    }
}

/// Minimise `f` over `x` in `[lo, hi]` by golden-section search (`iterations` steps).
pub(crate) fn golden_min(
    mut f: impl FnMut(f64) -> f64,
    lo: f64,
    hi: f64,
    iterations: usize,
) -> (f64, f64) {
    let ratio = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = (lo, hi);
    let mut c = b - ratio * (b - a);
    let mut d = a + ratio * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..iterations {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - ratio * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + ratio * (b - a);
            fd = f(d);
        }
    }
    if fc < fd { (c, fc) } else { (d, fd) }
}

/// Solve `H x = b` for a symmetric positive definite `H` (Jacobi-scaled Cholesky).
pub(crate) fn solve_spd(h: &Mat<f64>, b: &[f64]) -> Result<Vec<f64>> {
    let p = b.len();
    let (d, llt) = scaled_cholesky(
        h,
        "the errors-in-variables correction made the normal matrix indefinite: some direction of the coefficients carries more sensor noise than signal (narrow the band, lower the order, or use method = \"ls\")",
    )?;
    let rhs = Mat::from_fn(p, 1, |i, _| d[i] * b[i]);
    let z = llt.solve(&rhs);
    let x: Vec<f64> = (0..p).map(|i| d[i] * z[(i, 0)]).collect();
    if x.iter().any(|v| !v.is_finite()) {
        return Err(EstimatorError::Singular {
            condition: f64::INFINITY,
            hint: "the errors-in-variables solve produced non-finite values",
        });
    }
    Ok(x)
}

/// `H^-1` for a symmetric positive definite `H`.
pub(crate) fn spd_inverse(h: &Mat<f64>) -> Result<Mat<f64>> {
    let p = h.nrows();
    let (d, llt) = scaled_cholesky(
        h,
        "the normal matrix is not positive definite (collinear regressors)",
    )?;
    let inv = llt.inverse();
    Ok(Mat::from_fn(p, p, |i, j| d[i] * inv[(i, j)] * d[j]))
}

/// The Cholesky factor of the Jacobi-scaled `H` and the scale `D`; `hint` says why it fails.
fn scaled_cholesky(h: &Mat<f64>, hint: &'static str) -> Result<(Vec<f64>, Cholesky)> {
    let (d, scaled) = jacobi(h)?;
    let factor = Cholesky::new(scaled.as_ref()).ok_or(EstimatorError::Singular {
        condition: f64::INFINITY,
        hint,
    })?;
    Ok((d, factor))
}

/// `D H D` with `D = diag(H)^-1/2` (unit diagonal), and `D`; an error when a diagonal entry
/// is not positive. Jacobi scaling: a column strongly held by its prior is then as well
/// conditioned as one held by data.
fn jacobi(h: &Mat<f64>) -> Result<(Vec<f64>, Mat<f64>)> {
    let p = h.nrows();
    let d = jacobi_scale(
        (0..p).map(|i| h[(i, i)]),
        "a diagonal entry of the normal matrix is not positive",
    )?;
    let scaled = Mat::from_fn(p, p, |i, j| d[i] * h[(i, j)] * d[j]);
    Ok((d, scaled))
}

/// The Jacobi scale `1 / sqrt(h_ii)` of a diagonal; [`EstimatorError::Singular`] with
/// `hint` when an entry is not positive and finite.
fn jacobi_scale(diagonal: impl Iterator<Item = f64>, hint: &'static str) -> Result<Vec<f64>> {
    diagonal
        .map(|v| {
            if v > 0.0 && v.is_finite() {
                Ok(1.0 / v.sqrt())
            } else {
                Err(EstimatorError::Singular {
                    condition: f64::INFINITY,
                    hint,
                })
            }
        })
        .collect()
}

/// Condition number of the Jacobi-scaled `H` (infinite when not positive definite).
pub(crate) fn scaled_condition(h: &Mat<f64>) -> f64 {
    let Ok((_, scaled)) = jacobi(h) else {
        return f64::INFINITY;
    };
    match symmetric_eigenvalues(scaled.as_ref()) {
        Some(ev) => {
            let min = ev.first().copied().unwrap_or(0.0);
            let max = ev.last().copied().unwrap_or(0.0);
            if min > 0.0 { max / min } else { f64::INFINITY }
        }
        None => f64::INFINITY,
    }
}

#[cfg(test)]
mod tests {
    //! The evidence against the Gaussian log density written out densely by another route:
    //! the regularised unknowns integrated into the data covariance
    //! `C = Sigma + A_r P^-1 A_r'`, the flat ones integrated by the restricted likelihood.

    use super::*;
    use faer::Side;
    use faer::linalg::solvers::DenseSolveCore;

    /// `ln det` and inverse of a symmetric positive definite matrix.
    fn log_det_and_inverse(m: &Mat<f64>) -> (f64, Mat<f64>) {
        let llt = m.llt(Side::Lower).unwrap();
        let l = llt.L();
        let log_det = (0..m.nrows()).map(|i| 2.0 * l[(i, i)].ln()).sum();
        (log_det, llt.inverse())
    }

    /// The restricted log marginal likelihood of real rows `y = A x + e`,
    /// `e ~ N(0, diag(1 / (omega w_row)))`, `x_e ~ N(0, 1 / (omega r_e))` where `r_e > 0`
    /// and a flat prior where `r_e = 0`.
    fn dense_log_evidence(a: &Mat<f64>, y: &[f64], w_row: &[f64], r: &[f64], omega: f64) -> f64 {
        let m = a.nrows();
        let flat: Vec<usize> = (0..r.len()).filter(|e| r[*e] == 0.0).collect();
        let reg: Vec<usize> = (0..r.len()).filter(|e| r[*e] > 0.0).collect();
        let c = Mat::from_fn(m, m, |i, j| {
            let prior: f64 = reg
                .iter()
                .map(|e| a[(i, *e)] * a[(j, *e)] / (omega * r[*e]))
                .sum();
            prior
                + if i == j {
                    1.0 / (omega * w_row[i])
                } else {
                    0.0
                }
        });
        let (log_det_c, c_inv) = log_det_and_inverse(&c);
        let af = Mat::from_fn(m, flat.len(), |i, k| a[(i, flat[k])]);
        let yv = Mat::from_fn(m, 1, |i, _| y[i]);
        let ciy = &c_inv * &yv;
        let cia = &c_inv * &af;
        let f = af.transpose() * &cia;
        let (log_det_f, f_inv) = log_det_and_inverse(&f);
        let g = af.transpose() * &ciy;
        let quad = (yv.transpose() * &ciy)[(0, 0)] - (g.transpose() * &f_inv * &g)[(0, 0)];
        -0.5 * ((m - flat.len()) as f64 * (2.0 * std::f64::consts::PI).ln()
            + log_det_c
            + log_det_f
            + quad)
    }

    /// A small problem: 9 bins, 5 unknowns (2 flat), deterministic pseudo-random values.
    fn problem() -> (Vec<Vec<Complex64>>, Vec<Complex64>, Vec<f64>) {
        let v = |k: usize| ((k as f64 * 12.9898).sin() * 43758.5453).fract() - 0.5;
        let bins = 9;
        let columns: Vec<Vec<Complex64>> = (0..5)
            .map(|c| {
                (0..bins)
                    .map(|k| Complex64::new(v(31 * c + 2 * k), v(31 * c + 2 * k + 1)))
                    .collect()
            })
            .collect();
        let b: Vec<Complex64> = (0..bins)
            .map(|k| Complex64::new(v(500 + 2 * k), v(501 + 2 * k)))
            .collect();
        let w0: Vec<f64> = (0..bins).map(|k| 0.5 + v(900 + k).abs()).collect();
        (columns, b, w0)
    }

    fn real_rows(
        columns: &[Vec<Complex64>],
        b: &[Complex64],
        w0: &[f64],
    ) -> (Mat<f64>, Vec<f64>, Vec<f64>) {
        let f = w0.len();
        let a = Mat::from_fn(2 * f, columns.len(), |r, c| {
            let z = columns[c][r / 2];
            if r % 2 == 0 { z.re } else { z.im }
        });
        let y = (0..2 * f)
            .map(|r| if r % 2 == 0 { b[r / 2].re } else { b[r / 2].im })
            .collect();
        let w = (0..2 * f).map(|r| w0[r / 2]).collect();
        (a, y, w)
    }

    #[test]
    fn the_log_evidence_equals_the_dense_gaussian_log_density() {
        let (columns, b, w0) = problem();
        let normal = Normal::new(&columns, &b, &w0).unwrap();
        let (a, y, w_row) = real_rows(&columns, &b, &w0);
        for (r, omega) in [
            (vec![0.0, 0.0, 0.3, 2.0, 7.0], 1.0),
            (vec![0.0, 0.0, 0.3, 2.0, 7.0], 13.0),
            (vec![0.0, 0.0, 1e-3, 1e-3, 40.0], 0.2),
        ] {
            let solution = normal.solve(&r).unwrap();
            let ours = normal.log_evidence(&solution, &r, omega);
            let dense = dense_log_evidence(&a, &y, &w_row, &r, omega);
            assert!(
                (ours - dense).abs() <= 1e-8 * dense.abs(),
                "omega {omega}: {ours} vs dense {dense}"
            );
        }
    }

    #[test]
    fn the_profiled_noise_precision_maximises_the_dense_log_density() {
        let (columns, b, w0) = problem();
        let normal = Normal::new(&columns, &b, &w0).unwrap();
        let (a, y, w_row) = real_rows(&columns, &b, &w0);
        let r = vec![0.0, 0.0, 0.3, 2.0, 7.0];
        let solution = normal.solve(&r).unwrap();
        let omega = normal.profiled_omega(&solution, &r);
        // The parabola through ln omega +- h places the dense maximum within h^2 of ours.
        let h = 1e-3;
        let at = |log_shift: f64| dense_log_evidence(&a, &y, &w_row, &r, omega * log_shift.exp());
        let (minus, centre, plus) = (at(-h), at(0.0), at(h));
        let offset = h * (plus - minus) / (2.0 * (2.0 * centre - plus - minus));
        assert!(centre > minus && centre > plus);
        assert!(
            offset.abs() < 1e-6,
            "the dense maximum is {offset} away in ln omega"
        );
    }
}
