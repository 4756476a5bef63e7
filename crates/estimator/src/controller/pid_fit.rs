//! The digital PID's least squares at any filter corner from three Gram matrices per delay
//! (the corner's grid and golden search of [`super::estimate_digital_pid`]).
//!
//! With `alpha = exp(-2 pi f_c Ts)`, every column of the difference equation at bin `k` and
//! its left-hand side are `(1 - alpha) P_k + alpha Q_k`, since
//! `1 - alpha z^-1 = (1 - alpha) + alpha (1 - z^-1)`:
//!
//! ```text
//! column        P_k                       Q_k
//! p: D E        (1 - z^-1) E              (1 - z^-1)^2 E
//! i: Ts (1 - alpha z^-1) E      Ts E      Ts (1 - z^-1) E
//! d             (1 - z^-1)^2 E / Ts       0
//! boundary r    z^-r                      z^-r
//! D U           (1 - z^-1) U              (1 - z^-1)^2 U
//! ```
//!
//! (`E` delayed by `z^-delay`). So the normal matrix is
//! `(1 - alpha)^2 G_PP + alpha (1 - alpha) (G_PQ + G_QP) + alpha^2 G_QQ`, and the
//! right-hand side likewise: one pass over the bins per delay, then each corner costs its
//! `(6 + delay)`-unknown solve and the residual `||(D U - columns x) / D||` (a rational
//! function of `alpha` per bin, summed bin by bin). The weights `1 - alpha` and `alpha`
//! are both in `[0, 1]`: a corner near 0 Hz (`alpha` near 1) adds small terms instead of
//! cancelling large ones. The direct least squares of the built columns is the oracle
//! (`the_gram_fit_equals_the_direct_fit`).

use faer::Mat;
use faer::linalg::solvers::Solve;
use num_complex::Complex64;

use super::LoopSpectra;

/// Unknowns of one delay: 3 gains and `3 + delay` boundary terms.
fn unknowns(delay: usize) -> usize {
    6 + delay
}

/// The three Gram matrices and right-hand sides of one delay (row-major, `unknowns`
/// squared): `Re sum conj(P) P'`, `Re sum conj(P) Q' + conj(Q) P'`, `Re sum conj(Q) Q'`.
struct DelayGram {
    pp: Vec<f64>,
    pq: Vec<f64>,
    qq: Vec<f64>,
    rp: Vec<f64>,
    rpq: Vec<f64>,
    rq: Vec<f64>,
}

/// The Grams of delays 0 to 2 (see the module docs).
pub(super) struct PidGrams {
    delays: Vec<DelayGram>,
}

/// `P_k`, `Q_k` and the left-hand side's `(L0, L1)` of bin `index` at `delay`, into
/// `p` and `q` (length [`unknowns`]).
fn bin_terms(
    spectra: &LoopSpectra,
    index: usize,
    delay: usize,
    (p, q): (&mut [Complex64], &mut [Complex64]),
) -> (Complex64, Complex64) {
    let (ts, k) = (spectra.ts, spectra.bins[index]);
    let shift = &spectra.shifts[index];
    let one_z = Complex64::new(1.0, 0.0) - shift[1];
    let e = spectra.error[k] * shift[delay];
    let u = spectra.input[k];
    (p[0], q[0]) = (one_z * e, one_z * one_z * e);
    (p[1], q[1]) = (ts * e, ts * one_z * e);
    (p[2], q[2]) = (one_z * one_z * e / ts, Complex64::new(0.0, 0.0));
    for r in 0..3 + delay {
        (p[3 + r], q[3 + r]) = (shift[r], shift[r]);
    }
    (u * one_z, u * one_z * one_z)
}

