//! Coefficients against a scheduling variable: decimated scatter pairs and LPV fits.
//!
//! Pairs `(p(t), a_n(t))` with `p` the measured angle (or any chosen signal). An LPV fit
//! `g(p)` is a Fourier series in `p` for an angle,
//! `g(p) = c_0 + sum_{h=1}^{H} (c_h cos(h p) + s_h sin(h p))`, or a polynomial in
//! `x = (p - centre) / half_range` otherwise; the order minimises BIC,
//! `N ln(RSS / N) + (order terms) ln N`, over `0..=max_order`. This is the paper's announced
//! next step: an LPV model `a_n = g_n(p)` from one LTV experiment.
//!
//! A second scheduling variable `q` (a temperature beside a state of charge) enters in
//! powers of `z = (q - centre) / half_range` ([`SecondBasis`]): added,
//! `g(p, q) = g_1(p) + sum_{j=1}^{E} d_j z^j`, or as a tensor product,
//! `g(p, q) = sum_i sum_{j=0}^{E} c_ij f_i(p) z^j` with `f_i` the basis in `p`; the basis in
//! `p`, its order, `E` and added or tensor are chosen together by the same BIC
//! ([`fit_with_second`]). At `q = centre` (`z = 0`) either is `g(p)` of its first part: the
//! value a fit evaluated without `q` takes.

use faer::Mat;
use faer::linalg::solvers::Solve;

mod second;

use second::second_bases;
pub use second::{SecondBases, SecondBasis};

use crate::error::{AnalysisError, Result, check_finite};

/// Every `step`-th pair `(p, a)`, with `step` chosen to keep at most `max_points`.
pub fn scatter(p: &[f64], a: &[f64], max_points: usize) -> Result<Vec<(f64, f64)>> {
    check_finite("scheduling signal", p)?;
    check_finite("coefficient", a)?;
    if p.len() != a.len() {
        return Err(AnalysisError::LengthMismatch {
            what: "scheduling signal and coefficient",
            left: p.len(),
            right: a.len(),
        });
    }
    let step = p.len().div_ceil(max_points.max(1)).max(1);
    Ok(p.iter()
        .zip(a)
        .step_by(step)
        .map(|(x, y)| (*x, *y))
        .collect())
}

/// The kind of an LPV fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LpvKind {
    /// Fourier series in an angle (rad).
    Fourier,
    /// Polynomial in the scaled variable `(p - centre) / half_range`.
    Polynomial {
        /// Centre of the data range.
        centre_bits: u64,
        /// Half of the data range.
        half_range_bits: u64,
    },
}

/// An LPV fit `g(p)`.
#[derive(Debug, Clone, PartialEq)]
pub struct LpvFit {
    /// Fourier or polynomial.
    pub kind: LpvKind,
    /// Order: harmonics `H` or degree.
    pub order: usize,
    /// Fourier: `[c_0, c_1, s_1, c_2, s_2, ...]`; polynomial: ascending powers of `x`.
    pub coefficients: Vec<f64>,
    /// RMS of the residual `a - g(p)`.
    pub residual_rms: f64,
    /// `(order, BIC)` for every order tried (with the chosen second basis).
    pub criterion: Vec<(usize, f64)>,
    /// The second scheduling variable's basis (`None`: `g` is of `p` alone).
    pub second: Option<SecondBasis>,
}

impl LpvFit {
    /// `g(p)` (with a second variable: at its centre).
    pub fn eval(&self, p: f64) -> f64 {
        self.eval_at(p, None)
    }

    /// `g(p, q)` (`q` of `None`: the second variable's centre, or a fit of `p` alone).
    pub fn eval_at(&self, p: f64, q: Option<f64>) -> f64 {
        self.features_at(p, q)
            .iter()
            .zip(&self.coefficients)
            .map(|(f, c)| f * c)
            .sum()
    }

    /// The basis functions at `p` (the row of the design matrix): `g(p) = features . c`.
    pub fn features(&self, p: f64) -> Vec<f64> {
        self.features_at(p, None)
    }

    /// The basis functions at `(p, q)` (`q` as [`Self::eval_at`]).
    pub fn features_at(&self, p: f64, q: Option<f64>) -> Vec<f64> {
        let first = features(self.kind, self.order, p);
        match &self.second {
            Some(second) => second.extend(first, q),
            None => first,
        }
    }

