//! The modulated spectra by shifting one set of moment spectra (a child of `spectra`):
//! `TERMS` FFTs per signal instead of one or two per basis function.
//!
//! # The identity
//! With `theta_j(n) = phi_j + 2 pi nu_j n / N` (`nu_j = w_j T / (2 pi)` bins,
//! `phi_j = w_j L'`), the DFT of `x e^{+- j theta_j}` at bin `k` is `e^{+- j phi_j}
//! Z(k -+ nu_j)`, with `Z(kappa) = sum_n x_n exp(-j 2 pi kappa n / N)` the DTFT of `x` at a
//! fractional bin. Write `kappa = m + r`, `m` the nearest integer, `|r| <= 1/2`, and
//! `n / N = 1/2 + c_n` with `|c_n| <= 1/2`; then
//!
//! ```text
//! Z(m + r) = e^{-j pi r} sum_p (-j 2 pi r)^p / p! W_p(m),   W_p = DFT{ x c^p },
//! ```
//!
//! the Taylor series of `exp(-j 2 pi r c_n)`, whose argument is at most `pi / 2`: after
//! `TERMS = 20` terms the tail is below `(pi/2)^20 / 20! < 4e-15` of `sum |x_n|`. So the
//! `TERMS` moment spectra `W_p`, each one FFT, give every basis function's sine and cosine
//! parts on the band by a 20-term sum per bin (Anderson & Dahleh's Taylor route to the
//! DFT at off-grid frequencies). The shifted columns equal the direct FFTs to 1e-12 of
//! each column's size (`shifted_columns_equal_the_direct_ones`, below).
//!
//! # Reference
//! C. Anderson, M. D. Dahleh, "Rapid computation of the discrete Fourier transform",
//! SIAM Journal on Scientific Computing 17(4), 1996.

use std::f64::consts::PI;

use num_complex::Complex64;
use rayon::prelude::*;

use ltvid_signals::BandDft;

use super::{ModulatedSpectra, Spectra};
use crate::basis::HilbertSe;
use crate::model::Side;

/// Terms of the Taylor series (see the module docs).
pub(super) const TERMS: usize = 20;

/// Which way the modulated spectra are computed; both give the same columns to 1e-12.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Route {
    /// One FFT of `x sin theta_j` (and one of `x cos theta_j`) per basis function.
    Direct,
    /// `TERMS` moment FFTs of `x`, shifted per function (the module docs).
    Shifted,
}

impl Route {
    /// The cheaper route for `functions` basis functions of which each needs `transforms`
    /// direct FFTs (1 or 2) of `n` samples, and `bins` band bins: a direct FFT costs about
    /// `2.5 n log2 n` flops, the shifted route `TERMS` FFTs plus `2 TERMS` complex products
    /// (8 flops) per function and bin. The shifted route is taken only when it is at least
    /// twice cheaper, so short records and small bases keep their direct FFTs.
    pub(crate) fn cheaper(n: usize, bins: usize, functions: usize, transforms: usize) -> Self {
        let fft = 2.5 * n as f64 * (n.max(2) as f64).log2();
        let direct = (functions * transforms) as f64 * fft;
        let shifted = TERMS as f64 * fft + (functions * bins * 2 * TERMS * 8) as f64;
        if 2.0 * shifted <= direct {
            Route::Shifted
        } else {
            Route::Direct
        }
    }
}

/// The moment spectra `W_p(m)`, `p < TERMS`, at the integer bins `m = first..` (negative
/// and beyond Nyquist ones by the symmetry of a real signal's DFT), `TERMS` values per bin.
struct Moments {
    first: isize,
    values: Vec<Complex64>,
}

impl Moments {
    /// The `TERMS` moments at bin `m`.
    fn at(&self, m: isize) -> &[Complex64] {
        let start = (m - self.first) as usize * TERMS;
        &self.values[start..start + TERMS]
    }
}

impl Spectra {
    /// The moment spectra of `x` on the bins `first..=last`, two moments a transform
    /// (`BandDft::forward_pair_with`).
    fn moments(&self, x: &[f64], first: isize, last: isize) -> Moments {
        let n = self.n;
        let plan = BandDft::cached(n, first..=last);
        let orders: Vec<usize> = (0..TERMS).collect();
        let pairs: Vec<[Vec<Complex64>; 2]> = orders
            .par_chunks(2)
            .map_init(
                || plan.workspace(),
                |workspace, pair| {
                    let (p, q) = (pair[0] as i32, pair.get(1).map(|q| *q as i32));
                    let samples = x.iter().enumerate().map(|(i, v)| {
                        let centred = i as f64 / n as f64 - 0.5;
                        let second = q.map_or(0.0, |q| v * centred.powi(q));
                        (v * centred.powi(p), second)
                    });
                    plan.forward_pair_with(samples, workspace)
                },
            )
            .collect();
        let per_term: Vec<Vec<Complex64>> = pairs.into_iter().flatten().take(TERMS).collect();
        let count = (last - first + 1) as usize;
        let mut values = vec![Complex64::new(0.0, 0.0); count * TERMS];
        for (p, term) in per_term.iter().enumerate() {
            for (i, v) in term.iter().enumerate() {
                values[i * TERMS + p] = *v;
            }
        }
        Moments { first, values }
    }

