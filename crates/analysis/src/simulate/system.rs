//! The band system of the frequency-domain simulation: the estimated operator `A` (and in
//! closed loop `A + B C`) as FFT terms, and the real `2F x 2F` system on the band's bins,
//! dense or banded (the preconditioner), from those terms (see the parent module's docs).

use faer::Mat;
use num_complex::Complex64;

use ltvid_estimator::{LtvEstimate, Side};
use ltvid_signals::RealDft;

use crate::error::{AnalysisError, Result};

/// One term `factor(k) DFT{g . y}(k)` of the operator `A` (from `a_n^(i)` in the
/// adjoint Leibniz form).
pub(super) struct Term {
    pub(super) g: Vec<f64>,
    pub(super) full: Vec<Complex64>,
    pub(super) factor: Vec<Complex64>,
}

/// The factored band system.
pub(super) enum Solver {
    Dense(faer::linalg::solvers::PartialPivLu<f64>),
    Iterative {
        preconditioner: faer::sparse::linalg::solvers::Lu<usize, f64>,
    },
}

/// One side of the estimator's own operator as terms: by the adjoint Leibniz form grouped
/// by power of `j w` ([`LtvEstimate::leibniz_groups`]), `sum_n a_n x^(n) = sum_m (j w)^m
/// DFT{g_m x}` on the band, so each power `m` is one term (`a_n` for the output side, `b_m`
/// for the input side, times the input's intersample factor there): one FFT per power in
/// each operator product instead of one per coefficient and derivative (order 3: 4
/// instead of 10). Each term holds the sampled `g_m`, its full-length DFT and its bin
/// factor `(j w)^m`.
pub(super) fn operator_terms(estimate: &LtvEstimate, plan: &RealDft, side: Side) -> Vec<Term> {
    let n = estimate.samples();
    let jw = estimate.band_jw();
    let mut terms = Vec::new();
    for (power, g) in estimate.leibniz_groups(side).into_iter().enumerate() {
        if g.iter().all(|v| *v == 0.0) {
            continue;
        }
        let factor: Vec<Complex64> = jw
            .iter()
            .zip(estimate.input_factor())
            .map(|(s, f)| {
                let jw_power = s.powu(power as u32);
                if side == Side::Input {
                    jw_power * f
                } else {
                    jw_power
                }
            })
            .collect();
        let half = plan.forward(&g);
        let full: Vec<Complex64> = (0..n)
            .map(|m| {
                if m <= n / 2 {
                    half[m]
                } else {
                    half[n - m].conj()
                }
            })
            .collect();
        terms.push(Term { g, full, factor });
    }
    terms
}

/// The real band system `A{y_hat} = rhs` of the operator's terms, entry by entry.
pub(super) struct BandSystem<'t> {
    pub(super) terms: &'t [Term],
    /// Closed loop: the input side's terms, applied to `C y` (empty in open loop).
    pub(super) loop_terms: &'t [Term],
    /// Closed loop: the controller `C(j w_k)` on the band bins (the column's factor).
    pub(super) loop_gain: &'t [Complex64],
    pub(super) bins: &'t [usize],
    pub(super) n: usize,
}

impl BandSystem<'_> {
    /// Entry of the real system for row bin j (rows 2j: Re, 2j+1: Im) and column bin
    /// j2 (columns 2 j2: Re Y, 2 j2 + 1: Im Y), with Y = a + j b:
    /// (C + D) a + j (C - D) b, C = sum factor G(k - k2) / N, D = sum factor G(k + k2) / N.
    fn entry(&self, j: usize, j2: usize, with_c: bool, with_d: bool) -> [f64; 4] {
        let (k, k2, n) = (self.bins[j], self.bins[j2], self.n);
        let inv_n = 1.0 / n as f64;
        let mut cc = Complex64::new(0.0, 0.0);
        let mut dd = Complex64::new(0.0, 0.0);
        for t in self.terms {
            if with_c {
                cc += t.factor[j] * t.full[(k + n - k2) % n] * inv_n;
            }
            if with_d {
                dd += t.factor[j] * t.full[(k + k2) % n] * inv_n;
            }
        }
        // Closed loop: + B{C y}, the column bin's controller gain (conjugated on the
        // mirrored terms, the negative frequency of a real signal).
        for t in self.loop_terms {
            let gain = self.loop_gain[j2];
            if with_c {
                cc += t.factor[j] * t.full[(k + n - k2) % n] * inv_n * gain;
            }
            if with_d {
                dd += t.factor[j] * t.full[(k + k2) % n] * inv_n * gain.conj();
            }
        }
        let a = cc + dd;
        let b = Complex64::new(0.0, 1.0) * (cc - dd);
        [a.re, b.re, a.im, b.im]
    }

    /// The whole system, LU-factored.
    pub(super) fn dense(&self) -> Solver {
        let f = self.bins.len();
        let mut m = Mat::<f64>::zeros(2 * f, 2 * f);
        for j in 0..f {
            for j2 in 0..f {
                let [ar, br, ai, bi] = self.entry(j, j2, true, true);
                m[(2 * j, 2 * j2)] = ar;
                m[(2 * j, 2 * j2 + 1)] = br;
                m[(2 * j + 1, 2 * j2)] = ai;
                m[(2 * j + 1, 2 * j2 + 1)] = bi;
            }
        }
        Solver::Dense(m.partial_piv_lu())
    }

    /// The band `|j - j2| <= bandwidth` (with the mirrored terms near the band's bottom),
    /// sparse-LU-factored: the preconditioner of GMRES.
    pub(super) fn banded_lu(&self, bandwidth: usize) -> Result<Solver> {
        let f = self.bins.len();
        // Sized exactly: grown by doubling, the largest record's triplets took twice
        // their size, and the copy at the last growth three times.
        let entries: usize = (0..f)
            .map(|j| 4 * ((j + bandwidth + 1).min(f) - j.saturating_sub(bandwidth)))
            .sum();
        let mut triplets = Vec::with_capacity(entries);
        let k_min = self.bins[0];
        for j in 0..f {
            let lo = j.saturating_sub(bandwidth);
            let hi = (j + bandwidth + 1).min(f);
            for j2 in lo..hi {
                let with_d = self.bins[j] + self.bins[j2] <= 2 * k_min + bandwidth;
                let [ar, br, ai, bi] = self.entry(j, j2, true, with_d);
                for (r, c, v) in [
                    (2 * j, 2 * j2, ar),
                    (2 * j, 2 * j2 + 1, br),
                    (2 * j + 1, 2 * j2, ai),
                    (2 * j + 1, 2 * j2 + 1, bi),
                ] {
                    triplets.push(faer::sparse::Triplet::new(r, c, v));
                }
            }
        }
        let sparse = faer::sparse::SparseColMat::<usize, f64>::try_new_from_triplets(
            2 * f,
            2 * f,
            &triplets,
        )
        .map_err(|e| AnalysisError::Preconditioner {
            stage: "assembly",
            reason: format!("{e:?}"),
        })?;
        let preconditioner = sparse.sp_lu().map_err(|e| AnalysisError::Preconditioner {
            stage: "factorisation",
            reason: format!("{e:?}"),
        })?;
        Ok(Solver::Iterative { preconditioner })
    }
}
