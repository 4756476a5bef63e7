//! The whole output in its units, not only its small-signal part (`docs/method.md`, "The
//! full-output model"):
//!
//! ```text
//! y(t) = h(p(t)) + y_d(t),      sum_n a_n(p(t)) y_d^(n) = sum_m b_m(p(t)) u^(m),
//! ```
//!
//! with `h` the static map of the scheduling variable (a cell's open-circuit voltage of its
//! state of charge), `y_d` the LPV model's response to the whole input from rest.
//!
//! - [`time_domain`]: `y_d` for coefficient trajectories given at every sample (a frozen-time
//!   state-space realisation, integrated by the trapezoidal rule).
//! - [`static_map`]: `h(p)` as a penalised linear spline (P-spline) with its smoothing chosen
//!   by generalised cross-validation, and its std.
//! - [`circuit`]: the circuit `R0 + n RC` a frozen impedance is, where its poles allow.
//! - [`ecm`]: the battery engineer's baseline, an equivalent circuit `R0 + n RC` whose
//!   parameters are polynomials in `p`, fitted by Levenberg-Marquardt.

pub mod circuit;
pub mod ecm;
pub mod static_map;
pub mod time_domain;

/// The columns `s_j` of a square root of a symmetric positive semi-definite covariance,
/// `C = sum_j s_j s_j'` (its eigenvectors scaled by the root of their eigenvalues, negative
/// rounding clamped to zero): the one-sigma directions a band is propagated along.
pub fn covariance_root(covariance: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n = covariance.len();
    let matrix =
        nalgebra::DMatrix::from_fn(n, n, |i, j| 0.5 * (covariance[i][j] + covariance[j][i]));
    let eigen = matrix.symmetric_eigen();
    (0..n)
        .map(|j| {
            let scale = eigen.eigenvalues[j].max(0.0).sqrt();
            eigen
                .eigenvectors
                .column(j)
                .iter()
                .map(|v| v * scale)
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_covariance_root_rebuilds_the_covariance() {
        let covariance = vec![
            vec![4.0, 1.2, 0.0],
            vec![1.2, 1.0, -0.3],
            vec![0.0, -0.3, 0.5],
        ];
        let root = super::covariance_root(&covariance);
        for i in 0..3 {
            for j in 0..3 {
                let rebuilt: f64 = root.iter().map(|s| s[i] * s[j]).sum();
                assert!(
                    (rebuilt - covariance[i][j]).abs() < 1e-12,
                    "{i} {j}: {rebuilt}"
                );
            }
        }
    }
}
