//! The estimated operator of one side as time functions grouped by power of `j w` (the
//! adjoint Leibniz form, `docs/method.md`), and its application to a signal.
//!
//! `sum_n c_n(t) x^(n)(t) = sum_m (j w)^m DFT{g_m x}` on the band (transients aside), with
//! `g_m = sum_{n >= m} (-1)^(n-m) C(n, n-m) c_n^(n-m)`: one FFT per power `m` instead of one
//! per coefficient and derivative, and every basis function sampled once for all of them
//! (`phi_j^(d) = w_j^d / sqrt(L) [sin, cos, -sin, -cos](theta_j)` for `d mod 4 = 0..3`).

use num_complex::Complex64;
use rayon::prelude::*;

use super::LtvEstimate;
use crate::basis::{Quadrature, SAMPLE_BLOCK};
use crate::error::{EstimatorError, Result, check_finite};
use crate::model::{Coefficient, Side};
use crate::problem::Unknown;
use crate::spectra::adjoint_leibniz_weight;

impl LtvEstimate {
    /// The time functions `g_m`, `m = 0..=top` (`top` = `na` for the output side, `nb` for
    /// the input side), of the side's operator `sum_n c_n(t) x^(n) = sum_m (j w)^m DFT{g_m
    /// x}` on the band, at every sample time `n Ts`, with
    /// `g_m = sum_{n >= m} (-1)^(n-m) C(n, n-m) c_n^(n-m)` (the fixed coefficient included).
    pub fn leibniz_groups(&self, side: Side) -> Vec<Vec<f64>> {
        let (na, nb) = self.orders();
        let top = if side == Side::Output { na } else { nb };
        let n = self.spectra.n;
        let mut groups = vec![vec![0.0; n]; top + 1];
        // The constants: c_m's own value at m (derivative 0, weight 1).
        for (order, group) in groups.iter_mut().enumerate() {
            let c = Coefficient { side, order };
            let constant = match self.free_index(c) {
                None if c == self.estimator.structure.fixed => 1.0,
                None => 0.0,
                Some(i) => self.x[self.position(Unknown::Constant(i))],
            };
            group.iter_mut().for_each(|g| *g = constant);
        }
        // The deviations: each basis function's phasor once, added to every (order,
        // derivative) of the side's varying coefficients.
        let varying: Vec<(usize, usize)> = (0..=top)
            .filter_map(|order| {
                let index = self.free_index(Coefficient { side, order })?;
                self.estimator.structure.free[index]
                    .1
                    .then_some((order, index))
            })
            .collect();
        if varying.is_empty() {
            return groups;
        }
        // Block by block (in parallel; each block's phasor and group sums stay in cache
        // while every function is added, where a pass per function streamed the record):
        // the same sums in the same order as function by function over the record.
        let values: Vec<Vec<f64>> = (0..self.basis.len())
            .map(|j| {
                varying
                    .iter()
                    .map(|&(_, index)| self.x[self.position(Unknown::Deviation(index, j))])
                    .collect()
            })
            .collect();
        let mut chunks: Vec<_> = groups
            .iter_mut()
            .map(|g| g.chunks_mut(SAMPLE_BLOCK))
            .collect();
        let blocks: Vec<Vec<&mut [f64]>> = (0..n.div_ceil(SAMPLE_BLOCK))
            .map(|_| chunks.iter_mut().filter_map(|c| c.next()).collect())
            .collect();
        blocks
            .into_par_iter()
            .enumerate()
            .for_each(|(block, mut group_chunks)| {
                self.add_deviations(block * SAMPLE_BLOCK, &mut group_chunks, &varying, &values);
            });
        groups
    }

