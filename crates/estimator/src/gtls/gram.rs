//! The unit noise Gram of GTLS: the moments of the frozen symbols over the band, summed
//! over the quadrature nodes (see the parent module's docs). In closed loop the moments'
//! node-free part is one matrix per record and each node only scales the bins by its
//! `|S|^2`, so a block of nodes is one matrix product; the direct sum over the bins
//! ([`Gtls::moments`]) is its test oracle.

use faer::Mat;
use num_complex::Complex64;
use rayon::prelude::*;

use crate::dense::product;

use super::symbols::polynomials;
use super::{Feedback, Gtls};

/// Quadrature nodes summed per parallel block of the Gram matrix.
const NODES_PER_BLOCK: usize = 64;

/// The band's `j w_k` and the loop factors `C(k)` (times the input factor) in real and
/// imaginary parts, and the frozen `A` and `B` at every bin: [`Gtls::loop_gains`]'s inputs
/// and scratch, one per block of nodes.
struct SplitBins {
    s_re: Vec<f64>,
    s_im: Vec<f64>,
    fc_re: Vec<f64>,
    fc_im: Vec<f64>,
    a_re: Vec<f64>,
    a_im: Vec<f64>,
    b_re: Vec<f64>,
    b_im: Vec<f64>,
}

/// `p(s_k) = sum_i c_i s_k^i` at every bin by Horner's rule from the zero polynomial,
/// `acc = acc * s + c_i` from the highest `i`: `Complex64`'s product and sum, part by part.
fn horner(c: &[f64], (s_re, s_im): (&[f64], &[f64]), (out_re, out_im): (&mut [f64], &mut [f64])) {
    out_re.fill(0.0);
    out_im.fill(0.0);
    for v in c.iter().rev() {
        for (((re, im), sr), si) in out_re.iter_mut().zip(out_im.iter_mut()).zip(s_re).zip(s_im) {
            let next_re = *re * sr - *im * si;
            let next_im = *re * si + *im * sr;
            *re = next_re + v;
            *im = next_im;
        }
    }
}

