//! Frozen symbols of the columns, the quadrature over the record, and the noise Gram
//! (see the parent module's docs).

use faer::Mat;
use num_complex::Complex64;
use rayon::prelude::*;

use crate::basis::HilbertSe;
use crate::model::{ModelStructure, Side};
use crate::problem::{Problem, Unknown};
use crate::spectra::adjoint_leibniz_weight;

use super::{Feedback, Gtls};

/// Quadrature nodes summed per parallel block of the Gram matrix.
const NODES_PER_BLOCK: usize = 64;

/// Symbol of one column of `Phi` (the fixed coefficient's column last).
#[derive(Debug, Clone, Copy)]
pub(super) enum ColumnSymbol {
    /// Transient and smooth columns: no noise.
    Zero,
    /// `sign * phi^(i)` terms of coefficient `(side, order)`; `basis` is `None` for the constant.
    Signal {
        side: Side,
        sign: f64,
        order: usize,
        basis: Option<usize>,
    },
}

/// Gauss-Legendre nodes over the record, weights summing to the number of samples (so a
/// weighted sum of a smooth function approximates its sum over the samples).
pub(super) struct Quadrature {
    pub(super) times: Vec<f64>,
    pub(super) weights: Vec<f64>,
}

impl Quadrature {
    pub(super) fn new(samples: usize, ts: f64, panels: usize) -> Self {
        const NODES: [f64; 4] = [
            -0.861_136_311_594_052_6,
            -0.339_981_043_584_856_3,
            0.339_981_043_584_856_3,
            0.861_136_311_594_052_6,
        ];
        const WEIGHTS: [f64; 4] = [
            0.347_854_845_137_453_8,
            0.652_145_154_862_546_1,
            0.652_145_154_862_546_1,
            0.347_854_845_137_453_8,
        ];
        // The sum over samples n = 0..N-1 is the midpoint rule of the integral over
        // [-Ts/2, N Ts - Ts/2] divided by Ts.
        let (lo, width) = (-0.5 * ts, samples as f64 * ts);
        let h = width / panels as f64;
        let mut times = Vec::with_capacity(4 * panels);
        let mut weights = Vec::with_capacity(4 * panels);
        for p in 0..panels {
            let centre = lo + (p as f64 + 0.5) * h;
            for (x, w) in NODES.iter().zip(WEIGHTS) {
                times.push(centre + 0.5 * h * x);
                weights.push(0.5 * h * w / ts);
            }
        }
        Self { times, weights }
    }
}

/// The symbol of every column of `Phi`, the fixed coefficient's last.
pub(super) fn column_symbols(structure: &ModelStructure, problem: &Problem) -> Vec<ColumnSymbol> {
    let mut symbols: Vec<ColumnSymbol> = problem
        .unknowns
        .iter()
        .map(|u| match *u {
            Unknown::Constant(i) | Unknown::Deviation(i, _) => {
                let c = structure.free[i].0;
                ColumnSymbol::Signal {
                    side: c.side,
                    sign: c.sign(),
                    order: c.order,
                    basis: match *u {
                        Unknown::Deviation(_, j) => Some(j),
                        _ => None,
                    },
                }
            }
            Unknown::Transient(_) | Unknown::Smooth(_) => ColumnSymbol::Zero,
        })
        .collect();
    let fixed = structure.fixed;
    symbols.push(ColumnSymbol::Signal {
        side: fixed.side,
        sign: fixed.sign(),
        order: fixed.order,
        basis: None,
    });
    symbols
}

/// Index of `(side, power)` among the moment pairs: outputs `0..=na`, then inputs.
fn pair(side: Side, power: usize, na: usize) -> usize {
    match side {
        Side::Output => power,
        Side::Input => na + 1 + power,
    }
}

