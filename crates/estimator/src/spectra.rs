//! The signals of a record on the band: band DFTs, the input's intersample factor and the
//! adjoint-Leibniz product DFTs shared by all columns.

use std::f64::consts::PI;

use num_complex::Complex64;
use rayon::prelude::*;

use ltvid_signals::{BandDft, band_bins};

use crate::basis::{HilbertSe, Quadrature};
use crate::error::Result;
use crate::model::Side;
use crate::settings::Intersample;

mod shifted;

use shifted::Route;

/// The signals of a record on the band, shared by all columns.
pub(crate) struct Spectra {
    pub n: usize,
    pub ts: f64,
    pub bins: Vec<usize>,
    /// `j w_k` on the band.
    pub jw: Vec<Complex64>,
    /// ZOH factor of the input on the band (ones when band-limited).
    pub input_factor: Vec<Complex64>,
    /// The DFT on the band's bins (`ltvid_signals::BandDft`: the chirp-z route on a
    /// length with a large prime factor, the whole transform otherwise).
    pub band: BandDft,
}

impl Spectra {
    pub(crate) fn new(
        n: usize,
        ts: f64,
        band_hz: [f64; 2],
        intersample: Intersample,
    ) -> Result<Self> {
        let band = band_bins(n, ts, band_hz)?;
        let bins: Vec<usize> = band.collect();
        let t_total = n as f64 * ts;
        let jw: Vec<Complex64> = bins
            .iter()
            .map(|k| Complex64::new(0.0, 2.0 * PI * *k as f64 / t_total))
            .collect();
        let input_factor = jw
            .iter()
            .map(|s| match intersample {
                Intersample::BandLimited => Complex64::new(1.0, 0.0),
                Intersample::Zoh => (Complex64::new(1.0, 0.0) - (-s * ts).exp()) / (s * ts),
            })
            .collect();
        Ok(Self {
            n,
            ts,
            jw,
            input_factor,
            band: BandDft::cached(n, band_range(&bins)),
            bins,
        })
    }

    /// DFT of `x` on the band, times the input factor for the input side.
    pub(crate) fn band_dft(&self, x: &[f64], side: Side) -> Vec<Complex64> {
        self.on_side(self.band.forward(x), side)
    }

    /// The band's values `values` (one a bin), times the input factor on the input side.
    fn on_side(&self, mut values: Vec<Complex64>, side: Side) -> Vec<Complex64> {
        if side == Side::Input {
            values
                .iter_mut()
                .zip(&self.input_factor)
                .for_each(|(v, f)| *v *= f);
        }
        values
    }

    /// `DFT{ g(t) x^(n)(t) }` on the band, without its transient, for a smooth `g` given by
    /// its sampled derivatives `g(i)`: the adjoint Leibniz identity
    /// `g x^(n) = sum_i (-1)^i C(n,i) d^{n-i}/dt^{n-i} [g^(i) x]`, one FFT per order: the
    /// direct form, the oracle of the modulated columns and of the grouped operator.
    #[cfg(test)]
    pub(crate) fn product_dft(
        &self,
        g: &(dyn Fn(usize) -> Vec<f64> + Sync),
        x: &[f64],
        order: usize,
        side: Side,
    ) -> Vec<Complex64> {
        let terms: Vec<Vec<Complex64>> = (0..=order)
            .into_par_iter()
            .map(|i| {
                let product: Vec<f64> = g(i).iter().zip(x).map(|(a, b)| a * b).collect();
                self.band_dft(&product, side)
            })
            .collect();
        let weights = adjoint_leibniz_weights(order, &self.jw);
        (0..self.bins.len())
            .map(|k| {
                terms
                    .iter()
                    .zip(&weights)
                    .map(|(term, w)| term[k] * w[k])
                    .sum()
            })
            .collect()
    }
}

/// The band DFTs of one signal `x` modulated by every basis function's phase
/// `theta_j(t) = w_j (t + L')`: `S_j = DFT{x sin theta_j}` and, when a derivative order of 1
/// or more needs it, `C_j = DFT{x cos theta_j}` (times the input factor on the input side).
/// Since `phi_j^(i) = w_j^i / sqrt(L) sin(theta_j + i pi / 2)`,
/// `DFT{phi_j^(i) x} = w_j^i / sqrt(L) [S_j, C_j, -S_j, -C_j][i mod 4]`: one or two FFTs per
/// basis function serve every derivative order and every varying coefficient of one side,
/// where [`Spectra::product_dft`] costs one FFT per order and coefficient (it stays the
/// oracle of the columns, and the operator of a sampled `g`).
pub(crate) struct ModulatedSpectra {
    sine: Vec<Vec<Complex64>>,
    /// Empty when the highest order is 0.
    cosine: Vec<Vec<Complex64>>,
}

