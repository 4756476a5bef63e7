//! The signals of a record on the band: band DFTs, the input's intersample factor and the
//! adjoint-Leibniz product DFTs shared by all columns.

use std::f64::consts::PI;

use num_complex::Complex64;
use rayon::prelude::*;

use ltvid_signals::{RealDft, band_bins};

use crate::builder::Intersample;
use crate::error::Result;
use crate::model::Side;

/// The signals of a record on the band, shared by all columns.
pub(crate) struct Spectra {
    pub n: usize,
    pub ts: f64,
    pub bins: Vec<usize>,
    /// `j w_k` on the band.
    pub jw: Vec<Complex64>,
    /// ZOH factor of the input on the band (ones when band-limited).
    pub input_factor: Vec<Complex64>,
    pub plan: RealDft,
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
            bins,
            jw,
            input_factor,
            plan: RealDft::cached(n),
        })
    }

    /// DFT of `x` on the band, times the input factor for the input side.
    pub(crate) fn band_dft(&self, x: &[f64], side: Side) -> Vec<Complex64> {
        let full = self.plan.forward(x);
        self.bins
            .iter()
            .enumerate()
            .map(|(i, k)| match side {
                Side::Output => full[*k],
                Side::Input => full[*k] * self.input_factor[i],
            })
            .collect()
    }

    /// `DFT{ g(t) x^(n)(t) }` on the band, without its transient, for a smooth `g` given by
    /// its sampled derivatives `g(i)`: the adjoint Leibniz identity
    /// `g x^(n) = sum_i (-1)^i C(n,i) d^{n-i}/dt^{n-i} [g^(i) x]`.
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
        (0..self.bins.len())
            .map(|k| {
                let mut acc = Complex64::new(0.0, 0.0);
                for (i, term) in terms.iter().enumerate() {
                    let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
                    acc +=
                        term[k] * (sign * binomial(order, i)) * self.jw[k].powu((order - i) as u32);
                }
                acc
            })
            .collect()
    }
}

/// The binomial coefficient `C(n, k)` as a float (the adjoint Leibniz weights).
pub fn binomial(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}
