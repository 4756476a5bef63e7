//! Detrending: least-squares fit of a line plus `K` slow (co)sines (step 2 of the method).
//!
//! On a record of `N` samples, `t_n = n Ts`, `T = N Ts`, with `tau = t / T`:
//!
//! ```text
//! x(t) ~ c0 + c1 (tau - 1/2) + sum_{i=1}^{K} c_{i+1} psi_i(tau),
//! psi_1 = cos(pi tau), psi_2 = sin(pi tau), psi_3 = cos(2 pi tau), psi_4 = sin(2 pi tau), ...
//! ```
//!
//! so function `i` has frequency `ceil(i/2) / (2T)` Hz, slower than the record for small
//! `i`. Those frequencies must stay below the lowest excited frequency, or the trend
//! absorbs the excitation: [`detrend`] refuses them with an error. The fit is by
//! Householder QR (nalgebra), which is accurate to rounding for an exactly representable
//! trend.
//!
//! # Choosing K
//! With [`TrendTerms::Auto`], `K` minimises the **Bayesian information criterion**
//! (Schwarz 1978) over `0..=K_max`:
//!
//! ```text
//! BIC(K) = N ln(RSS_K / N) + (K + 2) ln N,
//! ```
//!
//! with `RSS_K` the residual sum of squares. It is consistent (it picks the true `K` with
//! probability tending to one when the trend is in the model class and the residual is
//! white), and it penalises more than AIC, which matters here because the "residual" is
//! the broadband excitation itself.
//!
//! # References
//! G. Schwarz, "Estimating the dimension of a model", Ann. Statist. 6, 1978.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::error::{Result, SignalsError, check_finite, check_positive};

/// How many (co)sine functions the trend has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TrendTerms {
    /// Exactly this many (the paper: 4 for the pendulum, 6 for the robot).
    Fixed(usize),
    /// Chosen by BIC over `0..=max`.
    Auto {
        /// Largest `K` tried.
        max: usize,
    },
}

/// A detrended signal and its trend.
#[derive(Debug, Clone, PartialEq)]
pub struct Detrended {
    /// The fitted trend `x_L`.
    pub trend: Vec<f64>,
    /// `x - x_L`.
    pub detrended: Vec<f64>,
    /// `c0, c1, c2, ...` in the basis of the module docs.
    pub coefficients: Vec<f64>,
    /// The `K` used.
    pub terms: usize,
    /// `(K, BIC(K))` for every `K` tried (one entry for a fixed `K`).
    pub criterion: Vec<(usize, f64)>,
}

/// Frequency in Hz of (co)sine function number `i` (1-based) on a record of `duration_s`.
pub fn trend_function_hz(i: usize, duration_s: f64) -> f64 {
    i.div_ceil(2) as f64 / (2.0 * duration_s)
}

/// The trend basis evaluated at the record's samples: `N x (K + 2)`.
fn basis(n: usize, terms: usize) -> DMatrix<f64> {
    DMatrix::from_fn(n, terms + 2, |row, col| {
        let tau = row as f64 / n as f64;
        match col {
            0 => 1.0,
            1 => tau - 0.5,
            c => {
                let m = (c - 1).div_ceil(2) as f64;
                let arg = std::f64::consts::PI * m * tau;
                if (c - 2) % 2 == 0 {
                    arg.cos()
                } else {
                    arg.sin()
                }
            }
        }
    })
}

