//! Frozen frequency responses `G(t, jw) = B(t, jw) / A(t, jw)` of an estimate (an impedance
//! when the input is a current and the output a voltage), with linearised posterior std:
//!
//! ```text
//! dG/da_n = -G (jw)^n / A,   dG/db_m = (jw)^m / A,
//! var Re G = Re(g)' Sigma(t) Re(g),   var Im G = Im(g)' Sigma(t) Im(g),
//! ```
//!
//! with `Sigma(t)` the posterior covariance of the coefficients at `t`
//! ([`LtvEstimate::coefficient_covariance`]).

use std::f64::consts::PI;

use num_complex::Complex64;

use ltvid_estimator::{LtvEstimate, polynomial_at};

use crate::error::{AnalysisError, Result, check_finite};
use crate::poles::{input_polynomial, linearised_std, output_polynomial};

/// One value of a frozen response with its posterior std.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrozenValue {
    /// Time, s.
    pub t_s: f64,
    /// Frequency, Hz.
    pub f_hz: f64,
    /// `sign B(t, jw) / A(t, jw)`.
    pub value: Complex64,
    /// Posterior std of the real part.
    pub std_re: f64,
    /// Posterior std of the imaginary part.
    pub std_im: f64,
}

/// The gradient of `G = B(s) / A(s)` over `(a_0..a_na, b_0..b_nb)` (the covariance's
/// order), given `A(s)` and `B(s)`: `dG/da_n = -G s^n / A`, `dG/db_m = s^m / A`.
pub(crate) fn response_gradient(
    (a_s, b_s): (Complex64, Complex64),
    s: Complex64,
    (na, nb): (usize, usize),
) -> Vec<Complex64> {
    let g = b_s / a_s;
    (0..=na)
        .map(|n| -g * s.powu(n as u32) / a_s)
        .chain((0..=nb).map(|m| s.powu(m as u32) / a_s))
        .collect()
}

/// `sign B / A` of `estimate` at every pair of `times` (s) and `frequencies_hz`
/// (time-major), with linearised std; `sign = -1` gives the impedance of a cell whose
/// current is positive on discharge.
pub fn frozen_response(
    estimate: &LtvEstimate,
    times: &[f64],
    frequencies_hz: &[f64],
    sign: f64,
) -> Result<Vec<FrozenValue>> {
    if times.is_empty() || frequencies_hz.is_empty() {
        return Err(AnalysisError::Empty(
            "times or frequencies of the frozen response",
        ));
    }
    check_finite("frozen-response times", times)?;
    check_finite("frozen-response frequencies", frequencies_hz)?;
    let (na, nb) = estimate.orders();
    let mut out = Vec::with_capacity(times.len() * frequencies_hz.len());
    for &t in times {
        let a = output_polynomial(estimate, t)?;
        let b = input_polynomial(estimate, t)?;
        let covariance = estimate.coefficient_covariance(t);
        for &f in frequencies_hz {
            let s = Complex64::new(0.0, 2.0 * PI * f);
            let (a_s, b_s) = (polynomial_at(&a, s), polynomial_at(&b, s));
            if a_s.norm() == 0.0 {
                return Err(AnalysisError::DegenerateLeading { t_s: t });
            }
            let g = b_s / a_s;
            let gradient: Vec<Complex64> = response_gradient((a_s, b_s), s, (na, nb))
                .into_iter()
                .map(|d| d * sign)
                .collect();
            let (std_re, std_im) = linearised_std(&gradient, &covariance);
            out.push(FrozenValue {
                t_s: t,
                f_hz: f,
                value: g * sign,
                std_re,
                std_im,
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each entry of the gradient against a central difference of `B/A` in that coefficient.
    #[test]
    fn the_gradient_is_the_finite_difference_of_b_over_a() {
        let (a, b) = ([98.1, 1.0, 10.0], [1.0, 0.3]);
        let s = Complex64::new(0.0, 2.0 * PI * 0.7);
        let gradient = response_gradient((polynomial_at(&a, s), polynomial_at(&b, s)), s, (2, 1));
        let h = 1e-6;
        for (k, expected) in gradient.iter().enumerate() {
            let (mut up, mut down) = ((a, b), (a, b));
            if k < 3 {
                up.0[k] += h;
                down.0[k] -= h;
            } else {
                up.1[k - 3] += h;
                down.1[k - 3] -= h;
            }
            let g = |(a, b): ([f64; 3], [f64; 2])| polynomial_at(&b, s) / polynomial_at(&a, s);
            let difference = (g(up) - g(down)) / (2.0 * h);
            assert!(
                (difference - expected).norm() < 1e-6 * expected.norm().max(1e-12),
                "{k}: {difference} vs {expected}"
            );
        }
    }
}
