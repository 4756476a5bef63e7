//! Restarted GMRES with right preconditioning (Saad & Schultz 1986), for the
//! frequency-domain simulation: the operator is applied matrix-free by FFTs and the
//! preconditioner is a sparse LU (faer) of its banded part.

/// Outcome of [`gmres`].
#[derive(Debug, Clone, PartialEq)]
pub struct GmresReport {
    /// Matrix-vector products done.
    pub iterations: usize,
    /// Final relative residual `|b - A x| / |b|`.
    pub relative_residual: f64,
    /// True when the tolerance was met.
    pub converged: bool,
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Solve `A x = b` with `A = apply`, right preconditioner `precondition` (`~A^-1`), from
/// `x = 0`; restart every `restart` steps, at most `max_iterations` products.
///
/// Stops early, not converged, when a whole restart cycle reduced the residual at a rate
/// that would not reach `tolerance` within the products left (restarted GMRES that
/// stagnates: an ill-conditioned operator, a frozen model near instability), instead of
/// spending the remaining products for nothing.
pub fn gmres(
    apply: &dyn Fn(&[f64]) -> Vec<f64>,
    precondition: &dyn Fn(&[f64]) -> Vec<f64>,
    b: &[f64],
    tolerance: f64,
    restart: usize,
    max_iterations: usize,
) -> (Vec<f64>, GmresReport) {
    let n = b.len();
    let b_norm = norm(b).max(f64::MIN_POSITIVE);
    let mut x = vec![0.0; n];
    let mut iterations = 0;
    let mut residual = b.to_vec();
    let mut rel = norm(&residual) / b_norm;
    while rel > tolerance && iterations < max_iterations {
        let beta = norm(&residual);
        let mut basis: Vec<Vec<f64>> = vec![residual.iter().map(|r| r / beta).collect()];
        let mut h = vec![vec![0.0; restart]; restart + 1];
        let (mut cs, mut sn) = (vec![0.0; restart], vec![0.0; restart]);
        let mut g = vec![0.0; restart + 1];
        g[0] = beta;
        let mut steps = 0;
        for j in 0..restart {
            let z = precondition(&basis[j]);
            let mut w = apply(&z);
            iterations += 1;
            for (i, v) in basis.iter().enumerate() {
                h[i][j] = dot(&w, v);
                w.iter_mut().zip(v).for_each(|(a, b)| *a -= h[i][j] * b);
            }
            h[j + 1][j] = norm(&w);
            givens_column(&mut h, &mut cs, &mut sn, j);
            g[j + 1] = -sn[j] * g[j];
            g[j] *= cs[j];
            steps = j + 1;
            let next_norm = norm(&w);
            if (g[j + 1].abs() / b_norm) <= tolerance
                || iterations >= max_iterations
                || next_norm == 0.0
            {
                break;
            }
            basis.push(w.iter().map(|v| v / next_norm).collect());
        }
        // x += M^-1 V y.
        let dx = precondition(&krylov_update(&h, &g, &basis, steps, n));
        x.iter_mut().zip(&dx).for_each(|(a, b)| *a += b);
        let ax = apply(&x);
        iterations += 1;
        residual = b.iter().zip(&ax).map(|(a, c)| a - c).collect();
        let before = rel;
        rel = norm(&residual) / b_norm;
        if steps == restart && rel > tolerance {
            let cycles_left = (max_iterations.saturating_sub(iterations) / (restart + 1)) as f64;
            let rate = (rel / before).min(1.0);
            if rel * rate.powf(cycles_left) > tolerance {
                break;
            }
        }
    }
    (
        x,
        GmresReport {
            iterations,
            relative_residual: rel,
            converged: rel <= tolerance,
        },
    )
}

/// Column `j` of the Hessenberg matrix `h` rotated by the previous Givens rotations, then
/// the rotation `(cs[j], sn[j])` that zeroes its subdiagonal entry, applied.
fn givens_column(h: &mut [Vec<f64>], cs: &mut [f64], sn: &mut [f64], j: usize) {
    for i in 0..j {
        let t = cs[i] * h[i][j] + sn[i] * h[i + 1][j];
        h[i + 1][j] = -sn[i] * h[i][j] + cs[i] * h[i + 1][j];
        h[i][j] = t;
    }
    let r = (h[j][j] * h[j][j] + h[j + 1][j] * h[j + 1][j]).sqrt();
    (cs[j], sn[j]) = if r == 0.0 {
        (1.0, 0.0)
    } else {
        (h[j][j] / r, h[j + 1][j] / r)
    };
    h[j][j] = r;
    h[j + 1][j] = 0.0;
}

/// `V y` of length `n` with `y` the Krylov coefficients of the first `steps` basis
/// vectors, by back substitution in the triangular `h` against the rotated `g`.
fn krylov_update(
    h: &[Vec<f64>],
    g: &[f64],
    basis: &[Vec<f64>],
    steps: usize,
    n: usize,
) -> Vec<f64> {
    let mut y = vec![0.0; steps];
    for i in (0..steps).rev() {
        let s: f64 = (i + 1..steps).map(|k| h[i][k] * y[k]).sum();
        y[i] = (g[i] - s) / h[i][i];
    }
    let mut update = vec![0.0; n];
    for (k, v) in basis.iter().take(steps).enumerate() {
        update.iter_mut().zip(v).for_each(|(u, b)| *u += y[k] * b);
    }
    update
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_nonsymmetric_system_against_a_dense_oracle() {
        let n = 60;
        let a: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| {
                        if i == j {
                            4.0 + i as f64 * 0.01
                        } else {
                            1.0 / (1.0 + (i as f64 - 2.0 * j as f64).abs())
                        }
                    })
                    .collect()
            })
            .collect();
        let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.3).sin()).collect();
        let apply = |x: &[f64]| -> Vec<f64> { a.iter().map(|row| dot(row, x)).collect() };
        let diag =
            |x: &[f64]| -> Vec<f64> { x.iter().enumerate().map(|(i, v)| v / a[i][i]).collect() };
        let (x, report) = gmres(&apply, &diag, &b, 1e-12, 20, 500);
        assert!(report.converged, "{report:?}");
        let residual: f64 = apply(&x)
            .iter()
            .zip(&b)
            .map(|(p, q)| (p - q).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(residual < 1e-10 * norm(&b));
        // Dense oracle: faer LU.
        let m = faer::Mat::from_fn(n, n, |i, j| a[i][j]);
        let rhs = faer::Mat::from_fn(n, 1, |i, _| b[i]);
        use faer::linalg::solvers::Solve;
        let exact = m.partial_piv_lu().solve(&rhs);
        for i in 0..n {
            assert!((x[i] - exact[(i, 0)]).abs() < 1e-10);
        }
    }

    #[test]
    fn gives_up_on_a_stagnating_system_after_one_cycle() {
        // The cyclic shift: the Krylov space of e_1 of dimension m < n holds no better
        // approximation than 0, so restarted GMRES makes no progress in any cycle.
        let n = 100;
        let shift = |x: &[f64]| -> Vec<f64> { (0..n).map(|i| x[(i + n - 1) % n]).collect() };
        let identity = |x: &[f64]| -> Vec<f64> { x.to_vec() };
        let mut b = vec![0.0; n];
        b[0] = 1.0;
        let (_, report) = gmres(&shift, &identity, &b, 1e-10, 20, 1000);
        assert!(!report.converged);
        assert!((report.relative_residual - 1.0).abs() < 1e-12, "{report:?}");
        assert_eq!(report.iterations, 21, "one cycle, not the 1000 allowed");
        // With a restart as long as the system it converges (n products).
        let (x, report) = gmres(&shift, &identity, &b, 1e-10, n, 1000);
        assert!(report.converged, "{report:?}");
        assert!((x[n - 1] - 1.0).abs() < 1e-10);
    }
}