fn fit(x: &DVector<f64>, terms: usize) -> Result<(Vec<f64>, Vec<f64>, f64)> {
    let a = basis(x.len(), terms);
    let columns = a.ncols();
    let qr = a.clone().qr();
    let r = qr.r();
    let rmax = (0..columns).map(|i| r[(i, i)].abs()).fold(0.0, f64::max);
    let rank = (0..columns)
        .filter(|&i| r[(i, i)].abs() > 1e-10 * rmax)
        .count();
    if rank < columns {
        return Err(SignalsError::RankDeficient { rank, columns });
    }
    let mut qtb = x.clone();
    qr.q_tr_mul(&mut qtb);
    let head = qtb.rows(0, columns).into_owned();
    let coefficients = r
        .solve_upper_triangular(&head)
        .ok_or(SignalsError::RankDeficient { rank, columns })?;
    let trend = &a * &coefficients;
    let rss = (x - &trend).norm_squared();
    Ok((
        coefficients.as_slice().to_vec(),
        trend.as_slice().to_vec(),
        rss,
    ))
}

/// Fit and remove a line plus `K` slow (co)sines from `x` sampled at `ts` seconds.
///
/// `lowest_excited_hz`, when given, is the lowest frequency of the excitation: every
/// trend function must be strictly slower, else [`SignalsError::TooManyTrendTerms`].
pub fn detrend(
    x: &[f64],
    ts: f64,
    terms: TrendTerms,
    lowest_excited_hz: Option<f64>,
) -> Result<Detrended> {
    check_finite("signal to detrend", x)?;
    check_positive("sample time", ts)?;
    let n = x.len();
    let duration = n as f64 * ts;
    let max_terms = match terms {
        TrendTerms::Fixed(k) | TrendTerms::Auto { max: k } => k,
    };
    if max_terms + 2 > n / 2 {
        return Err(SignalsError::TooManyTrendTerms {
            terms: max_terms,
            reason: format!("the record has only {n} samples"),
        });
    }
    if let Some(f_low) = lowest_excited_hz {
        let f_top = trend_function_hz(max_terms, duration);
        if max_terms > 0 && f_top >= f_low {
            return Err(SignalsError::TooManyTrendTerms {
                terms: max_terms,
                reason: format!(
                    "the fastest function is at {f_top} Hz, not below the lowest excited frequency {f_low} Hz"
                ),
            });
        }
    }
    let xv = DVector::from_column_slice(x);
    let candidates: Vec<usize> = match terms {
        TrendTerms::Fixed(k) => vec![k],
        TrendTerms::Auto { max } => (0..=max).collect(),
    };
    let scale = xv.norm_squared().max(f64::MIN_POSITIVE);
    let mut best: Option<(f64, usize, Vec<f64>, Vec<f64>)> = None;
    let mut criterion = Vec::with_capacity(candidates.len());
    for k in candidates {
        let (coefficients, trend, rss) = fit(&xv, k)?;
        // Floor the RSS at rounding level so an exact fit does not give -inf.
        let rss = rss.max(scale * 1e-30);
        let bic = n as f64 * (rss / n as f64).ln() + (k + 2) as f64 * (n as f64).ln();
        criterion.push((k, bic));
        if best.as_ref().is_none_or(|b| bic < b.0) {
            best = Some((bic, k, coefficients, trend));
        }
    }
    let (_, k, coefficients, trend) = best.expect("at least one candidate");
    let detrended = x.iter().zip(&trend).map(|(a, b)| a - b).collect();
    Ok(Detrended {
        trend,
        detrended,
        coefficients,
        terms: k,
        criterion,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn function_frequencies_follow_the_documented_order() {
        assert_eq!(trend_function_hz(1, 400.0), 1.0 / 800.0);
        assert_eq!(trend_function_hz(2, 400.0), 1.0 / 800.0);
        assert_eq!(trend_function_hz(3, 400.0), 2.0 / 800.0);
        let b = basis(8, 3);
        // column 2 = cos(pi tau), column 3 = sin(pi tau), column 4 = cos(2 pi tau)
        let tau = 3.0 / 8.0;
        let pi = std::f64::consts::PI;
        assert!((b[(3, 2)] - (pi * tau).cos()).abs() < 1e-15);
        assert!((b[(3, 3)] - (pi * tau).sin()).abs() < 1e-15);
        assert!((b[(3, 4)] - (2.0 * pi * tau).cos()).abs() < 1e-15);
    }
}
