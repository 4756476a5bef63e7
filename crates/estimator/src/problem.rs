//! The layout of the linear problem: what each unknown is, the complex columns on the
//! band (the adjoint-Leibniz product DFTs of the varying coefficients, the transient and
//! smooth columns of `spectra.rs`), the residual, and the coefficient trajectories that
//! the passes' convergence tests compare. The columns are assembled from the problem's two
//! sides in `problem/assembly.rs`.

mod assembly;

pub(crate) use assembly::OutputSide;

use num_complex::Complex64;
use rayon::prelude::*;

use crate::basis::HilbertSe;
use crate::model::Side;
use crate::settings::{Settings, TONE_MODULATORS};
use crate::spectra::Spectra;

/// What one unknown of the linear problem is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Unknown {
    /// The constant part `alpha` of free coefficient `c` (index into `free`).
    Constant(usize),
    /// Weight `theta_j` of free coefficient `c`'s deviation.
    Deviation(usize, usize),
    /// Transient term `tau_r` of `(j w / w_top)^r`.
    Transient(usize),
    /// Weight `zeta_j` of the smooth term.
    Smooth(usize),
    /// Weight of tone `i`'s modulator `m`, in cosine (`false`) or sine (`true`).
    Tone(usize, usize, bool),
}

/// The columns of the linear problem for one basis.
pub(crate) struct Problem {
    pub unknowns: Vec<Unknown>,
    pub columns: Vec<Vec<Complex64>>,
    pub rhs: Vec<Complex64>,
    /// Unit-std prior variance `S(w_j)` of each regularised unknown (0 = flat prior).
    pub unit_variance: Vec<f64>,
}

impl Settings {
    pub(crate) fn basis_for(&self, record_s: f64, length_scale_s: f64) -> HilbertSe {
        let basis = HilbertSe::new(record_s, length_scale_s, self.padding_factor, self.cutoff);
        match self.basis_count {
            Some(count) => basis.with_count(count),
            None => basis,
        }
    }

    /// The number of unknowns (columns) of the problem for `basis`, known before any
    /// column is built.
    pub(crate) fn unknown_count(&self, basis: &HilbertSe) -> usize {
        let free = self.structure.free.len();
        let varying = self.structure.free.iter().filter(|(_, v)| *v).count();
        let smooth = if self.smooth_term { basis.len() } else { 0 };
        let tones = 2 * TONE_MODULATORS * self.tones_hz.len();
        free + varying * basis.len() + self.transient_terms + smooth + tones
    }
}

/// `E_k(x) = sum_c x_c A_c(k) - b(k)`.
pub(crate) fn residuals(problem: &Problem, x: &[f64]) -> Vec<Complex64> {
    (0..problem.rhs.len())
        .map(|k| {
            problem
                .columns
                .iter()
                .zip(x)
                .map(|(col, v)| col[k] * v)
                .sum::<Complex64>()
                - problem.rhs[k]
        })
        .collect()
}

pub(crate) fn local_mean(values: &[f64], window: usize) -> Vec<f64> {
    let n = values.len();
    let half = window / 2;
    let mut prefix = vec![0.0; n + 1];
    for i in 0..n {
        prefix[i + 1] = prefix[i] + values[i];
    }
    (0..n)
        .map(|i| {
            let lo = i.saturating_sub(half);
            let hi = (i + half + 1).min(n);
            (prefix[hi] - prefix[lo]) / (hi - lo) as f64
        })
        .collect()
}

/// Every free coefficient's trajectory `a(t) = constant + sum_j x_j phi_j(t)` at `times`
/// (seconds from the record's start).
pub(crate) fn coefficient_trajectories(
    estimator: &Settings,
    problem: &Problem,
    basis: &HilbertSe,
    x: &[f64],
    times: &[f64],
) -> Vec<Vec<f64>> {
    let free = estimator.structure.free.len();
    let mut out = vec![vec![0.0; times.len()]; free];
    for (q, t) in times.iter().enumerate() {
        for (unknown, value) in problem.unknowns.iter().zip(x) {
            match *unknown {
                Unknown::Constant(i) => out[i][q] += value,
                Unknown::Deviation(i, j) => out[i][q] += value * basis.eval(j, *t, 0),
                _ => {}
            }
        }
    }
    out
}

/// `max_g |ln(new_g / old_g)|`: how far a set of prior precisions moved in one step of
/// MacKay's fixed point (the warm starts' and the errors-in-variables passes').
pub(crate) fn largest_log_ratio(new: &[f64], old: &[f64]) -> f64 {
    new.iter()
        .zip(old)
        .map(|(a, b)| (a / b).ln().abs())
        .fold(0.0, f64::max)
}

/// The largest change of any trajectory relative to its largest magnitude: the
/// convergence measure of the IWLS and GTLS passes (the raw parameter vector is not one:
/// the constant and the first basis function are nearly collinear and trade weight).
pub(crate) fn largest_change(old: &[Vec<f64>], new: &[Vec<f64>]) -> f64 {
    old.iter()
        .zip(new)
        .map(|(old, new)| {
            let size = old.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            let moved = old
                .iter()
                .zip(new)
                .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
            moved / size.max(f64::MIN_POSITIVE)
        })
        .fold(0.0, f64::max)
}