impl Gtls<'_> {
    /// Moments `m[s][s'] = sum_k w_k conj(T_s (j w_k)^p) T_s' (j w_k)^p'` at node `q`.
    fn moments(&self, x_aug: &[f64], weights: &[f64], q: Option<usize>) -> Vec<Complex64> {
        let (na, nb) = (self.estimator.structure.na, self.estimator.structure.nb);
        let pairs = self.pairs;
        let polynomials = q.map(|q| polynomials(&self.terms[q], x_aug, na, nb));
        let mut m = vec![Complex64::new(0.0, 0.0); pairs * pairs];
        let mut v = vec![Complex64::new(0.0, 0.0); pairs];
        let max_order = na.max(nb);
        let mut powers = vec![Complex64::new(1.0, 0.0); max_order + 1];
        for (k, jw) in self.spectra.jw.iter().enumerate() {
            for p in 1..=max_order {
                powers[p] = powers[p - 1] * jw;
            }
            let (t_y, t_u) = match &polynomials {
                None => (Complex64::new(1.0, 0.0), Complex64::new(0.0, 0.0)),
                Some((a, b)) => {
                    let big_a: Complex64 = a.iter().zip(&powers).map(|(c, p)| c * p).sum();
                    let big_b: Complex64 = b.iter().zip(&powers).map(|(c, p)| c * p).sum();
                    let fc = self.loop_gain_factor[k];
                    let den = big_a + big_b * fc;
                    // Exactly zero (what `norm() == 0` tests, without its hypot).
                    if (den.re == 0.0 && den.im == 0.0) || !den.is_finite() {
                        continue;
                    }
                    let s = big_a / den;
                    (s, -fc * s)
                }
            };
            for p in 0..=na {
                v[p] = t_y * powers[p];
            }
            for p in 0..=nb {
                v[na + 1 + p] = t_u * powers[p];
            }
            let w = weights[k];
            for i in 0..pairs {
                let ci = v[i].conj() * w;
                for j in i..pairs {
                    m[i * pairs + j] += ci * v[j];
                }
            }
        }
        for i in 0..pairs {
            for j in 0..i {
                m[i * pairs + j] = m[j * pairs + i].conj();
            }
        }
        m
    }

    /// The node-free part of the closed loop's moments: row `k`, column `u` of the upper
    /// triangle `(i <= j)` in row order, `w_k Re(conj(sigma_i (j w_k)^p_i) sigma_j
    /// (j w_k)^p_j)`, with `sigma = 1` on the output pairs and `-C(k)` on the input pairs.
    /// Since `T_y = S` and `T_u = -C S` with `S = A / (A + B C)`, the moments' real parts at
    /// node `q` are `sum_k |S_q(k)|^2` times these ([`Self::moments`] is the direct form).
    fn bin_moments(&self, weights: &[f64]) -> Mat<f64> {
        let (na, nb) = (self.estimator.structure.na, self.estimator.structure.nb);
        let pairs = self.pairs;
        let jw = &self.spectra.jw;
        let mut d = Mat::<f64>::zeros(jw.len(), pairs * (pairs + 1) / 2);
        let mut v = vec![Complex64::new(0.0, 0.0); pairs];
        let mut powers = vec![Complex64::new(1.0, 0.0); na.max(nb) + 1];
        for (k, s) in jw.iter().enumerate() {
            for p in 1..powers.len() {
                powers[p] = powers[p - 1] * s;
            }
            let sigma = -self.loop_gain_factor[k];
            v[..=na].copy_from_slice(&powers[..=na]);
            for p in 0..=nb {
                v[na + 1 + p] = sigma * powers[p];
            }
            let mut u = 0;
            for i in 0..pairs {
                let ci = v[i].conj() * weights[k];
                for vj in &v[i..] {
                    d[(k, u)] = (ci * vj).re;
                    u += 1;
                }
            }
        }
        d
    }

    /// `|S(k)|^2 = |A / (A + B C)|^2` at every bin, frozen at node `q` (0 where the
    /// denominator is zero or not finite, the bins [`Self::moments`] skips). `A` and `B` by
    /// Horner's rule over the bins at once, on the split parts of [`SplitBins`] so that
    /// the loop over the bins vectorises: the same operations in the same order as
    /// `Complex64`'s, so the same numbers to the bit (`loop_gains_horner`, the test oracle).
    fn loop_gains(&self, x_aug: &[f64], q: usize, split: &mut SplitBins, out: &mut [f64]) {
        let (na, nb) = (self.estimator.structure.na, self.estimator.structure.nb);
        let (a, b) = polynomials(&self.terms[q], x_aug, na, nb);
        let SplitBins {
            s_re,
            s_im,
            fc_re,
            fc_im,
            a_re,
            a_im,
            b_re,
            b_im,
        } = split;
        horner(&a, (s_re, s_im), (a_re, a_im));
        horner(&b, (s_re, s_im), (b_re, b_im));
        for k in 0..out.len() {
            // `big_b * fc`, then `den = big_a + big_b * fc`.
            let bc_re = b_re[k] * fc_re[k] - b_im[k] * fc_im[k];
            let bc_im = b_re[k] * fc_im[k] + b_im[k] * fc_re[k];
            let (den_re, den_im) = (a_re[k] + bc_re, a_im[k] + bc_im);
            let zero = den_re == 0.0 && den_im == 0.0;
            let finite = den_re.is_finite() && den_im.is_finite();
            let gain =
                (a_re[k] * a_re[k] + a_im[k] * a_im[k]) / (den_re * den_re + den_im * den_im);
            out[k] = if zero || !finite { 0.0 } else { gain };
        }
    }

    /// The direct form of [`Self::loop_gains`] on `Complex64`: its oracle.
    #[cfg(test)]
    fn loop_gains_horner(&self, x_aug: &[f64], q: usize, out: &mut [f64]) {
        let (na, nb) = (self.estimator.structure.na, self.estimator.structure.nb);
        let (a, b) = polynomials(&self.terms[q], x_aug, na, nb);
        let at = |c: &[f64], s: Complex64| -> Complex64 {
            c.iter()
                .rev()
                .fold(Complex64::new(0.0, 0.0), |acc, v| acc * s + v)
        };
        for ((slot, s), fc) in out
            .iter_mut()
            .zip(&self.spectra.jw)
            .zip(&self.loop_gain_factor)
        {
            let big_a = at(&a, *s);
            let den = big_a + at(&b, *s) * fc;
            let zero = den.re == 0.0 && den.im == 0.0;
            *slot = if zero || !den.is_finite() {
                0.0
            } else {
                big_a.norm_sqr() / den.norm_sqr()
            };
        }
    }

    /// The bins' `j w_k` and loop factors split in parts, with the scratch of
    /// [`Self::loop_gains`].
    fn split_bins(&self) -> SplitBins {
        let bins = self.spectra.jw.len();
        let parts = |z: &[Complex64]| -> (Vec<f64>, Vec<f64>) {
            (
                z.iter().map(|v| v.re).collect(),
                z.iter().map(|v| v.im).collect(),
            )
        };
        let (s_re, s_im) = parts(&self.spectra.jw);
        let (fc_re, fc_im) = parts(&self.loop_gain_factor);
        SplitBins {
            s_re,
            s_im,
            fc_re,
            fc_im,
            a_re: vec![0.0; bins],
            a_im: vec![0.0; bins],
            b_re: vec![0.0; bins],
            b_im: vec![0.0; bins],
        }
    }

    /// The closed loop's moments' real parts (`pairs x pairs`) at each node of `block`:
    /// the nodes' `|S|^2` rows times the node-free part `d` ([`Self::bin_moments`]), one
    /// matrix product per block.
    fn block_moments(&self, block: &[usize], x_aug: &[f64], d: &Mat<f64>) -> Vec<Vec<f64>> {
        let pairs = self.pairs;
        let mut gains = Mat::<f64>::zeros(block.len(), d.nrows());
        let mut row = vec![0.0; d.nrows()];
        let mut split = self.split_bins();
        for (r, q) in block.iter().enumerate() {
            self.loop_gains(x_aug, *q, &mut split, &mut row);
            for (k, v) in row.iter().enumerate() {
                gains[(r, k)] = *v;
            }
        }
        let upper = product(gains.as_ref(), d.as_ref());
        (0..block.len())
            .map(|r| {
                let mut m = vec![0.0; pairs * pairs];
                let mut u = 0;
                for i in 0..pairs {
                    for j in i..pairs {
                        m[i * pairs + j] = upper[(r, u)];
                        m[j * pairs + i] = upper[(r, u)];
                        u += 1;
                    }
                }
                m
            })
            .collect()
    }

    /// The unit noise Gram `G` ((P+1) x (P+1), the fixed column last).
    pub(super) fn gram(&self, x_aug: &[f64], weights: &[f64]) -> Mat<f64> {
        let size = self.symbols.len();
        let pairs = self.pairs;
        let open = matches!(self.feedback, Feedback::Open);
        // The moments' real parts, `pairs x pairs`: shared by every node in open loop;
        // in closed loop, a block's nodes' gains times the node-free part (one product).
        let shared: Option<Vec<f64>> = open.then(|| {
            self.moments(x_aug, weights, None)
                .iter()
                .map(|m| m.re)
                .collect()
        });
        let closed = (!open).then(|| self.bin_moments(weights));
        let contribution = |q: usize, m: &[f64]| -> Vec<f64> {
            let mut g = vec![0.0; size * size];
            let terms = &self.terms[q];
            for c in 0..size {
                for d in c..size {
                    let mut acc = 0.0;
                    for (pc, ac) in &terms[c] {
                        for (pd, ad) in &terms[d] {
                            acc += ac * ad * m[pc * pairs + pd];
                        }
                    }
                    g[c * size + d] = acc * self.nodes.weights[q];
                }
            }
            g
        };
        // Blocks of nodes in parallel, each summed in its order, then the blocks in theirs:
        // a parallel reduce would add them in an order that depends on the scheduling, and
        // the same record would not give the same numbers to the last bit. One matrix per
        // node, kept until the sum, took 1.2 GB on a 10^6-sample record (5 000 nodes).
        let add = |total: &mut [f64], part: &[f64]| {
            for (x, y) in total.iter_mut().zip(part) {
                *x += y;
            }
        };
        let nodes: Vec<usize> = (0..self.nodes.times.len()).collect();
        let blocks: Vec<Vec<f64>> = nodes
            .par_chunks(NODES_PER_BLOCK)
            .map(|block| {
                let mut sum = vec![0.0; size * size];
                if let Some(m) = &shared {
                    for q in block {
                        add(&mut sum, &contribution(*q, m));
                    }
                    return sum;
                }
                let d = closed.as_ref().expect("closed loop: the node-free moments");
                for (q, m) in block.iter().zip(self.block_moments(block, x_aug, d)) {
                    add(&mut sum, &contribution(*q, &m));
                }
                sum
            })
            .collect();
        let mut total = vec![0.0; size * size];
        for block in &blocks {
            add(&mut total, block);
        }
        Mat::from_fn(size, size, |i, j| {
            let (lo, hi) = if i <= j { (i, j) } else { (j, i) };
            total[lo * size + hi]
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::fixture::Fixture;

    /// The closed loop's moments by the node-free part times each node's `|S|^2`
    /// (`bin_moments`, `loop_gains`) against the direct sum over the bins (`moments`): the
    /// same real parts to 1e-12 of their size, at every node of the closed-loop fixture
    /// (orders 2 and 1, varying `a0` and `a1`, a PID); and the split Horner rule's gains
    /// against `Complex64`'s (`loop_gains_horner`), to the bit.
    #[test]
    fn the_closed_loop_moments_equal_the_direct_ones() {
        let fixture = Fixture::closed_loop();
        let (spectra, gtls, x_aug) = (&fixture.spectra, fixture.gtls(), fixture.x_aug());
        let weights: Vec<f64> = (0..spectra.bins.len())
            .map(|k| 1.0 + 0.5 * (k as f64 * 0.3).cos())
            .collect();
        let d = gtls.bin_moments(&weights);
        let pairs = gtls.pairs;
        let mut gains = vec![0.0; spectra.bins.len()];
        let mut horner = vec![0.0; spectra.bins.len()];
        let mut split = gtls.split_bins();
        for q in 0..gtls.nodes.times.len() {
            gtls.loop_gains(&x_aug, q, &mut split, &mut gains);
            gtls.loop_gains_horner(&x_aug, q, &mut horner);
            // The split Horner rule is `Complex64`'s, to the bit.
            for (k, (ours, direct)) in gains.iter().zip(&horner).enumerate() {
                assert_eq!(ours.to_bits(), direct.to_bits(), "node {q}, bin {k}");
            }
            let direct = gtls.moments(&x_aug, &weights, Some(q));
            let size = direct.iter().fold(0.0f64, |m, v| m.max(v.re.abs()));
            let mut u = 0;
            for i in 0..pairs {
                for j in i..pairs {
                    let ours: f64 = gains.iter().enumerate().map(|(k, g)| g * d[(k, u)]).sum();
                    let theirs = direct[i * pairs + j].re;
                    assert!(
                        (ours - theirs).abs() <= 1e-12 * size,
                        "node {q}, pair ({i}, {j}): {ours} against {theirs}"
                    );
                    u += 1;
                }
            }
        }
    }
}