    /// Add every basis function's deviation terms to one block of the groups (samples
    /// `start..`), function by function: `varying` holds each varying coefficient's
    /// `(order, free index)`, `values[j]` its weight of function `j`.
    fn add_deviations(
        &self,
        start: usize,
        group_chunks: &mut [&mut [f64]],
        varying: &[(usize, usize)],
        values: &[Vec<f64>],
    ) {
        let ts = self.spectra.ts;
        let len = group_chunks.first().map_or(0, |c| c.len());
        let mut phasor = vec![Complex64::new(0.0, 0.0); len];
        for (j, values) in values.iter().enumerate() {
            let samples = self.basis.phasor_samples(j, start..start + len, ts);
            for (slot, z) in phasor.iter_mut().zip(samples) {
                *slot = z;
            }
            for (&(order, _), value) in varying.iter().zip(values) {
                for derivative in 0..=order {
                    let (quadrature, part) = self.basis.derivative_part(j, derivative);
                    let factor = adjoint_leibniz_weight(order, derivative) * value * part;
                    let group = &mut *group_chunks[order - derivative];
                    match quadrature {
                        Quadrature::Sine => {
                            for (g, z) in group.iter_mut().zip(&phasor) {
                                *g += factor * z.im;
                            }
                        }
                        Quadrature::Cosine => {
                            for (g, z) in group.iter_mut().zip(&phasor) {
                                *g += factor * z.re;
                            }
                        }
                    }
                }
            }
        }
    }

    /// The estimated operator of one side applied to a signal `x` of the record's length:
    /// on the band bins, `DFT{ sum_n a_n(t) x^(n) }` (side `Output`) or
    /// `DFT{ sum_m b_m(t) x^(m) }` (side `Input`, with the input's intersample factor), the
    /// fixed coefficient included, boundary (transient) terms excluded; by
    /// [`Self::leibniz_groups`], one FFT per power of `j w`.
    pub fn apply_operator(&self, side: Side, x: &[f64]) -> Result<Vec<Complex64>> {
        if x.len() != self.spectra.n {
            return Err(EstimatorError::LengthMismatch {
                u: x.len(),
                y: self.spectra.n,
            });
        }
        check_finite(if side == Side::Output { "y" } else { "u" }, x)?;
        let mut out = vec![Complex64::new(0.0, 0.0); self.spectra.bins.len()];
        for (power, g) in self.leibniz_groups(side).iter().enumerate() {
            if g.iter().all(|v| *v == 0.0) {
                continue;
            }
            let product: Vec<f64> = g.iter().zip(x).map(|(a, b)| a * b).collect();
            let dft = self.spectra.band_dft(&product, side);
            for ((o, d), s) in out.iter_mut().zip(&dft).zip(&self.spectra.jw) {
                *o += d * s.powu(power as u32);
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::LtvEstimator;

    /// The grouped operator against the direct one (`product_dft` of each coefficient's
    /// sampled derivatives, one FFT per coefficient and derivative): the same to 1e-12 of
    /// its size, both sides, orders 2 and 1, every free coefficient varying.
    #[test]
    fn the_grouped_operator_equals_the_direct_sum_over_coefficients() {
        let (n, ts) = (3000usize, 0.02);
        let u: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 * ts;
                (3.1 * t).sin() + 0.5 * (11.0 * t + 0.4).cos() + 0.2 * (0.7 * t).sin()
            })
            .collect();
        let y: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 * ts;
                0.8 * (3.1 * t - 0.3).sin() + 0.1 * (11.0 * t).cos() + 0.3 * (0.2 * t).cos()
            })
            .collect();
        let estimate = LtvEstimator::builder()
            .orders(2, 1)
            .fixed(Coefficient::b(0))
            .varying([
                Coefficient::a(0),
                Coefficient::a(1),
                Coefficient::a(2),
                Coefficient::b(1),
            ])
            .band_hz(0.1, 10.0)
            .length_scale_s(6.0)
            .prior_std(1.0)
            .iwls(0)
            .build()
            .unwrap()
            .fit(&u, &y, ts)
            .unwrap();
        for (side, top, x) in [(Side::Output, 2, &y), (Side::Input, 1, &u)] {
            let ours = estimate.apply_operator(side, x).unwrap();
            let mut direct = vec![Complex64::new(0.0, 0.0); ours.len()];
            for order in 0..=top {
                let c = Coefficient { side, order };
                let g = |d: usize| estimate.sampled_coefficient(c, d).unwrap();
                let part = estimate.spectra.product_dft(&g, x, order, side);
                for (d, p) in direct.iter_mut().zip(&part) {
                    *d += p;
                }
            }
            let size = direct.iter().fold(0.0f64, |m, v| m.max(v.norm()));
            let gap = direct
                .iter()
                .zip(&ours)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).norm()));
            assert!(gap <= 1e-12 * size, "{side:?}: gap {gap:e} of {size:e}");
        }
    }
}
