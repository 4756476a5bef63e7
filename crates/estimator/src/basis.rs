//! Bases for the time-varying deviations of the coefficients.
//!
//! # Reduced-rank squared-exponential prior (Solin & Särkkä 2020)
//! On the padded interval `[-L', T + L']`, `2L = T + 2L'`, the Laplacian eigenfunctions
//!
//! ```text
//! phi_j(t) = sin(pi j (t + L') / (2L)) / sqrt(L),   w_j = pi j / (2L),   j = 1..J,
//! ```
//!
//! with independent weights `theta_j ~ N(0, S(w_j))`, `S(w) = s^2 sqrt(2 pi) l exp(-w^2 l^2 / 2)`
//! (the SE kernel's spectral density), approximate the SE kernel
//! `k(t, t') = s^2 exp(-(t - t')^2 / (2 l^2))` on the record. Defaults: `L' = 2 l` and the
//! smallest `J` with `w_J >= 4 / l`.
//!
//! # References
//! A. Solin, S. Särkkä, "Hilbert space methods for reduced-rank Gaussian process
//! regression", Statistics and Computing 30, 2020.

use std::f64::consts::PI;
use std::ops::Range;

use num_complex::Complex64;

/// The reduced-rank SE basis on a padded interval (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct HilbertSe {
    /// Length scale `l`, s.
    pub length_scale_s: f64,
    /// Padding `L'` beyond each end of the record, s.
    pub padding_s: f64,
    /// Half-width `L` of the padded interval, s.
    pub half_width_s: f64,
    /// Number of functions `J`.
    pub count: usize,
}

impl HilbertSe {
    /// The default rule: `L' = padding_factor * l` (default factor 2) and the smallest `J`
    /// with `pi J / (2L) >= cutoff / l` (default cutoff 4).
    pub fn new(record_s: f64, length_scale_s: f64, padding_factor: f64, cutoff: f64) -> Self {
        let padding_s = padding_factor * length_scale_s;
        let half_width_s = 0.5 * (record_s + 2.0 * padding_s);
        let count = ((cutoff / length_scale_s) * 2.0 * half_width_s / PI - 1e-9)
            .ceil()
            .max(1.0) as usize;
        Self {
            length_scale_s,
            padding_s,
            half_width_s,
            count,
        }
    }

    /// Same, with an explicit number of functions.
    pub fn with_count(mut self, count: usize) -> Self {
        self.count = count;
        self
    }

    /// Angular frequency `w_j = pi j / (2L)` of function `j` (0-based index, so `j + 1`).
    pub fn frequency(&self, j: usize) -> f64 {
        PI * (j + 1) as f64 / (2.0 * self.half_width_s)
    }

    /// The SE spectral density `S(w)` for unit prior std.
    pub fn spectral_density(&self, w: f64) -> f64 {
        let l = self.length_scale_s;
        (2.0 * PI).sqrt() * l * (-0.5 * w * w * l * l).exp()
    }

    /// The approximated kernel `sum_j S(w_j) phi_j(t) phi_j(t')` for unit prior std.
    pub fn approximate_kernel(&self, t: f64, t2: f64) -> f64 {
        (0..self.count)
            .map(|j| self.prior_variance(j, 1.0) * self.eval(j, t, 0) * self.eval(j, t2, 0))
            .sum()
    }
}

impl HilbertSe {
    /// Number of basis functions `J`.
    pub fn len(&self) -> usize {
        self.count
    }

    /// True when the basis has no function.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// The `derivative`-th time derivative of `phi_j` at `t` (seconds from the record start).
    pub fn eval(&self, j: usize, t: f64, derivative: usize) -> f64 {
        let w = self.frequency(j);
        let phase = w * (t + self.padding_s) + derivative as f64 * PI / 2.0;
        w.powi(derivative as i32) * phase.sin() / self.half_width_s.sqrt()
    }