    /// The least-squares map from the fitted points to the weights, `(F'F)^-1 F'` (`k`
    /// rows of `p.len()` weights) for the scheduling values `p` the fit was made on:
    /// `coefficients = projection a`, so the weights' covariance follows from that of the
    /// points (`ltvid_estimator::LtvEstimate::projected_covariance`).
    pub fn projection(&self, p: &[f64]) -> Result<Vec<Vec<f64>>> {
        self.projection_at(p, None)
    }

    /// [`Self::projection`] for a fit of two variables made at the points `(p_i, q_i)`.
    pub fn projection_at(&self, p: &[f64], q: Option<&[f64]>) -> Result<Vec<Vec<f64>>> {
        let rows: Vec<Vec<f64>> = p
            .iter()
            .enumerate()
            .map(|(i, v)| self.features_at(*v, q.map(|q| q[i])))
            .collect();
        let k = self.coefficients.len();
        let gram = Mat::from_fn(k, k, |i, j| rows.iter().map(|r| r[i] * r[j]).sum::<f64>());
        let inverse = gram
            .llt(faer::Side::Lower)
            .map_err(|_| AnalysisError::LpvSingular)?
            .solve(Mat::<f64>::identity(k, k));
        Ok((0..k)
            .map(|i| {
                rows.iter()
                    .map(|r| (0..k).map(|j| inverse[(i, j)] * r[j]).sum::<f64>())
                    .collect()
            })
            .collect())
    }

    /// The std of `g(p)` for a covariance `covariance` of the weights: `sqrt(f' C f)`.
    pub fn std_at(&self, p: f64, covariance: &[Vec<f64>]) -> f64 {
        self.std_at_point(p, None, covariance)
    }

    /// [`Self::std_at`] at `(p, q)` (`q` as [`Self::eval_at`]).
    pub fn std_at_point(&self, p: f64, q: Option<f64>, covariance: &[Vec<f64>]) -> f64 {
        let f = self.features_at(p, q);
        f.iter()
            .enumerate()
            .map(|(i, a)| {
                f.iter()
                    .enumerate()
                    .map(|(j, b)| a * covariance[i][j] * b)
                    .sum::<f64>()
            })
            .sum::<f64>()
            .max(0.0)
            .sqrt()
    }

    /// Fourier: `(cos coefficient, sin coefficient)` of harmonic `h` (0 when absent).
    pub fn harmonic(&self, h: usize) -> (f64, f64) {
        if self.kind != LpvKind::Fourier || h == 0 || h > self.order {
            return (0.0, 0.0);
        }
        (self.coefficients[2 * h - 1], self.coefficients[2 * h])
    }
}

fn features(kind: LpvKind, order: usize, p: f64) -> Vec<f64> {
    match kind {
        LpvKind::Fourier => {
            let mut f = vec![1.0];
            for h in 1..=order {
                f.push((h as f64 * p).cos());
                f.push((h as f64 * p).sin());
            }
            f
        }
        LpvKind::Polynomial {
            centre_bits,
            half_range_bits,
        } => {
            let x = (p - f64::from_bits(centre_bits)) / f64::from_bits(half_range_bits);
            (0..=order).map(|d| x.powi(d as i32)).collect()
        }
    }
}

fn least_squares(rows: &[Vec<f64>], a: &[f64]) -> Result<(Vec<f64>, f64)> {
    let k = rows[0].len();
    if rows.len() <= k {
        return Err(AnalysisError::LpvTooFewPoints {
            points: rows.len(),
            terms: k,
        });
    }
    let h = Mat::from_fn(k, k, |i, j| rows.iter().map(|r| r[i] * r[j]).sum::<f64>());
    let d: Vec<f64> = (0..k).map(|i| 1.0 / h[(i, i)].sqrt()).collect();
    let hs = Mat::from_fn(k, k, |i, j| d[i] * h[(i, j)] * d[j]);
    let rhs = Mat::from_fn(k, 1, |i, _| {
        d[i] * rows.iter().zip(a).map(|(r, y)| r[i] * y).sum::<f64>()
    });
    let z = hs
        .llt(faer::Side::Lower)
        .map_err(|_| AnalysisError::LpvSingular)?
        .solve(&rhs);
    let c: Vec<f64> = (0..k).map(|i| d[i] * z[(i, 0)]).collect();
    let rss = rows
        .iter()
        .zip(a)
        .map(|(r, y)| (y - r.iter().zip(&c).map(|(f, c)| f * c).sum::<f64>()).powi(2))
        .sum();
    Ok((c, rss))
}