impl Spectra {
    /// [`ModulatedSpectra`] of `x` for every function of `basis`, up to derivative order
    /// `highest_order`, by the cheaper of the direct FFTs and the shifted moments
    /// (`spectra/shifted.rs`; the same columns to 1e-12).
    pub(crate) fn modulated(
        &self,
        basis: &HilbertSe,
        x: &[f64],
        highest_order: usize,
        side: Side,
    ) -> ModulatedSpectra {
        let with_cosine = highest_order >= 1;
        let transforms = if with_cosine { 2 } else { 1 };
        let route = Route::cheaper(self.n, self.bins.len(), basis.len(), transforms);
        self.modulated_by(route, basis, x, with_cosine, side)
    }

    /// [`ModulatedSpectra`] by the given route.
    fn modulated_by(
        &self,
        route: Route,
        basis: &HilbertSe,
        x: &[f64],
        with_cosine: bool,
        side: Side,
    ) -> ModulatedSpectra {
        if route == Route::Shifted {
            return self.modulated_shifted(basis, x, with_cosine, side);
        }
        // Each transform takes two of the real signals `x sin theta_j`, `x cos theta_j`
        // (`BandDft::forward_pair_with`: one chirp-z transform for both), and each worker
        // reuses its buffers (on a long record a buffer allocated per transform costs its
        // page faults every time).
        let parts: Vec<(usize, bool)> = (0..basis.len())
            .flat_map(|j| [(j, false), (j, true)])
            .filter(|(_, cosine)| with_cosine || !cosine)
            .collect();
        let transformed: Vec<[Vec<Complex64>; 2]> = parts
            .par_chunks(2)
            .map_init(
                || self.band.workspace(),
                |workspace, chunk| {
                    let part = |(j, cosine): (usize, bool)| {
                        basis
                            .phasor_samples(j, 0..self.n, self.ts)
                            .map(move |z| if cosine { z.re } else { z.im })
                    };
                    let first = part(chunk[0]);
                    match chunk.get(1).map(|c| part(*c)) {
                        Some(second) => {
                            let samples =
                                first.zip(second).zip(x).map(|((a, b), v)| (a * v, b * v));
                            let [a, b] = self.band.forward_pair_with(samples, workspace);
                            [self.on_side(a, side), self.on_side(b, side)]
                        }
                        // A lone part (an odd count): no second signal to transform.
                        None => {
                            let samples = first.zip(x).map(|(a, v)| a * v);
                            let a = self.band.forward_with(samples, workspace);
                            [self.on_side(a, side), Vec::new()]
                        }
                    }
                },
            )
            .collect();
        let mut sine = Vec::with_capacity(basis.len());
        let mut cosine = Vec::with_capacity(if with_cosine { basis.len() } else { 0 });
        for ((_, is_cosine), values) in parts.iter().zip(transformed.into_iter().flatten()) {
            match is_cosine {
                true => cosine.push(values),
                false => sine.push(values),
            }
        }
        ModulatedSpectra { sine, cosine }
    }
}

impl ModulatedSpectra {
    /// `DFT{phi_j x^(n)}` on the band (transients aside) by the adjoint Leibniz identity,
    /// `sum_i weights[i] DFT{phi_j^(i) x}`, with `weights` the
    /// [`adjoint_leibniz_weights`] of order `n = weights.len() - 1`.
    ///
    /// # Panics
    /// If `n >= 1` and the cosine parts were not computed (a programmer error).
    pub(crate) fn deviation_column(
        &self,
        basis: &HilbertSe,
        j: usize,
        weights: &[Vec<Complex64>],
    ) -> Vec<Complex64> {
        let terms: Vec<(&[Complex64], f64)> = (0..weights.len())
            .map(|i| {
                let (quadrature, factor) = basis.derivative_part(j, i);
                let part: &[Complex64] = match quadrature {
                    Quadrature::Sine => &self.sine[j],
                    Quadrature::Cosine => &self.cosine[j],
                };
                (part, factor)
            })
            .collect();
        (0..self.sine[j].len())
            .map(|k| {
                terms
                    .iter()
                    .zip(weights)
                    .map(|((part, factor), weight)| part[k] * (weight[k] * *factor))
                    .sum()
            })
            .collect()
    }
}