impl PidGrams {
    /// One pass over the bins per delay.
    pub(super) fn new(spectra: &LoopSpectra) -> Self {
        let delays = (0..=2)
            .map(|delay| {
                let m = unknowns(delay);
                let mut g = DelayGram {
                    pp: vec![0.0; m * m],
                    pq: vec![0.0; m * m],
                    qq: vec![0.0; m * m],
                    rp: vec![0.0; m],
                    rpq: vec![0.0; m],
                    rq: vec![0.0; m],
                };
                let (mut p, mut q) = (vec![Complex64::default(); m], vec![Complex64::default(); m]);
                for index in 0..spectra.bins.len() {
                    let (l0, l1) = bin_terms(spectra, index, delay, (&mut p, &mut q));
                    let re = |a: Complex64, b: Complex64| a.re * b.re + a.im * b.im;
                    for i in 0..m {
                        for j in 0..m {
                            g.pp[i * m + j] += re(p[i], p[j]);
                            g.pq[i * m + j] += re(p[i], q[j]) + re(q[i], p[j]);
                            g.qq[i * m + j] += re(q[i], q[j]);
                        }
                        g.rp[i] += re(p[i], l0);
                        g.rpq[i] += re(p[i], l1) + re(q[i], l0);
                        g.rq[i] += re(q[i], l1);
                    }
                }
                g
            })
            .collect();
        Self { delays }
    }

    /// The gains and the relative residual `||U - C E - boundary / D|| / ||U||` of one
    /// corner and delay, as [`LoopSpectra`]'s direct fit gives them (to rounding).
    pub(super) fn fit(
        &self,
        spectra: &LoopSpectra,
        corner_hz: f64,
        delay: usize,
    ) -> Option<([f64; 3], f64)> {
        let alpha = (-2.0 * std::f64::consts::PI * corner_hz * spectra.ts).exp();
        let (b0, b1) = (1.0 - alpha, alpha);
        let (w_pp, w_pq, w_qq) = (b0 * b0, b0 * b1, b1 * b1);
        let g = &self.delays[delay];
        let m = unknowns(delay);
        let normal = |i: usize, j: usize| {
            let at = i * m + j;
            w_pp * g.pp[at] + w_pq * g.pq[at] + w_qq * g.qq[at]
        };
        let scale: Vec<f64> = (0..m)
            .map(|c| {
                let s = normal(c, c).sqrt();
                if s > 0.0 { 1.0 / s } else { 1.0 }
            })
            .collect();
        let scaled = Mat::from_fn(m, m, |i, j| scale[i] * normal(i, j) * scale[j]);
        let rhs = Mat::from_fn(m, 1, |i, _| {
            scale[i] * (w_pp * g.rp[i] + w_pq * g.rpq[i] + w_qq * g.rq[i])
        });
        let z = scaled.partial_piv_lu().solve(&rhs);
        let x: Vec<f64> = (0..m).map(|c| z[(c, 0)] * scale[c]).collect();
        if !x.iter().all(|v| v.is_finite()) {
            return None;
        }
        let one = Complex64::new(1.0, 0.0);
        let (mut p, mut q) = (vec![Complex64::default(); m], vec![Complex64::default(); m]);
        let squared: f64 = (0..spectra.bins.len())
            .map(|index| {
                let (l0, l1) = bin_terms(spectra, index, delay, (&mut p, &mut q));
                let z_inv = spectra.shifts[index][1];
                let den = (one - z_inv) * (one - alpha * z_inv);
                let (mut px, mut qx) = (Complex64::default(), Complex64::default());
                for c in 0..m {
                    px += p[c] * x[c];
                    qx += q[c] * x[c];
                }
                ((b0 * (l0 - px) + b1 * (l1 - qx)) / den).norm_sqr()
            })
            .sum();
        Some(([x[0], x[1], x[2]], squared.sqrt() / spectra.input_norm))
    }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::PI;

    use faer::Mat;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    use super::*;
    use crate::dense::column_scaled_least_squares;

