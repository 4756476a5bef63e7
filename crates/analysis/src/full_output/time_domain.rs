//! Time-domain simulation of an LTV ODE from rest,
//!
//! ```text
//! sum_{n=0}^{na} a_n(t) y^(n)(t) = sum_{m=0}^{nb} b_m(t) u^(m)(t),   nb <= na,
//! ```
//!
//! with the coefficients given at every sample. At each sample the frozen transfer function
//! `B(s) / A(s)` (normalised by `a_na`) is realised in observer canonical form
//!
//! ```text
//! x' = F(t) x + G(t) u,   y = x_1 + d(t) u,
//! F = [-alpha_{na-1} 1 0 ...; -alpha_{na-2} 0 1 ...; ...; -alpha_0 0 ... 0],
//! G = [c_{na-1}, ..., c_0]',   d = beta_na,   c_i = beta_i - d alpha_i,
//! ```
//!
//! (`alpha_n = a_n / a_na`, `beta_m = b_m / a_na`), and integrated by the trapezoidal rule
//! with the input linear between samples:
//! `(I - h/2 F_{k+1}) x_{k+1} = (I + h/2 F_k) x_k + h/2 (G_{k+1} u_{k+1} + G_k u_k)`.
//! The rule is A-stable and of second order (`time_domain` tests measure it). For constant
//! coefficients the realisation is exact; for varying ones it differs from the ODE by terms
//! in the coefficients' derivatives, small when they vary slowly against the dynamics (the
//! assumption of the whole method).

use nalgebra::{Const, DimMin, SMatrix, SVector, ToTypenum};

use crate::error::{AnalysisError, Result, check_finite};

/// The response `y_d` of the ODE with coefficient trajectories `a[n][k]`, `b[m][k]` (one
/// value per sample of `u`) to `u`, from rest, at sample time `ts`. Errors: unequal
/// lengths, `nb > na` or `na > 4`, a non-finite value, a leading coefficient `a_na` that is
/// zero at some sample, and a response that is not finite (a frozen model unstable long
/// enough to overflow).
pub fn simulate_from_rest(a: &[Vec<f64>], b: &[Vec<f64>], u: &[f64], ts: f64) -> Result<Vec<f64>> {
    check_finite("input", u)?;
    if a.is_empty() {
        return Err(AnalysisError::Empty("output coefficients"));
    }
    let (na, nb) = (a.len() - 1, b.len().saturating_sub(1));
    if b.len() > a.len() || na > 4 {
        return Err(AnalysisError::UnsupportedOrders { na, nb });
    }
    if !(ts.is_finite() && ts > 0.0) {
        return Err(AnalysisError::InvalidSetting {
            what: "sample time (positive)",
            value: ts,
        });
    }
    for series in a.iter().chain(b) {
        check_finite("coefficient trajectory", series)?;
        if series.len() != u.len() {
            return Err(AnalysisError::LengthMismatch {
                what: "coefficient trajectory and input",
                left: series.len(),
                right: u.len(),
            });
        }
    }
    if let Some(k) = a[na].iter().position(|v| *v == 0.0) {
        return Err(AnalysisError::DegenerateLeading { t_s: k as f64 * ts });
    }
    let y = match na {
        0 => (0..u.len()).map(|k| b[0][k] / a[0][k] * u[k]).collect(),
        1 => trapezoid::<1>(a, b, u, ts),
        2 => trapezoid::<2>(a, b, u, ts),
        3 => trapezoid::<3>(a, b, u, ts),
        _ => trapezoid::<4>(a, b, u, ts),
    };
    check_finite("simulated output", &y)?;
    Ok(y)
}

/// The observer canonical realisation `(F, G, d)` at sample `k`.
fn realisation<const N: usize>(
    a: &[Vec<f64>],
    b: &[Vec<f64>],
    k: usize,
) -> (SMatrix<f64, N, N>, SVector<f64, N>, f64) {
    let lead = a[N][k];
    let beta = |m: usize| b.get(m).map_or(0.0, |s| s[k] / lead);
    let d = beta(N);
    let mut f = SMatrix::<f64, N, N>::zeros();
    let mut g = SVector::<f64, N>::zeros();
    for row in 0..N {
        let power = N - 1 - row;
        let alpha = a[power][k] / lead;
        f[(row, 0)] = -alpha;
        if row + 1 < N {
            f[(row, row + 1)] = 1.0;
        }
        g[row] = beta(power) - d * alpha;
    }
    (f, g, d)
}