/// The points of a fit, checked: finite, of equal lengths.
fn check_points(p: &[f64], q: Option<&[f64]>, a: &[f64]) -> Result<()> {
    check_finite("scheduling signal", p)?;
    check_finite("coefficient", a)?;
    if let Some(q) = q {
        check_finite("second scheduling signal", q)?;
        if q.len() != p.len() {
            return Err(AnalysisError::LengthMismatch {
                what: "scheduling signal and second scheduling signal",
                left: p.len(),
                right: q.len(),
            });
        }
    }
    if p.len() != a.len() {
        return Err(AnalysisError::LengthMismatch {
            what: "scheduling signal and coefficient",
            left: p.len(),
            right: a.len(),
        });
    }
    Ok(())
}

/// The fit of least BIC over the orders `0..=max_order` of `kind` and the second bases
/// `seconds` (`None`: `p` alone), at the points `(p_i, q_i)`.
fn fit(
    kind: LpvKind,
    (p, q): (&[f64], Option<&[f64]>),
    a: &[f64],
    (max_order, seconds): (usize, &[Option<SecondBasis>]),
) -> Result<LpvFit> {
    check_points(p, q, a)?;
    let n = p.len() as f64;
    let scale = a.iter().map(|v| v * v).sum::<f64>().max(f64::MIN_POSITIVE);
    let mut best: Option<(f64, LpvFit)> = None;
    for second in seconds {
        let mut criterion = Vec::new();
        let mut chosen: Option<(f64, usize, Vec<f64>, f64)> = None;
        for order in 0..=max_order {
            let shape = LpvFit {
                kind,
                order,
                coefficients: Vec::new(),
                residual_rms: 0.0,
                criterion: Vec::new(),
                second: *second,
            };
            let rows: Vec<Vec<f64>> = (0..p.len())
                .map(|i| shape.features_at(p[i], q.map(|q| q[i])))
                .collect();
            let Ok((c, rss)) = least_squares(&rows, a) else {
                break;
            };
            let terms = c.len() as f64;
            let bic = n * (rss.max(scale * 1e-30) / n).ln() + terms * n.ln();
            criterion.push((order, bic));
            if chosen.as_ref().is_none_or(|b| bic < b.0) {
                chosen = Some((bic, order, c, rss));
            }
        }
        let Some((bic, order, coefficients, rss)) = chosen else {
            continue;
        };
        if best.as_ref().is_none_or(|b| bic < b.0) {
            let fit = LpvFit {
                kind,
                order,
                coefficients,
                residual_rms: (rss / n).sqrt(),
                criterion,
                second: *second,
            };
            best = Some((bic, fit));
        }
    }
    best.map(|(_, fit)| fit).ok_or(AnalysisError::LpvNoOrder)
}

/// `(centre, half range)` of `values`' range, the half range at least the smallest
/// positive number: the normalisation `(v - centre) / half_range` of a polynomial basis
/// (LPV maps in either variable, the equivalent circuit's second variable).
pub(crate) fn normalisation(values: &[f64]) -> (f64, f64) {
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (0.5 * (hi + lo), (0.5 * (hi - lo)).max(f64::MIN_POSITIVE))
}

/// The polynomial kind normalised to the range of `p`.
fn polynomial_over(p: &[f64]) -> Result<LpvKind> {
    check_finite("scheduling signal", p)?;
    let (centre, half) = normalisation(p);
    Ok(LpvKind::Polynomial {
        centre_bits: centre.to_bits(),
        half_range_bits: half.to_bits(),
    })
}

/// Fourier-series LPV fit of `a` against an angle `p` (rad), `H` by BIC over `0..=max_harmonics`.
pub fn fit_fourier(p: &[f64], a: &[f64], max_harmonics: usize) -> Result<LpvFit> {
    fit(LpvKind::Fourier, (p, None), a, (max_harmonics, &[None]))
}

/// Polynomial LPV fit of `a` against `p`, degree by BIC over `0..=max_degree`.
pub fn fit_polynomial(p: &[f64], a: &[f64], max_degree: usize) -> Result<LpvFit> {
    fit(polynomial_over(p)?, (p, None), a, (max_degree, &[None]))
}