    /// [`ModulatedSpectra`] by the shifted moments (the module docs): the same parts as the
    /// direct FFTs.
    pub(super) fn modulated_shifted(
        &self,
        basis: &HilbertSe,
        x: &[f64],
        with_cosine: bool,
        side: Side,
    ) -> ModulatedSpectra {
        let record_s = self.n as f64 * self.ts;
        let shift = |j: usize| basis.frequency(j) * record_s / (2.0 * PI);
        let widest = (0..basis.len())
            .map(|j| shift(j).round() as isize)
            .max()
            .unwrap_or(0);
        let (lowest, highest) = match (self.bins.first(), self.bins.last()) {
            (Some(lo), Some(hi)) => (*lo as isize, *hi as isize),
            _ => (0, 0),
        };
        let moments = self.moments(x, lowest - widest, highest + widest);
        let parts: Vec<(Vec<Complex64>, Vec<Complex64>)> = (0..basis.len())
            .into_par_iter()
            .map(|j| {
                let nu = shift(j);
                let whole = nu.round();
                let r = nu - whole;
                // a_p = e^{j phi} e^{j pi r} (j 2 pi r)^p / p!; the other side's is conj(a_p).
                let mut a = [Complex64::new(0.0, 0.0); TERMS];
                a[0] = Complex64::from_polar(1.0, basis.frequency(j) * basis.padding_s + PI * r);
                for p in 1..TERMS {
                    a[p] = a[p - 1] * Complex64::new(0.0, 2.0 * PI * r / p as f64);
                }
                let b: Vec<Complex64> = a.iter().map(|v| v.conj()).collect();
                let whole = whole as isize;
                let mut sine = Vec::with_capacity(self.bins.len());
                let mut cosine = Vec::with_capacity(if with_cosine { self.bins.len() } else { 0 });
                for (i, k) in self.bins.iter().enumerate() {
                    let k = *k as isize;
                    let dot = |w: &[Complex64], c: &[Complex64]| -> Complex64 {
                        w.iter().zip(c).map(|(w, c)| w * c).sum()
                    };
                    let plus = dot(moments.at(k - whole), &a);
                    let minus = dot(moments.at(k + whole), &b);
                    let factor = match side {
                        Side::Output => Complex64::new(1.0, 0.0),
                        Side::Input => self.input_factor[i],
                    };
                    sine.push((plus - minus) * Complex64::new(0.0, -0.5) * factor);
                    if with_cosine {
                        cosine.push((plus + minus) * 0.5 * factor);
                    }
                }
                (sine, cosine)
            })
            .collect();
        let (sine, cosine): (Vec<_>, Vec<_>) = parts.into_iter().unzip();
        ModulatedSpectra {
            sine,
            cosine: if with_cosine { cosine } else { Vec::new() },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::settings::Intersample;

    /// The shifted moments (`spectra/shifted.rs`) against the direct FFTs: every basis
    /// function's sine and cosine parts the same to 1e-12 of the part's size, on both sides,
    /// for bands that reach bin 0's and Nyquist's mirrors (negative and beyond-Nyquist
    /// shifts), an odd length, and a record of 2^20 samples (the Taylor tail grows with
    /// `sum |x_n|`, i.e. with `sqrt(N)` against a part's size).
    #[test]
    fn shifted_columns_equal_the_direct_ones() {
        let cases: [(usize, f64, [f64; 2], f64); 4] = [
            (4000, 0.01, [0.05, 10.0], 8.0),
            (4001, 0.01, [0.03, 49.99], 4.0),
            (6000, 0.01, [45.0, 49.99], 2.0),
            (1 << 20, 0.001, [0.01, 4.0], 60.0),
        ];
        for (n, ts, band, length_scale) in cases {
            let basis = HilbertSe::new(n as f64 * ts, length_scale, 2.0, 4.0);
            let x: Vec<f64> = (0..n)
                .map(|i| {
                    let t = i as f64 * ts;
                    (1.3 * t).sin()
                        + 0.4 * (7.1 * t + 0.2).cos()
                        + 0.2 * (301.0 * t).sin()
                        + 0.05 * t
                })
                .collect();
            let spectra = Spectra::new(n, ts, band, Intersample::Zoh).unwrap();
            for side in [Side::Output, Side::Input] {
                let direct = spectra.modulated_by(Route::Direct, &basis, &x, true, side);
                let shifted = spectra.modulated_by(Route::Shifted, &basis, &x, true, side);
                let pairs = [
                    (&direct.sine, &shifted.sine),
                    (&direct.cosine, &shifted.cosine),
                ];
                for (quadrature, (ours, theirs)) in pairs.into_iter().enumerate() {
                    assert_eq!(ours.len(), basis.len());
                    for (j, (a, b)) in ours.iter().zip(theirs.iter()).enumerate() {
                        let size = a.iter().fold(0.0f64, |m, v| m.max(v.norm()));
                        let gap = a
                            .iter()
                            .zip(b)
                            .fold(0.0f64, |m, (p, q)| m.max((p - q).norm()));
                        assert!(
                            gap <= 1e-12 * size,
                            "n {n}, band {band:?}, {side:?}, part {quadrature}, function {j}: \
                             gap {gap:e} of {size:e}"
                        );
                    }
                }
            }
        }
    }

    /// The route rule: the pendulum record (40 000 samples, 12 functions, 1597 bins) keeps
    /// its direct FFTs; a record of 10^7 samples with 175 functions on 39 990 bins takes
    /// the shifted moments (20 FFTs instead of 175).
    #[test]
    fn long_records_with_many_functions_take_the_shifted_route() {
        assert_eq!(Route::cheaper(40_000, 1597, 12, 1), Route::Direct);
        assert_eq!(Route::cheaper(10_000_000, 39_990, 175, 1), Route::Shifted);
        assert_eq!(Route::cheaper(10_000_000, 4_990_000, 175, 1), Route::Direct);
    }
}
