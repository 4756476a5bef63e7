//! The sandwich covariance: the equation error's correlation across bins from the frozen
//! `A(t, j w)` (see the parent module's docs).

use std::f64::consts::PI;

use faer::Mat;
use num_complex::Complex64;
use rayon::prelude::*;

use super::symbols::{Quadrature, polynomials, symbol_terms};
use super::{Gtls, augmented};
use crate::dense::product;
use crate::problem::residuals;

/// The equation error's variance `v_k` per bin in the sandwich.
#[derive(Clone, Copy, Debug)]
pub(crate) enum BinVariance {
    /// `v_k = 2 / w_k`: the weights are inverse variances (the residual weighting).
    Weights,
    /// `v_k = sigma^2 sum_t |A(t, j w_k)|^2` with the sensor noise variance `sigma^2`: the
    /// weights are a chosen cost, not inverse variances (the output-error weighting).
    Sensor(f64),
    /// The same shape with `sigma^2 = sum_k |E_k|^2 / sum_k sum_t |A(t, j w_k)|^2` from the
    /// residual at the estimate (least squares, which has no noise level of its own).
    Residual,
}

impl Gtls<'_> {
    /// Banded correlation of the equation error across bins from the frozen `A(t, j w)`:
    /// `rho(k, k + d)` for `|d| <= half_width`, from
    /// `c(k, k') = sum_t A(t, j w_k) conj(A(t, j w_k')) exp(-j (w_k - w_k') t)`.
    ///
    /// Also returns `c(k, k)`, the sum over samples of `|A(t, j w_k)|^2`: white sensor
    /// noise of variance `sigma^2` gives the equation error of bin `k` the variance
    /// `sigma^2 c(k, k)`.
    fn correlation(&self, x_aug: &[f64], half_width: usize) -> (Vec<Vec<Complex64>>, Vec<f64>) {
        let na = self.estimator.structure.na;
        let panels = (2 * (self.basis.len() + half_width) + 8).max(32);
        let nodes = Quadrature::new(self.spectra.n, self.spectra.ts, panels);
        let record = self.spectra.n as f64 * self.spectra.ts;
        // A's coefficients at the sandwich's nodes (re-evaluate the symbols there).
        let nb = self.estimator.structure.nb;
        let alphas: Vec<Vec<f64>> = nodes
            .times
            .iter()
            .map(|t| {
                let terms: Vec<Vec<(usize, f64)>> = self
                    .symbols
                    .iter()
                    .map(|s| symbol_terms(*s, *t, self.basis, na))
                    .collect();
                polynomials(&terms, x_aug, na, nb).0
            })
            .collect();
        let offsets: Vec<i64> = (-(half_width as i64)..=half_width as i64).collect();
        // Gamma_{p p'}(d) = sum_t a_p(t) a_p'(t) exp(j 2 pi d t / T).
        let gamma: Vec<Vec<Complex64>> = offsets
            .iter()
            .map(|d| {
                let mut g = vec![Complex64::new(0.0, 0.0); (na + 1) * (na + 1)];
                for ((t, w), a) in nodes.times.iter().zip(&nodes.weights).zip(&alphas) {
                    let phase = Complex64::from_polar(*w, 2.0 * PI * *d as f64 * t / record);
                    for p in 0..=na {
                        for p2 in 0..=na {
                            g[p * (na + 1) + p2] += phase * a[p] * a[p2];
                        }
                    }
                }
                g
            })
            .collect();
        let bins = self.spectra.jw.len();
        let c = |k: usize, d_index: usize| -> Complex64 {
            let k2 = k as i64 + offsets[d_index];
            let (s1, s2) = (self.spectra.jw[k], self.spectra.jw[k2 as usize]);
            let mut acc = Complex64::new(0.0, 0.0);
            for p in 0..=na {
                for p2 in 0..=na {
                    acc += s1.powu(p as u32)
                        * s2.powu(p2 as u32).conj()
                        * gamma[d_index][p * (na + 1) + p2];
                }
            }
            acc
        };
        let centre = half_width;
        let diagonal: Vec<f64> = (0..bins).map(|k| c(k, centre).re.max(0.0)).collect();
        let rho = (0..bins)
            .map(|k| {
                (0..offsets.len())
                    .map(|di| {
                        let k2 = k as i64 + offsets[di];
                        if k2 < 0 || k2 >= bins as i64 {
                            return Complex64::new(0.0, 0.0);
                        }
                        let norm = (diagonal[k] * diagonal[k2 as usize]).sqrt();
                        if norm > 0.0 {
                            c(k, di) / norm
                        } else {
                            Complex64::new(0.0, 0.0)
                        }
                    })
                    .collect()
            })
            .collect();
        (rho, diagonal)
    }

    /// Sandwich covariance `H^-1 (F + S^-1) H^-1` at estimate `x`,
    /// `F = 1/2 Re(Psi^H C_E Psi)`, `Psi = W Phi_A`, `C_E(k, k') = sqrt(v_k v_k') rho(k, k')`,
    /// with `v_k` from [`BinVariance`].
    pub(crate) fn sandwich(
        &self,
        x: &[f64],
        weights: &[f64],
        variance: BinVariance,
        precision: &[f64],
        h_inverse: &Mat<f64>,
    ) -> Mat<f64> {
        let bins = weights.len();
        let p = self.problem.columns.len();
        let half_width = (self.basis.len() + 8).min(bins.saturating_sub(1));
        let (rho, frozen_energy) = self.correlation(&augmented(x), half_width);
        let psi = |k: usize, c: usize| self.problem.columns[c][k] * weights[k];
        let sd: Vec<f64> = match variance {
            BinVariance::Weights => weights.iter().map(|w| (2.0 / w).sqrt()).collect(),
            BinVariance::Sensor(sigma2) => {
                frozen_energy.iter().map(|e| (sigma2 * e).sqrt()).collect()
            }
            BinVariance::Residual => {
                let power: f64 = residuals(self.problem, x)
                    .iter()
                    .map(|e| e.norm_sqr())
                    .sum();
                let sigma2 = power / frozen_energy.iter().sum::<f64>().max(f64::MIN_POSITIVE);
                frozen_energy.iter().map(|e| (sigma2 * e).sqrt()).collect()
            }
        };
        // Y = C_E Psi (banded).
        // Each bin's neighbours `k2` and their weights, then `Y = C Psi` column by column
        // (contiguous in both), each entry summed over the neighbours in the same order.
        let neighbours: Vec<Vec<(usize, Complex64)>> = (0..bins)
            .map(|k| {
                rho[k]
                    .iter()
                    .enumerate()
                    .filter_map(|(di, r)| {
                        let k2 = k as i64 + di as i64 - half_width as i64;
                        (k2 >= 0 && k2 < bins as i64 && r.norm() != 0.0)
                            .then(|| (k2 as usize, r * (sd[k] * sd[k2 as usize])))
                    })
                    .collect()
            })
            .collect();
        let y: Vec<Vec<Complex64>> = (0..p)
            .into_par_iter()
            .map(|c| {
                let column = &self.problem.columns[c];
                (0..bins)
                    .map(|k| {
                        let mut sum = Complex64::new(0.0, 0.0);
                        for (k2, ckk) in &neighbours[k] {
                            sum += ckk * (column[*k2] * weights[*k2]);
                        }
                        sum
                    })
                    .collect()
            })
            .collect();
        let y_re = Mat::from_fn(bins, p, |k, c| y[c][k].re);
        let y_im = Mat::from_fn(bins, p, |k, c| y[c][k].im);
        let z_re = Mat::from_fn(bins, p, |k, c| psi(k, c).re);
        let z_im = Mat::from_fn(bins, p, |k, c| psi(k, c).im);
        let fisher = (product(z_re.transpose(), y_re.as_ref())
            + product(z_im.transpose(), y_im.as_ref()))
            * 0.5;
        let middle = Mat::from_fn(p, p, |i, j| {
            0.5 * (fisher[(i, j)] + fisher[(j, i)]) + if i == j { precision[i] } else { 0.0 }
        });
        product(
            product(h_inverse.as_ref(), middle.as_ref()).as_ref(),
            h_inverse.as_ref(),
        )
    }
}