    /// The oracle: the least squares of the PID's difference equation for one filter corner
    /// and delay from its columns built bin by bin (the fit before `PidGrams`):
    /// the gains and the relative residual `||U - C E - boundary / D|| / ||U||`, which is
    /// the equation's residual divided by `D = (1 - z^-1)(1 - alpha z^-1)` bin by bin.
    fn direct_fit(spectra: &LoopSpectra, corner_hz: f64, delay: usize) -> Option<([f64; 3], f64)> {
        let (ts, one) = (spectra.ts, Complex64::new(1.0, 0.0));
        let alpha = (-2.0 * PI * corner_hz * ts).exp();
        let unknowns = 6 + delay;
        // Per bin: D (the divisor of the residual), D U (left-hand side), the columns (one
        // flat buffer, `unknowns` per bin).
        let bins = spectra.bins.len();
        let (mut dens, mut lhs) = (Vec::with_capacity(bins), Vec::with_capacity(bins));
        let mut cols = Vec::with_capacity(bins * unknowns);
        for (k, shift) in spectra.bins.iter().zip(&spectra.shifts) {
            let z_inv = shift[1];
            let den = (one - z_inv) * (one - alpha * z_inv);
            let ek = spectra.error[*k] * shift[delay];
            cols.push(den * ek);
            cols.push(ts * (one - alpha * z_inv) * ek);
            cols.push((1.0 - alpha) / ts * (one - z_inv) * (one - z_inv) * ek);
            cols.extend_from_slice(&shift[..3 + delay]);
            dens.push(den);
            lhs.push(spectra.input[*k] * den);
        }
        let real = |v: Complex64, r: usize| if r.is_multiple_of(2) { v.re } else { v.im };
        let a = Mat::from_fn(2 * bins, unknowns, |r, c| {
            real(cols[(r / 2) * unknowns + c], r)
        });
        let b = Mat::from_fn(2 * bins, 1, |r, _| real(lhs[r / 2], r));
        let x = column_scaled_least_squares(&a, &b)?;
        let squared: f64 = (0..bins)
            .map(|i| {
                let row = &cols[i * unknowns..(i + 1) * unknowns];
                let model: Complex64 = row.iter().zip(&x).map(|(c, v)| c * v).sum();
                ((lhs[i] - model) / dens[i]).norm_sqr()
            })
            .sum();
        Some(([x[0], x[1], x[2]], squared.sqrt() / spectra.input_norm))
    }

    /// On a loop whose input is a digital PID's output plus noise (so every corner and delay
    /// leaves a residual), the Gram fit equals the direct fit over the corners of the grid's
    /// range and the three delays: to 1e-9 from 1 Hz up, and to 1e-5 at 0.1-0.3 Hz, where
    /// the gains run into the thousands and both normal equations are ill-conditioned (the
    /// grid never chooses there on this loop: the residual is 15-2000 times the best).
    #[test]
    fn the_gram_fit_equals_the_direct_fit() {
        let (n, ts) = (8000, 0.01);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let noise = Normal::new(0.0, 1.0).unwrap();
        let mut signal = |phase: f64, amplitude: f64, spread: f64| -> Vec<f64> {
            (0..n)
                .map(|i| {
                    amplitude * (2.0 * PI * 0.3 * i as f64 * ts - phase).sin()
                        + spread * noise.sample(&mut rng)
                })
                .collect()
        };
        let (r, y, jitter) = (
            signal(0.0, 1.0, 0.1),
            signal(0.4, 0.8, 0.2),
            signal(0.0, 0.0, 0.05),
        );
        // u = p e + i Ts sum e + d (e - e_prev) / Ts, filtered, plus noise.
        let (mut integral, mut filtered, mut previous) = (0.0, 0.0, 0.0);
        let u: Vec<f64> = (0..n)
            .map(|k| {
                let e = r[k] - y[k];
                integral += ts * e;
                filtered = 0.7 * filtered + 0.3 * (e - previous) / ts;
                previous = e;
                5.0 * e + 2.0 * integral + 0.1 * filtered + jitter[k]
            })
            .collect();
        let spectra = LoopSpectra::new(&r, &u, &y, ts, 50.0).unwrap();
        let grams = PidGrams::new(&spectra);
        let (mut low, mut high, mut best) = (0.0f64, 0.0f64, f64::INFINITY);
        for delay in 0..=2 {
            for corner in [0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 49.0] {
                let (gains, residual) = grams.fit(&spectra, corner, delay).unwrap();
                let (direct_gains, direct_residual) = direct_fit(&spectra, corner, delay).unwrap();
                let mut gap = (residual - direct_residual).abs() / direct_residual;
                for (a, b) in gains.iter().zip(&direct_gains) {
                    gap = gap.max((a - b).abs() / b.abs());
                }
                match corner < 1.0 {
                    true => low = low.max(gap),
                    false => high = high.max(gap),
                }
                best = best.min(direct_residual);
            }
        }
        println!(
            "Gram fit against direct: {high:.1e} from 1 Hz, {low:.1e} below; best residual {best:.3}"
        );
        assert!(high < 1e-9 && low < 1e-5, "{high} {low}");
    }
}