    /// Prior variance of `theta_j` for a prior standard deviation `prior_std` of the
    /// deviation (in the coefficient's units).
    pub fn prior_variance(&self, j: usize, prior_std: f64) -> f64 {
        prior_std * prior_std * self.spectral_density(self.frequency(j))
    }

    /// `phi_j^(derivative)` at the sample times `n ts`, `n = 0..samples`, by phasor
    /// rotation re-anchored on the exact value every 256 samples (error ~1e-14).
    pub fn sample(&self, j: usize, derivative: usize, samples: usize, ts: f64) -> Vec<f64> {
        self.samples_of(j, derivative, 0..samples, ts).collect()
    }

    /// The values of [`Self::sample`] at the samples `range`, one by one, without the
    /// vector: the same numbers as the whole record's at those indices (the phasor is
    /// anchored on absolute indices), so a record can be evaluated block by block.
    pub(crate) fn samples_of(
        &self,
        j: usize,
        derivative: usize,
        range: Range<usize>,
        ts: f64,
    ) -> impl Iterator<Item = f64> {
        let w = self.frequency(j);
        let amplitude = w.powi(derivative as i32) / self.half_width_s.sqrt();
        let offset = w * self.padding_s + derivative as f64 * PI / 2.0;
        rotating_phasor(w, ts, offset, range).map(move |z| amplitude * z.im)
    }

    /// The phasor `exp(j theta_j(n ts))`, `theta_j(t) = w_j (t + L')`, at the sample times
    /// `n ts`, `n = 0..samples`, by the rotation of [`Self::sample`]. Every derivative of
    /// `phi_j` is one of its parts: `phi_j^(d) = w_j^d / sqrt(L) Im(j^d exp(j theta_j))`,
    /// i.e. `w_j^d / sqrt(L)` times `sin, cos, -sin, -cos` of `theta_j` for `d mod 4 = 0..3`.
    pub fn sample_phasor(&self, j: usize, samples: usize, ts: f64) -> Vec<Complex64> {
        self.phasor_samples(j, 0..samples, ts).collect()
    }

    /// The samples of [`Self::sample_phasor`] at the samples `range`, one by one (the same
    /// numbers as the whole record's, as in [`Self::samples_of`]).
    pub(crate) fn phasor_samples(
        &self,
        j: usize,
        range: Range<usize>,
        ts: f64,
    ) -> impl Iterator<Item = Complex64> {
        let w = self.frequency(j);
        rotating_phasor(w, ts, w * self.padding_s, range)
    }

    /// Which quadrature of `theta_j` the `derivative`-th derivative of `phi_j` is, and its
    /// factor: `phi_j^(d) = factor * sin(theta_j)` for even `d`, `factor * cos(theta_j)` for
    /// odd `d`, `factor = +- w_j^d / sqrt(L)` (`+` for `d mod 4` in `{0, 1}`): the one home
    /// of the parts of [`Self::sample_phasor`] that the modulated columns and the grouped
    /// operator take.
    pub(crate) fn derivative_part(&self, j: usize, derivative: usize) -> (Quadrature, f64) {
        let quadrature = if derivative.is_multiple_of(2) {
            Quadrature::Sine
        } else {
            Quadrature::Cosine
        };
        let sign = if derivative % 4 < 2 { 1.0 } else { -1.0 };
        let factor = sign * self.frequency(j).powi(derivative as i32) / self.half_width_s.sqrt();
        (quadrature, factor)
    }