/// Sanathanan-Koerner weights of the output-error cost, normalised to mean 1:
/// `c_k / D_k` with `c_k = 1 / f_k` and `D_k = mean_t |A(t, jw_k)|^2` over `times` for the
/// estimate `x`, or `D_k = |w_k|^(2 na)` before any estimate (`x = None`).
pub(crate) fn output_error_weights(
    estimator: &Settings,
    problem: &Problem,
    basis: &HilbertSe,
    spectra: &Spectra,
    x: Option<&[f64]>,
    times: &[f64],
) -> Vec<f64> {
    let na = estimator.structure.na;
    let density: Vec<f64> = spectra.jw.iter().map(|s| 1.0 / s.im).collect();
    let denominator: Vec<f64> = match x {
        None => spectra
            .jw
            .iter()
            .map(|s| s.im.powi(2 * na as i32))
            .collect(),
        Some(x) => {
            // a_n(t) for n = 0..=na at every time: the free trajectories and the fixed one.
            let free = coefficient_trajectories(estimator, problem, basis, x, times);
            let mut a = vec![vec![0.0; times.len()]; na + 1];
            for ((c, _), trajectory) in estimator.structure.free.iter().zip(&free) {
                if c.side == Side::Output {
                    a[c.order] = trajectory.clone();
                }
            }
            let fixed = estimator.structure.fixed;
            if fixed.side == Side::Output {
                a[fixed.order] = vec![1.0; times.len()];
            }
            let gram = FrozenGram::new(&a);
            spectra
                .jw
                .par_iter()
                .map(|s| gram.mean_norm_sqr(s.im))
                .collect()
        }
    };
    let raw: Vec<f64> = density
        .iter()
        .zip(&denominator)
        .map(|(c, d)| c / d.max(f64::MIN_POSITIVE))
        .collect();
    let mean = raw.iter().sum::<f64>() / raw.len() as f64;
    raw.iter().map(|w| w / mean).collect()
}

/// `mean_q |A(t_q, j w)|^2` of a frozen polynomial `A(t, s) = sum_n a_n(t) s^n` over the
/// times `t_q`, in `O(na^2)` per frequency: on `s = j w`,
/// `A = sum_{n even} (-1)^(n/2) a_n w^n + j sum_{n odd} (-1)^((n-1)/2) a_n w^n`, so
/// `mean_q |A|^2 = e^T G_even e + o^T G_odd o` with `e`, `o` the signed powers of `w` and
/// `G = mean_q a(t_q) a(t_q)^T` over the even (odd) orders: exact algebra, where evaluating
/// every time at every bin costs `O(times na)` per frequency.
pub(crate) struct FrozenGram {
    /// `[parity]`: the orders of that parity and the mean of their products over the times.
    parts: [(Vec<usize>, Vec<Vec<f64>>); 2],
}

impl FrozenGram {
    /// From the coefficients `a[n][q]`, `n = 0..=na`, at the times `q`.
    pub(crate) fn new(a: &[Vec<f64>]) -> Self {
        let part = |parity: usize| {
            let orders: Vec<usize> = (0..a.len()).filter(|n| n % 2 == parity).collect();
            let gram = orders
                .iter()
                .map(|&i| {
                    orders
                        .iter()
                        .map(|&j| {
                            let sum: f64 = a[i].iter().zip(&a[j]).map(|(x, y)| x * y).sum();
                            sum / a[i].len().max(1) as f64
                        })
                        .collect()
                })
                .collect();
            (orders, gram)
        };
        Self {
            parts: [part(0), part(1)],
        }
    }

    /// `mean_q |A(t_q, j w)|^2`.
    pub(crate) fn mean_norm_sqr(&self, w: f64) -> f64 {
        self.parts
            .iter()
            .map(|(orders, gram)| {
                let powers: Vec<f64> = orders
                    .iter()
                    .map(|&n| {
                        let sign = if (n / 2) % 2 == 0 { 1.0 } else { -1.0 };
                        sign * w.powi(n as i32)
                    })
                    .collect();
                gram.iter()
                    .zip(&powers)
                    .map(|(row, p)| p * row.iter().zip(&powers).map(|(g, q)| g * q).sum::<f64>())
                    .sum::<f64>()
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_complex::Complex64;

    /// The Gram form against Horner's rule at every time (`polynomial_at`), orders 1-4,
    /// near a lightly damped resonance too: the same to 1e-12 relative.
    #[test]
    fn the_frozen_gram_equals_the_mean_over_times_of_the_polynomial() {
        for na in 1..=4usize {
            let times = 57;
            let a: Vec<Vec<f64>> = (0..=na)
                .map(|n| {
                    (0..times)
                        .map(|q| {
                            let t = q as f64 / times as f64;
                            (1.0 + n as f64)
                                * (1.0 + 0.5 * (7.0 * t + n as f64).sin())
                                * if n == 1 { 0.01 } else { 1.0 }
                        })
                        .collect()
                })
                .collect();
            let gram = FrozenGram::new(&a);
            for w in [0.01, 0.3, 1.0, 1.2, 3.7, 40.0] {
                let horner: f64 = (0..times)
                    .map(|q| {
                        let a_q: Vec<f64> = (0..=na).map(|n| a[n][q]).collect();
                        crate::model::polynomial_at(&a_q, Complex64::new(0.0, w)).norm_sqr()
                    })
                    .sum::<f64>()
                    / times as f64;
                let ours = gram.mean_norm_sqr(w);
                assert!(
                    (ours - horner).abs() <= 1e-12 * horner,
                    "na {na}, w {w}: {ours} vs {horner}"
                );
            }
        }
    }
}