/// The binomial coefficient `C(n, k)` as a float (the adjoint Leibniz weights).
/// The band's bins as a range (bin 0 alone for an empty band).
fn band_range(bins: &[usize]) -> std::ops::RangeInclusive<isize> {
    match (bins.first(), bins.last()) {
        (Some(lo), Some(hi)) => *lo as isize..=*hi as isize,
        _ => 0..=0,
    }
}

pub(crate) fn binomial(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

/// The adjoint-Leibniz weight `(-1)^i C(n, i)` of `g^(i) x` in `g x^(n) = sum_i (-1)^i
/// C(n, i) (g^(i) x)^(n - i)` (Leibniz's rule turned inside out); the one home of the sign,
/// used by the columns ([`adjoint_leibniz_weights`]), by GTLS's frozen symbols and by the
/// estimate's operator grouped by power (`estimate/operator.rs`).
pub(crate) fn adjoint_leibniz_weight(order: usize, i: usize) -> f64 {
    let sign = if i.is_multiple_of(2) { 1.0 } else { -1.0 };
    sign * binomial(order, i)
}

/// The adjoint-Leibniz operator of one order: `g x^(n) = sum_i w_i(jw) * DFT{g^(i) x}` on
/// the band (transients aside) with `w_i(jw) = (-1)^i C(n, i) (jw)^(n-i)`, for `i = 0..=n`.
/// Returns `w_i` at each `jw` (`[i][bin]`). The estimator's varying columns and the
/// frequency-domain simulation of `ltvid-analysis` both apply the operator through this.
pub fn adjoint_leibniz_weights(order: usize, jw: &[Complex64]) -> Vec<Vec<Complex64>> {
    (0..=order)
        .map(|i| {
            let weight = adjoint_leibniz_weight(order, i);
            jw.iter()
                .map(|s| s.powu((order - i) as u32) * weight)
                .collect()
        })
        .collect()
}

/// The transient column `(jw / w_top)^r` on the band (`w_top` the band's top frequency).
pub(crate) fn transient_column(spectra: &Spectra, r: usize) -> Vec<Complex64> {
    let w_top = spectra.jw.last().map_or(1.0, |s| s.im);
    spectra
        .jw
        .iter()
        .map(|s| (s / w_top).powu(r as u32))
        .collect()
}

/// The smooth term's column of basis function `j`: `-DFT{phi_j}` on the band (the smooth
/// term enters the equation error with a minus sign).
pub(crate) fn smooth_column(spectra: &Spectra, basis: &HilbertSe, j: usize) -> Vec<Complex64> {
    basis
        .sampled_dft(j, &spectra.bins, spectra.n, spectra.ts)
        .into_iter()
        .map(|v| -v)
        .collect()
}

/// Modulator `m` of a tone at `t` over a record of `record_s`: the Legendre polynomial
/// `P_m(2 t / T - 1)`, times `cos` or `sin` of `2 pi f t`.
pub(crate) fn tone_value(t: f64, record_s: f64, hz: f64, m: usize, sine: bool) -> f64 {
    let x = 2.0 * t / record_s - 1.0;
    let (mut p0, mut p1) = (1.0, x);
    let legendre = match m {
        0 => 1.0,
        _ => {
            for k in 1..m {
                let k = k as f64;
                let p2 = ((2.0 * k + 1.0) * x * p1 - k * p0) / (k + 1.0);
                p0 = p1;
                p1 = p2;
            }
            p1
        }
    };
    let phase = 2.0 * PI * hz * t;
    legendre * if sine { phase.sin() } else { phase.cos() }
}

/// A tone's column: `-DFT{P_m(2t/T - 1) cos|sin(2 pi f t)}` on the band (it enters the
/// equation error as the smooth term does).
pub(crate) fn tone_column(spectra: &Spectra, hz: f64, m: usize, sine: bool) -> Vec<Complex64> {
    let record_s = spectra.n as f64 * spectra.ts;
    let g: Vec<f64> = (0..spectra.n)
        .map(|i| tone_value(i as f64 * spectra.ts, record_s, hz, m, sine))
        .collect();
    spectra
        .band_dft(&g, Side::Output)
        .into_iter()
        .map(|v| -v)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `DFT{ g x^(n) }` by the adjoint-Leibniz columns against a naive `O(N^2)` DFT of the
    /// product of the sampled `g` and the analytic `x^(n)`, for signals periodic in the
    /// record (no transient), orders 0-3.
    #[test]
    fn product_dft_equals_the_naive_dft_of_the_product() {
        let (n, ts) = (240, 0.05);
        let t_total = n as f64 * ts;
        let w = |m: f64| 2.0 * PI * m / t_total;
        // x = cos(w7 t + 0.3) + 0.5 sin(w19 t); g = 2 + 0.4 cos(w2 t) - 0.3 sin(w3 t).
        let x_derivative = |order: u32, t: f64| {
            let d = |a: f64, w: f64, phase: f64| {
                a * w.powi(order as i32) * (w * t + phase + order as f64 * PI / 2.0).cos()
            };
            d(1.0, w(7.0), 0.3) + d(0.5, w(19.0), -PI / 2.0)
        };
        let g_derivative = |order: usize, t: f64| {
            let d = |a: f64, w: f64, phase: f64| {
                a * w.powi(order as i32) * (w * t + phase + order as f64 * PI / 2.0).cos()
            };
            let constant = if order == 0 { 2.0 } else { 0.0 };
            constant + d(0.4, w(2.0), 0.0) + d(-0.3, w(3.0), -PI / 2.0)
        };
        let spectra = Spectra::new(n, ts, [0.1, 9.0], Intersample::BandLimited).unwrap();
        let x: Vec<f64> = (0..n).map(|i| x_derivative(0, i as f64 * ts)).collect();
        let g = |i: usize| -> Vec<f64> { (0..n).map(|s| g_derivative(i, s as f64 * ts)).collect() };
        for order in 0..=3usize {
            let ours = spectra.product_dft(&g, &x, order, Side::Output);
            let mut largest = 0.0f64;
            let naive: Vec<Complex64> = spectra
                .bins
                .iter()
                .map(|k| {
                    (0..n)
                        .map(|s| {
                            let t = s as f64 * ts;
                            let v = g_derivative(0, t) * x_derivative(order as u32, t);
                            Complex64::from_polar(v, -2.0 * PI * (*k * s) as f64 / n as f64)
                        })
                        .sum()
                })
                .collect();
            for z in &naive {
                largest = largest.max(z.norm());
            }
            for (k, (a, b)) in ours.iter().zip(&naive).enumerate() {
                assert!(
                    (a - b).norm() <= 1e-9 * largest,
                    "order {order}, bin {}: {a} vs naive {b}",
                    spectra.bins[k]
                );
            }
        }
    }

    /// The modulated columns (two FFTs per function and side) against the direct ones
    /// (one FFT of `phi_j^(i) x` per order, [`Spectra::product_dft`]): the same to 1e-12
    /// of each column's size, orders 0-3, both sides, the held input's factor included.
    #[test]
    fn modulated_columns_equal_the_direct_product_dfts() {
        let (n, ts) = (4000usize, 0.01);
        let basis = HilbertSe::new(n as f64 * ts, 8.0, 2.0, 4.0);
        // A broadband signal that is not periodic in the record (a transient-like end).
        let x: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 * ts;
                (1.3 * t).sin() + 0.4 * (7.1 * t + 0.2).cos() + 0.05 * t
            })
            .collect();
        let spectra = Spectra::new(n, ts, [0.05, 10.0], Intersample::Zoh).unwrap();
        for side in [Side::Output, Side::Input] {
            let modulated = spectra.modulated(&basis, &x, 3, side);
            for order in 0..=3usize {
                let weights = adjoint_leibniz_weights(order, &spectra.jw);
                for j in 0..basis.len() {
                    let g = |i: usize| basis.sample(j, i, n, ts);
                    let direct = spectra.product_dft(&g, &x, order, side);
                    let ours = modulated.deviation_column(&basis, j, &weights);
                    let size = direct.iter().fold(0.0f64, |m, v| m.max(v.norm()));
                    let gap = direct
                        .iter()
                        .zip(&ours)
                        .fold(0.0f64, |m, (a, b)| m.max((a - b).norm()));
                    assert!(
                        gap <= 1e-12 * size,
                        "{side:?} order {order} function {j}: gap {gap:e} of {size:e}"
                    );
                }
            }
        }
    }
}