fn trapezoid<const N: usize>(a: &[Vec<f64>], b: &[Vec<f64>], u: &[f64], ts: f64) -> Vec<f64>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>> + ToTypenum,
{
    let identity = SMatrix::<f64, N, N>::identity();
    let half = 0.5 * ts;
    let mut x = SVector::<f64, N>::zeros();
    let (mut f, mut g, mut d) = realisation::<N>(a, b, 0);
    let mut y = Vec::with_capacity(u.len());
    y.push(x[0] + d * u[0]);
    for k in 1..u.len() {
        let (f_next, g_next, d_next) = realisation::<N>(a, b, k);
        let rhs = (identity + f * half) * x + (g_next * u[k] + g * u[k - 1]) * half;
        x = match (identity - f_next * half).lu().solve(&rhs) {
            Some(next) => next,
            None => SVector::<f64, N>::repeat(f64::NAN),
        };
        (f, g, d) = (f_next, g_next, d_next);
        y.push(x[0] + d * u[k]);
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `tau y' + y = K u` for a unit step: `y = K (1 - exp(-t / tau))`, and the error halves
    /// twice over when the step halves (second order).
    #[test]
    fn a_first_order_step_follows_the_exponential_to_second_order() {
        let (tau, gain, horizon) = (2.0, 3.0, 10.0);
        let error = |ts: f64| {
            let n = (horizon / ts) as usize + 1;
            let a = vec![vec![1.0; n], vec![tau; n]];
            let b = vec![vec![gain; n]];
            // A ramp into the step over the first sample: the input linear between samples.
            let u: Vec<f64> = (0..n).map(|k| if k == 0 { 0.0 } else { 1.0 }).collect();
            let y = simulate_from_rest(&a, &b, &u, ts).unwrap();
            // Exact response to the ramp 0 -> 1 over [0, ts] then 1.
            let exact = |t: f64| {
                let ramp = |s: f64| gain * (s - tau * (1.0 - (-s / tau).exp())) / ts;
                ramp(t) - if t > ts { ramp(t - ts) } else { 0.0 }
            };
            (0..n)
                .map(|k| (y[k] - exact(k as f64 * ts)).abs())
                .fold(0.0, f64::max)
        };
        let (coarse, fine, finer) = (error(0.2), error(0.1), error(0.05));
        assert!(coarse < 4e-3, "{coarse}");
        for ratio in [coarse / fine, fine / finer] {
            assert!((3.5..4.5).contains(&ratio), "order ratio {ratio}");
        }
    }

    /// A proper second-order model `(s^2 + 2 s + 5) y = (s^2 + 1) u` under a sine at
    /// 1 rad/s settles to the frozen response: the numerator's zero at `j` nulls it, while
    /// the feed-through `d = 1` passes the sine at twice the frequency whole.
    #[test]
    fn a_proper_model_settles_to_its_frequency_response() {
        let ts = 0.005;
        let n = 8000;
        let a = vec![vec![5.0; n], vec![2.0; n], vec![1.0; n]];
        let b = vec![vec![1.0; n], vec![0.0; n], vec![1.0; n]];
        for (w, expected) in [(1.0, 0.0), (2.0, (3.0f64).hypot(0.0) / (1.0f64).hypot(4.0))] {
            let u: Vec<f64> = (0..n).map(|k| (w * k as f64 * ts).sin()).collect();
            let y = simulate_from_rest(&a, &b, &u, ts).unwrap();
            let tail = &y[n / 2..];
            let amplitude = tail.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(
                (amplitude - expected).abs() < 2e-3,
                "w {w}: {amplitude} vs {expected}"
            );
        }
    }

    #[test]
    fn bad_orders_and_a_zero_leading_coefficient_are_errors() {
        let u = vec![1.0; 4];
        let err = simulate_from_rest(&[vec![1.0; 4]], &[vec![1.0; 4], vec![1.0; 4]], &u, 0.1);
        assert!(matches!(
            err,
            Err(AnalysisError::UnsupportedOrders { na: 0, nb: 1 })
        ));
        let err = simulate_from_rest(
            &[vec![1.0; 4], vec![1.0, 1.0, 0.0, 1.0]],
            &[vec![1.0; 4]],
            &u,
            0.1,
        );
        assert!(
            matches!(err, Err(AnalysisError::DegenerateLeading { t_s }) if (t_s - 0.2).abs() < 1e-12)
        );
        let err = simulate_from_rest(&[vec![1.0; 3], vec![1.0; 4]], &[vec![1.0; 4]], &u, 0.1);
        assert!(matches!(err, Err(AnalysisError::LengthMismatch { .. })));
    }
}
