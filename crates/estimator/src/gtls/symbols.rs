//! Frozen symbols of the columns and the quadrature over the record (see the parent
//! module's docs; the noise Gram they make is `gram.rs`).

use crate::basis::HilbertSe;
use crate::model::{ModelStructure, Side};
use crate::problem::{Problem, Unknown};
use crate::spectra::adjoint_leibniz_weight;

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
            Unknown::Transient(_) | Unknown::Smooth(_) | Unknown::Tone(..) => ColumnSymbol::Zero,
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
