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

/// `(j w_k)^p` and its conjugate, `p = 0..=na`, at every bin (`na + 1` per bin): the same
/// `powu` values as evaluated inside the correlation's sum, taken once per bin instead of
/// once per term.
fn bin_powers(jw: &[Complex64], na: usize) -> (Vec<Complex64>, Vec<Complex64>) {
    let powers: Vec<Complex64> = jw
        .iter()
        .flat_map(|s| (0..=na).map(move |p| s.powu(p as u32)))
        .collect();
    let conjugates = powers.iter().map(|z| z.conj()).collect();
    (powers, conjugates)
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
        let (powers, conjugates) = bin_powers(&self.spectra.jw, na);
        let c = |k: usize, d_index: usize| -> Complex64 {
            let k2 = (k as i64 + offsets[d_index]) as usize;
            let s1 = &powers[k * (na + 1)..(k + 1) * (na + 1)];
            let s2 = &conjugates[k2 * (na + 1)..(k2 + 1) * (na + 1)];
            let g = &gamma[d_index];
            let mut acc = Complex64::new(0.0, 0.0);
            for p in 0..=na {
                for p2 in 0..=na {
                    acc += s1[p] * s2[p2] * g[p * (na + 1) + p2];
                }
            }
            acc
        };
        let centre = half_width;
        let diagonal: Vec<f64> = (0..bins).map(|k| c(k, centre).re.max(0.0)).collect();
        let rho = (0..bins)
            .into_par_iter()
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
        // Each bin's neighbours `k2` and their weights.
        let neighbours: Vec<Vec<(usize, Complex64)>> = (0..bins)
            .map(|k| {
                rho[k]
                    .iter()
                    .enumerate()
                    .filter_map(|(di, r)| {
                        let k2 = k as i64 + di as i64 - half_width as i64;
                        // `r != 0` (what `norm() != 0` tests, without its hypot).
                        let nonzero = r.re != 0.0 || r.im != 0.0;
                        (k2 >= 0 && k2 < bins as i64 && nonzero)
                            .then(|| (k2 as usize, r * (sd[k] * sd[k2 as usize])))
                    })
                    .collect()
            })
            .collect();
        // `Psi` by rows, then each row of `Y` as the sum of its neighbours' rows, in
        // parallel over the bins: every entry summed over the neighbours in the same order
        // as a column-by-column product (the same numbers to the bit), reading the
        // neighbours once instead of once per column.
        let psi_rows: Vec<Complex64> = (0..bins)
            .flat_map(|k| (0..p).map(move |c| (k, c)))
            .map(|(k, c)| psi(k, c))
            .collect();
        let y_rows: Vec<Vec<Complex64>> = neighbours
            .par_iter()
            .map(|row| {
                let mut sum = vec![Complex64::new(0.0, 0.0); p];
                for (k2, ckk) in row {
                    let other = &psi_rows[k2 * p..(k2 + 1) * p];
                    for (total, value) in sum.iter_mut().zip(other) {
                        *total += ckk * value;
                    }
                }
                sum
            })
            .collect();
        let y_re = Mat::from_fn(bins, p, |k, c| y_rows[k][c].re);
        let y_im = Mat::from_fn(bins, p, |k, c| y_rows[k][c].im);
        let z_re = Mat::from_fn(bins, p, |k, c| psi_rows[k * p + c].re);
        let z_im = Mat::from_fn(bins, p, |k, c| psi_rows[k * p + c].im);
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

#[cfg(test)]
mod tests {
    use super::super::fixture::Fixture;
    use super::*;

    /// The banded correlation (Gauss-Legendre sums of `Gamma`, then the bins' powers)
    /// against its definition summed over every sample,
    /// `c(k, k') = sum_n A(n Ts, j w_k) conj(A(n Ts, j w_k')) exp(-j (w_k - w_k') n Ts)`,
    /// with `A` the frozen output polynomial of the estimate at each sample: `rho` to 1e-6
    /// and the diagonal to 1e-6 of its size (the quadrature's error against the sum).
    #[test]
    fn the_correlation_equals_the_sum_over_samples() {
        let fixture = Fixture::closed_loop();
        let (gtls, x_aug, spectra) = (fixture.gtls(), fixture.x_aug(), &fixture.spectra);
        let (na, nb) = (fixture.settings.structure.na, fixture.settings.structure.nb);
        let (bins, half_width) = (spectra.jw.len(), 6usize);
        let (rho, diagonal) = gtls.correlation(&x_aug, half_width);
        let width = 2 * half_width + 1;
        let mut direct = vec![Complex64::new(0.0, 0.0); bins * width];
        for sample in 0..spectra.n {
            let t = sample as f64 * spectra.ts;
            let terms: Vec<Vec<(usize, f64)>> = gtls
                .symbols
                .iter()
                .map(|s| symbol_terms(*s, t, &fixture.basis, na))
                .collect();
            let (a, _) = polynomials(&terms, &x_aug, na, nb);
            let frozen: Vec<Complex64> = spectra
                .jw
                .iter()
                .map(|s| (0..=na).map(|p| s.powu(p as u32) * a[p]).sum())
                .collect();
            for k in 0..bins {
                for di in 0..width {
                    let Some(k2) = (k + di).checked_sub(half_width).filter(|k2| *k2 < bins) else {
                        continue;
                    };
                    let turn = -(spectra.jw[k].im - spectra.jw[k2].im) * t;
                    direct[k * width + di] +=
                        frozen[k] * frozen[k2].conj() * Complex64::from_polar(1.0, turn);
                }
            }
        }
        let largest = diagonal.iter().fold(0.0f64, |m, v| m.max(*v));
        for k in 0..bins {
            let own = direct[k * width + half_width].re;
            assert!(
                (diagonal[k] - own).abs() <= 1e-6 * largest,
                "bin {k}: diagonal {} against {own}",
                diagonal[k]
            );
            for di in 0..width {
                let Some(k2) = (k + di).checked_sub(half_width).filter(|k2| *k2 < bins) else {
                    continue;
                };
                let other = direct[k2 * width + half_width].re;
                let expected = direct[k * width + di] / (own * other).sqrt();
                assert!(
                    (rho[k][di] - expected).norm() <= 1e-6,
                    "bins {k}, {k2}: rho {} against {expected}",
                    rho[k][di]
                );
            }
        }
    }

    /// The sandwich's middle `1/2 Re(Psi^H C_E Psi)` (with `H^-1 = I` and no prior, so that
    /// it is what the sandwich returns) against the dense double sum over bin pairs,
    /// `C_E(k, k') = sqrt(v_k v_k') rho(k, k')`, `v_k = 2 / w_k`: the same to 1e-12 of its
    /// largest entry.
    #[test]
    fn the_sandwich_middle_equals_the_dense_double_sum() {
        let fixture = Fixture::closed_loop();
        let (gtls, x_aug, problem) = (fixture.gtls(), fixture.x_aug(), &fixture.problem);
        let bins = fixture.spectra.jw.len();
        let p = problem.columns.len();
        let weights: Vec<f64> = (0..bins)
            .map(|k| 1.0 + 0.5 * (k as f64 * 0.3).cos())
            .collect();
        let identity = Mat::<f64>::identity(p, p);
        let x = &x_aug[..p];
        let ours = gtls.sandwich(x, &weights, BinVariance::Weights, &vec![0.0; p], &identity);
        let half_width = (fixture.basis.len() + 8).min(bins - 1);
        let (rho, _) = gtls.correlation(&augmented(x), half_width);
        let sd: Vec<f64> = weights.iter().map(|w| (2.0 / w).sqrt()).collect();
        let psi = |k: usize, c: usize| problem.columns[c][k] * weights[k];
        let mut dense = Mat::<f64>::zeros(p, p);
        for k in 0..bins {
            for (di, r) in rho[k].iter().enumerate() {
                let Some(k2) = (k + di).checked_sub(half_width).filter(|k2| *k2 < bins) else {
                    continue;
                };
                let c = r * (sd[k] * sd[k2]);
                for i in 0..p {
                    for j in 0..p {
                        dense[(i, j)] += 0.5 * (psi(k, i).conj() * c * psi(k2, j)).re;
                    }
                }
            }
        }
        let largest = (0..p)
            .flat_map(|i| (0..p).map(move |j| (i, j)))
            .fold(0.0f64, |m, (i, j)| m.max(dense[(i, j)].abs()));
        for i in 0..p {
            for j in 0..p {
                let expected = 0.5 * (dense[(i, j)] + dense[(j, i)]);
                assert!(
                    (ours[(i, j)] - expected).abs() <= 1e-12 * largest,
                    "({i}, {j}): {} against {expected}",
                    ours[(i, j)]
                );
            }
        }
    }
}