    /// The DFT `sum_n phi_j(n ts) exp(-j 2 pi k n / N)` at the given bins, in closed form
    /// (two geometric series), equal to the FFT of the sampled function.
    pub fn sampled_dft(&self, j: usize, bins: &[usize], samples: usize, ts: f64) -> Vec<Complex64> {
        let w = self.frequency(j);
        let theta = w * ts;
        let c = w * self.padding_s;
        let n = samples as f64;
        let scale = 1.0 / self.half_width_s.sqrt();
        // G(a) = sum_{n<N} exp(j a n) = exp(j a (N-1)/2) sin(a N / 2) / sin(a / 2). With
        // a = +-theta - 2 pi k / N the numerator is (-1)^k sin(+-theta N / 2), and from one
        // bin to the next exp(j a (N-1)/2) and exp(j a / 2) turn by fixed phasors: each bin
        // costs a few complex products (re-anchored exactly every 64 bins).
        let (e_plus, e_minus) = (
            Complex64::from_polar(1.0, c),
            Complex64::from_polar(1.0, -c),
        );
        let anchor = |sign: f64, k: usize| -> (Complex64, Complex64) {
            let a = sign * theta - 2.0 * PI * k as f64 / n;
            (
                Complex64::from_polar(1.0, 0.5 * a * (n - 1.0)),
                Complex64::from_polar(1.0, 0.5 * a),
            )
        };
        let step_phase = Complex64::from_polar(1.0, -PI * (n - 1.0) / n);
        let step_half = Complex64::from_polar(1.0, -PI / n);
        let numerators = [(0.5 * theta * n).sin(), (-0.5 * theta * n).sin()];
        let mut state = [anchor(1.0, 0), anchor(-1.0, 0)];
        let mut previous: Option<usize> = None;
        let mut out = Vec::with_capacity(bins.len());
        for (i, k) in bins.iter().enumerate() {
            let consecutive = previous.is_some_and(|p| p + 1 == *k) && i % 64 != 0;
            for (side, sign) in [(0usize, 1.0), (1, -1.0)] {
                state[side] = if consecutive {
                    (state[side].0 * step_phase, state[side].1 * step_half)
                } else {
                    anchor(sign, *k)
                };
            }
            previous = Some(*k);
            let parity = if k % 2 == 0 { 1.0 } else { -1.0 };
            let g = |side: usize| -> Complex64 {
                let s = state[side].1.im;
                let ratio = if s.abs() < 1e-300 {
                    n
                } else {
                    parity * numerators[side] / s
                };
                state[side].0 * ratio
            };
            let plus = e_plus * g(0);
            let minus = e_minus * g(1);
            out.push((plus - minus) / Complex64::new(0.0, 2.0) * scale);
        }
        out
    }
}

/// The sine or the cosine of a basis function's phase (see [`HilbertSe::derivative_part`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Quadrature {
    /// `sin(theta_j)`, the imaginary part of the phasor.
    Sine,
    /// `cos(theta_j)`, its real part.
    Cosine,
}

/// `exp(j (w n ts + offset))` for `n = 0..samples`: a rotation by `exp(j w ts)` per sample,
/// re-anchored on the exact phase every [`PHASOR_ANCHOR`] samples (error ~1e-14), at the
/// samples `range`: a range that starts between anchors rolls on from the anchor before
/// it, so any range gives the whole record's numbers at its indices.
fn rotating_phasor(
    w: f64,
    ts: f64,
    offset: f64,
    range: Range<usize>,
) -> impl Iterator<Item = Complex64> {
    let step = Complex64::from_polar(1.0, w * ts);
    let mut z = Complex64::new(0.0, 0.0);
    let anchor = range.start - range.start % PHASOR_ANCHOR;
    (anchor..range.end)
        .map(move |n| {
            if n % PHASOR_ANCHOR == 0 {
                z = Complex64::from_polar(1.0, w * n as f64 * ts + offset);
            } else {
                z *= step;
            }
            z
        })
        .skip(range.start - anchor)
}

/// The samples between two exact anchors of a rotating phasor (`rotating_phasor`); a block
/// of a record that starts at a multiple of it starts on an anchor.
pub(crate) const PHASOR_ANCHOR: usize = 256;