/// LPV fit of `a` against `p` and a second scheduling variable `q` (module docs): the
/// basis in `p` (Fourier in an angle when `angle`, else a polynomial) up to `max_order`,
/// `q` absent or in powers up to `max_second_degree` of `bases`, all chosen together by
/// BIC.
pub fn fit_with_second(
    (p, q): (&[f64], &[f64]),
    a: &[f64],
    (angle, bases): (bool, SecondBases),
    (max_order, max_second_degree): (usize, usize),
) -> Result<LpvFit> {
    let kind = if angle {
        LpvKind::Fourier
    } else {
        polynomial_over(p)?
    };
    check_finite("second scheduling signal", q)?;
    let seconds = second_bases(q, max_second_degree, bases);
    fit(kind, (p, Some(q)), a, (max_order, &seconds))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fourier_fit_recovers_a_known_series_and_its_order() {
        // g(p) = 3 + 98.1 cos p - 2 sin(2 p), plus a small deterministic "noise".
        let p: Vec<f64> = (0..2000).map(|i| -3.0 + 6.5 * i as f64 / 2000.0).collect();
        let a: Vec<f64> = p
            .iter()
            .enumerate()
            .map(|(i, x)| {
                3.0 + 98.1 * x.cos() - 2.0 * (2.0 * x).sin()
                    + 0.01 * ((i * 7919) % 13) as f64 / 13.0
            })
            .collect();
        let fit = fit_fourier(&p, &a, 6).unwrap();
        assert_eq!(fit.order, 2, "criterion {:?}", fit.criterion);
        assert!((fit.harmonic(1).0 - 98.1).abs() < 1e-2);
        assert!((fit.harmonic(2).1 + 2.0).abs() < 1e-2);
        assert!(fit.residual_rms < 0.01);
        assert!((fit.eval(0.3) - (3.0 + 98.1 * 0.3f64.cos() - 2.0 * 0.6f64.sin())).abs() < 0.02);
    }

    #[test]
    fn the_projection_reproduces_the_weights_of_the_fit() {
        let p: Vec<f64> = (0..300).map(|i| -3.0 + 6.0 * i as f64 / 300.0).collect();
        let a: Vec<f64> = p
            .iter()
            .map(|x| 2.0 + 5.0 * x.cos() + 0.3 * x.sin())
            .collect();
        let fit = fit_fourier(&p, &a, 3).unwrap();
        let projection = fit.projection(&p).unwrap();
        for (row, c) in projection.iter().zip(&fit.coefficients) {
            let weight: f64 = row.iter().zip(&a).map(|(w, v)| w * v).sum();
            assert!((weight - c).abs() < 1e-9, "{weight} against {c}");
        }
        // The std of g(p) for a diagonal covariance of the weights.
        let k = fit.coefficients.len();
        let diagonal: Vec<Vec<f64>> = (0..k)
            .map(|i| (0..k).map(|j| if i == j { 4.0 } else { 0.0 }).collect())
            .collect();
        let f = fit.features(0.7);
        let expected = (4.0 * f.iter().map(|v| v * v).sum::<f64>()).sqrt();
        assert!((fit.std_at(0.7, &diagonal) - expected).abs() < 1e-12);
    }

    #[test]
    fn polynomial_fit_recovers_a_quadratic() {
        let p: Vec<f64> = (0..500).map(|i| 10.0 + i as f64 / 50.0).collect();
        let a: Vec<f64> = p.iter().map(|x| 1.0 - 0.5 * x + 0.02 * x * x).collect();
        let fit = fit_polynomial(&p, &a, 5).unwrap();
        assert_eq!(fit.order, 2);
        assert!((fit.eval(13.7) - (1.0 - 0.5 * 13.7 + 0.02 * 13.7 * 13.7)).abs() < 1e-9);
    }

    #[test]
    fn scatter_decimates_and_checks_lengths() {
        let p: Vec<f64> = (0..1000).map(|i| i as f64).collect();
        let pairs = scatter(&p, &p, 100).unwrap();
        assert_eq!(pairs.len(), 100);
        assert_eq!(pairs[1], (10.0, 10.0));
        assert!(scatter(&p, &p[..10], 10).is_err());
        assert!(scatter(&[], &[], 10).is_err());
    }
}