/// The frozen symbol of a column at `t`: `(pair, coefficient)` terms (adjoint Leibniz).
pub(super) fn symbol_terms(
    symbol: ColumnSymbol,
    t: f64,
    basis: &HilbertSe,
    na: usize,
) -> Vec<(usize, f64)> {
    match symbol {
        ColumnSymbol::Zero => Vec::new(),
        ColumnSymbol::Signal {
            side,
            sign,
            order,
            basis: None,
        } => vec![(pair(side, order, na), sign)],
        ColumnSymbol::Signal {
            side,
            sign,
            order,
            basis: Some(j),
        } => (0..=order)
            .map(|i| {
                let weight = adjoint_leibniz_weight(order, i);
                (
                    pair(side, order - i, na),
                    sign * weight * basis.eval(j, t, i),
                )
            })
            .collect(),
    }
}

/// Coefficients of the frozen `A(t, s) = sum_p a_p s^p` and `B(t, s)` from the columns'
/// terms at one time, for the augmented estimate (output columns sum to `A`, input
/// columns to `-B`).
pub(super) fn polynomials(
    terms: &[Vec<(usize, f64)>],
    x_aug: &[f64],
    na: usize,
    nb: usize,
) -> (Vec<f64>, Vec<f64>) {
    let mut a = vec![0.0; na + 1];
    let mut b = vec![0.0; nb + 1];
    for (c, terms) in terms.iter().enumerate() {
        for (pair, coefficient) in terms {
            if *pair <= na {
                a[*pair] += x_aug[c] * coefficient;
            } else {
                b[*pair - na - 1] -= x_aug[c] * coefficient;
            }
        }
    }
    (a, b)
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

    /// The unit noise Gram `G` ((P+1) x (P+1), the fixed column last).
    pub(super) fn gram(&self, x_aug: &[f64], weights: &[f64]) -> Mat<f64> {
        let size = self.symbols.len();
        let pairs = self.pairs;
        let open = matches!(self.feedback, Feedback::Open);
        let shared = open.then(|| self.moments(x_aug, weights, None));
        let contribution = |q: usize| -> Vec<f64> {
            let local;
            let m = match &shared {
                Some(m) => m,
                None => {
                    local = self.moments(x_aug, weights, Some(q));
                    &local
                }
            };
            let mut g = vec![0.0; size * size];
            let terms = &self.terms[q];
            for c in 0..size {
                for d in c..size {
                    let mut acc = 0.0;
                    for (pc, ac) in &terms[c] {
                        for (pd, ad) in &terms[d] {
                            acc += ac * ad * m[pc * pairs + pd].re;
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
                for q in block {
                    add(&mut sum, &contribution(*q));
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
    use super::*;

    /// The column of a varying `a1` (basis function `phi`) is `DFT{phi y'}`, and by the
    /// product rule `phi y' = (phi y)' - phi' y`: its frozen symbol at `t` is `phi(t) s -
    /// phi'(t)`. For `a2` (`phi y''` = `(phi y)'' - 2 (phi' y)' + phi'' y`): `phi s^2 -
    /// 2 phi' s + phi''`.
    #[test]
    fn the_frozen_symbol_of_a_varying_coefficient_follows_the_product_rule() {
        let basis = HilbertSe::new(100.0, 20.0, 2.0, 4.0);
        let (t, j, na) = (37.0, 2, 2);
        let column = |order| ColumnSymbol::Signal {
            side: Side::Output,
            sign: 1.0,
            order,
            basis: Some(j),
        };
        let phi = |d| basis.eval(j, t, d);
        let first = symbol_terms(column(1), t, &basis, na);
        assert_eq!(first, vec![(1, phi(0)), (0, -phi(1))]);
        let second = symbol_terms(column(2), t, &basis, na);
        assert_eq!(second, vec![(2, phi(0)), (1, -2.0 * phi(1)), (0, phi(2))]);
        // The input side with the column's sign: pairs after the output's na + 1.
        let input = ColumnSymbol::Signal {
            side: Side::Input,
            sign: -1.0,
            order: 1,
            basis: Some(j),
        };
        assert_eq!(
            symbol_terms(input, t, &basis, na),
            vec![(na + 2, -phi(0)), (na + 1, phi(1))]
        );
    }
}