/// The samples of one block when a record's basis sums are evaluated block by block (in
/// parallel, each block's sums in cache): a multiple of [`PHASOR_ANCHOR`].
pub(crate) const SAMPLE_BLOCK: usize = 16 * PHASOR_ANCHOR;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_rule_matches_the_design_note_for_the_pendulum() {
        let b = HilbertSe::new(400.0, 80.0, 2.0, 4.0);
        assert_eq!(b.count, 12); // pi J / 720 >= 0.05  =>  J = 12
        assert_eq!(b.half_width_s, 360.0);
    }

    #[test]
    fn reduced_rank_kernel_approximates_the_se_kernel_on_the_record() {
        // The reduced-rank basis is accurate enough when max |phi^T S phi - k| / s^2 <= 1e-3
        // over the record (docs/method.md, section 3).
        for (record, l) in [(400.0, 80.0), (200.0, 44.0), (200.0, 20.0)] {
            let b = HilbertSe::new(record, l, 2.0, 4.0);
            let mut worst = 0.0f64;
            for i in 0..=40 {
                for k in 0..=40 {
                    let (t, t2) = (record * i as f64 / 40.0, record * k as f64 / 40.0);
                    let exact = (-(t - t2) * (t - t2) / (2.0 * l * l)).exp();
                    worst = worst.max((b.approximate_kernel(t, t2) - exact).abs());
                }
            }
            assert!(
                worst <= 1e-3,
                "record {record}, l {l}: kernel error {worst}"
            );
        }
        // With the padding halved to L' = l the ends are visibly off (the note: 13 %).
        let b = HilbertSe::new(400.0, 80.0, 1.0, 4.0);
        assert!((b.approximate_kernel(0.0, 0.0) - 1.0).abs() > 0.05);
    }

    #[test]
    fn fast_sampling_and_closed_form_dft_match_the_direct_ones() {
        let b = HilbertSe::new(100.0, 20.0, 2.0, 4.0);
        let (n, ts) = (5000usize, 0.02);
        let plan = ltvid_signals::RealDft::new(n);
        let bins: Vec<usize> = (1..400).collect();
        for j in 0..b.len() {
            for d in 0..3 {
                let fast = b.sample(j, d, n, ts);
                for (i, v) in fast.iter().enumerate() {
                    assert!((v - b.eval(j, i as f64 * ts, d)).abs() < 1e-12 * (1.0 + v.abs()));
                }
            }
            let samples = b.sample(j, 0, n, ts);
            let fft = plan.forward(&samples);
            let closed = b.sampled_dft(j, &bins, n, ts);
            for (k, c) in bins.iter().zip(&closed) {
                assert!((fft[*k] - c).norm() < 1e-9, "j {j} bin {k}");
            }
        }
    }

    #[test]
    fn derivatives_are_analytic() {
        let b = HilbertSe::new(100.0, 20.0, 2.0, 4.0);
        let h = 1e-4;
        for j in 0..b.len() {
            for d in 0..3 {
                let fd = (b.eval(j, 37.0 + h, d) - b.eval(j, 37.0 - h, d)) / (2.0 * h);
                assert!((fd - b.eval(j, 37.0, d + 1)).abs() < 1e-7);
            }
        }
    }

    /// A range of samples gives the whole record's numbers at its indices, to the bit, from
    /// an anchor, between anchors and up to the end: what evaluating a record block by block
    /// rests on.
    #[test]
    fn a_range_of_samples_is_the_records_samples_to_the_bit() {
        let basis = HilbertSe::new(100.0, 20.0, 2.0, 4.0);
        let (n, ts) = (10_000, 0.01);
        for j in [0, 3] {
            let whole = basis.sample(j, 1, n, ts);
            let phasor = basis.sample_phasor(j, n, ts);
            for range in [0..n, 256..4352, 300..1000, 9_999..n, 5_000..5_000] {
                let part: Vec<f64> = basis.samples_of(j, 1, range.clone(), ts).collect();
                assert_eq!(part, whole[range.clone()], "function {j}, {range:?}");
                let part: Vec<Complex64> = basis.phasor_samples(j, range.clone(), ts).collect();
                assert_eq!(part, phasor[range.clone()], "function {j}, {range:?}");
            }
        }
    }
}
