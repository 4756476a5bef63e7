//! Frozen transfer functions: poles and zeros over time, tracked into continuous branches,
//! with linearised posterior standard deviations.
//!
//! At time `t` the frozen transfer function is `B(t, s) / A(t, s)`,
//! `A(t, s) = sum_n a_n(t) s^n`, `B(t, s) = sum_m b_m(t) s^m`. Its poles are the roots of
//! `A`: closed form for degree 1 and 2, eigenvalues of the companion matrix (faer) above.
//! A perturbation `da` moves a simple root `p` by `dp = -sum_n p^n da_n / A'(p)`; with the
//! posterior covariance `C` of the coefficients, `var(Re p) = g_re' C g_re` and
//! `var(Im p) = g_im' C g_im` for `g = -p^n / A'(p)`. Near a double root `A'(p) -> 0` and
//! the poles are infinitely sensitive: compare poles on an absolute scale.

use faer::Mat;
use num_complex::Complex64;

use ltvid_estimator::{Coefficient, LtvEstimate};

use crate::error::{AnalysisError, Result, check_finite};

/// Roots of `sum_n c[n] s^n` (`c` in ascending powers). Complex pairs come with the
/// positive imaginary part first; real roots of a quadratic in decreasing order.
pub fn polynomial_roots(ascending: &[f64]) -> Result<Vec<Complex64>> {
    check_finite("polynomial coefficients", ascending)?;
    let degree = ascending.len() - 1;
    let lead = ascending[degree];
    if degree == 0 {
        return Ok(Vec::new());
    }
    if lead == 0.0 {
        return Err(AnalysisError::DegenerateLeading { t_s: f64::NAN });
    }
    Ok(match degree {
        1 => vec![Complex64::new(-ascending[0] / lead, 0.0)],
        2 => ltvid_signals::quadratic_roots(lead, ascending[1], ascending[0]).to_vec(),
        _ => {
            // Companion matrix of the monic polynomial.
            let n = degree;
            let companion = Mat::from_fn(n, n, |i, j| {
                if i == 0 {
                    -ascending[n - 1 - j] / lead
                } else if i == j + 1 {
                    1.0
                } else {
                    0.0
                }
            });
            let mut roots = companion
                .eigenvalues()
                .map_err(|_| AnalysisError::RootsNotConverged { degree })?;
            roots.sort_by(|a, b| b.re.total_cmp(&a.re).then(b.im.total_cmp(&a.im)));
            roots
        }
    })
}

/// Reorder the roots at each time so that branch `b` is continuous: at every step the
/// assignment to the previous roots with the smallest total distance is taken (all
/// permutations up to 6 roots, greedy above). Returns branch-major `[branch][time]`.
///
/// Every time must hold as many roots as the first (`LengthMismatch` otherwise).
pub fn track_roots(roots: &[Vec<Complex64>]) -> Result<Vec<Vec<Complex64>>> {
    let Some(first) = roots.first() else {
        return Ok(Vec::new());
    };
    let count = first.len();
    if let Some(ragged) = roots.iter().find(|r| r.len() != count) {
        return Err(AnalysisError::LengthMismatch {
            what: "roots per time (track_roots)",
            left: count,
            right: ragged.len(),
        });
    }
    let mut branches: Vec<Vec<Complex64>> = first.iter().map(|r| vec![*r]).collect();
    for step in roots.iter().skip(1) {
        let previous: Vec<Complex64> = branches
            .iter()
            .map(|b| *b.last().expect("non-empty"))
            .collect();
        let order = best_assignment(&previous, step);
        for (b, idx) in order.into_iter().enumerate().take(count) {
            branches[b].push(step[idx]);
        }
    }
    Ok(branches)
}

fn best_assignment(previous: &[Complex64], current: &[Complex64]) -> Vec<usize> {
    let n = previous.len();
    if n <= 6 {
        let mut best = (f64::INFINITY, (0..n).collect::<Vec<_>>());
        let mut perm: Vec<usize> = (0..n).collect();
        permute(&mut perm, 0, &mut |p| {
            let cost: f64 = p
                .iter()
                .enumerate()
                .map(|(b, i)| (previous[b] - current[*i]).norm())
                .sum();
            if cost < best.0 {
                best = (cost, p.to_vec());
            }
        });
        best.1
    } else {
        let mut used = vec![false; n];
        previous
            .iter()
            .map(|p| {
                let (idx, _) = current
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| !used[*i])
                    .map(|(i, c)| (i, (p - c).norm()))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .expect("as many current roots as branches");
                used[idx] = true;
                idx
            })
            .collect()
    }
}

fn permute(items: &mut Vec<usize>, k: usize, visit: &mut impl FnMut(&[usize])) {
    if k == items.len() {
        visit(items);
        return;
    }
    for i in k..items.len() {
        items.swap(k, i);
        permute(items, k + 1, visit);
        items.swap(k, i);
    }
}

/// Linearised standard deviations `(std Re p, std Im p)` of a simple root `p` of
/// `sum c[n] s^n` for the coefficient covariance `cov` (ascending powers).
///
/// `cov` must be square with one row per coefficient (`LengthMismatch` otherwise).
pub fn root_std(ascending: &[f64], cov: &[Vec<f64>], p: Complex64) -> Result<(f64, f64)> {
    if let Some(row) = std::iter::once(cov.len())
        .chain(cov.iter().map(Vec::len))
        .find(|len| *len != ascending.len())
    {
        return Err(AnalysisError::LengthMismatch {
            what: "covariance rows or columns against coefficients (root_std)",
            left: row,
            right: ascending.len(),
        });
    }
    let derivative: Complex64 = ascending
        .iter()
        .enumerate()
        .skip(1)
        .map(|(n, c)| *c * n as f64 * p.powu(n as u32 - 1))
        .sum();
    let g: Vec<Complex64> = (0..ascending.len())
        .map(|n| -p.powu(n as u32) / derivative)
        .collect();
    Ok(linearised_std(&g, cov))
}

/// `(std Re q, std Im q)` of a complex quantity `q` with gradient `g` (complex, over real
/// coefficients) and coefficient covariance `cov`: `sqrt(Re(g)' cov Re(g))` and
/// `sqrt(Im(g)' cov Im(g))`. Shared by the frozen poles and the frozen responses.
pub(crate) fn linearised_std(g: &[Complex64], cov: &[Vec<f64>]) -> (f64, f64) {
    let quad = |part: &dyn Fn(Complex64) -> f64| -> f64 {
        let mut acc = 0.0;
        for (i, gi) in g.iter().enumerate() {
            for (j, gj) in g.iter().enumerate() {
                acc += part(*gi) * cov[i][j] * part(*gj);
            }
        }
        acc.max(0.0).sqrt()
    };
    (quad(&|z| z.re), quad(&|z| z.im))
}

/// Frozen poles of an estimate on a time grid, tracked, with their std.
#[derive(Debug, Clone, PartialEq)]
pub struct PoleTracks {
    /// The times, s.
    pub times: Vec<f64>,
    /// `branches[b][i]`: pole of branch `b` at `times[i]`.
    pub branches: Vec<Vec<Complex64>>,
    /// Posterior std of the real parts, `[b][i]`.
    pub std_re: Vec<Vec<f64>>,
    /// Posterior std of the imaginary parts, `[b][i]`.
    pub std_im: Vec<Vec<f64>>,
}

impl PoleTracks {
    /// The largest real part of any frozen pole at any time (`-inf` without poles): above
    /// zero, the frozen system is unstable somewhere.
    pub fn largest_real_part(&self) -> f64 {
        self.branches
            .iter()
            .flatten()
            .map(|p| p.re)
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// The pole-zero pairs that cancel: per time, the first pole with a zero of `zeros`
    /// (`zeros[branch][time]`, as [`frozen_zeros`] gives them) within `within_std` of the
    /// pole's posterior std (the root of the sum of its real and imaginary variances) or
    /// within `within_relative` of its magnitude, as `(t, zero, distance, pole)`; and the
    /// share of the times that have one.
    pub fn cancelling(
        &self,
        zeros: &[Vec<Complex64>],
        (within_std, within_relative): (f64, f64),
    ) -> (Vec<CancellingPair>, f64) {
        let pairs: Vec<CancellingPair> = self
            .times
            .iter()
            .enumerate()
            .filter_map(|(i, t)| {
                (0..self.branches.len()).find_map(|b| {
                    let pole = self.branches[b][i];
                    let std = self.std_re[b][i].hypot(self.std_im[b][i]);
                    let reach = (within_std * std).max(within_relative * pole.norm());
                    zeros
                        .iter()
                        .filter_map(|branch| branch.get(i))
                        .find_map(|zero| {
                            let distance = (pole - zero).norm();
                            (distance <= reach).then_some((*t, *zero, distance, pole))
                        })
                })
            })
            .collect();
        let share = pairs.len() as f64 / self.times.len().max(1) as f64;
        (pairs, share)
    }
}

/// A frozen pole and the zero that cancels it: `(t, zero, distance, pole)`.
pub type CancellingPair = (f64, Complex64, f64, Complex64);

/// The `a` coefficients of an estimate at `t`, ascending.
pub fn output_polynomial(estimate: &LtvEstimate, t: f64) -> Result<Vec<f64>> {
    let (na, _) = estimate.orders();
    (0..=na)
        .map(|n| Ok(estimate.coefficient(Coefficient::a(n), t)?))
        .collect()
}

/// The `b` coefficients of an estimate at `t`, ascending.
pub fn input_polynomial(estimate: &LtvEstimate, t: f64) -> Result<Vec<f64>> {
    let (_, nb) = estimate.orders();
    (0..=nb)
        .map(|m| Ok(estimate.coefficient(Coefficient::b(m), t)?))
        .collect()
}

/// Frozen poles (roots of `A(t, s)`) of `estimate` at `times`, tracked into branches, with
/// linearised posterior std.
pub fn frozen_poles(estimate: &LtvEstimate, times: &[f64]) -> Result<PoleTracks> {
    if times.is_empty() {
        return Err(AnalysisError::Empty("time grid"));
    }
    check_finite("time grid", times)?;
    let (na, _) = estimate.orders();
    let mut raw = Vec::with_capacity(times.len());
    let mut polys = Vec::with_capacity(times.len());
    for t in times {
        let a = output_polynomial(estimate, *t)?;
        let roots = polynomial_roots(&a).map_err(|e| match e {
            AnalysisError::DegenerateLeading { .. } => AnalysisError::DegenerateLeading { t_s: *t },
            other => other,
        })?;
        raw.push(roots);
        polys.push(a);
    }
    let branches = track_roots(&raw)?;
    let mut std_re = vec![Vec::with_capacity(times.len()); branches.len()];
    let mut std_im = std_re.clone();
    for (i, t) in times.iter().enumerate() {
        let full = estimate.coefficient_covariance(*t);
        let cov: Vec<Vec<f64>> = (0..=na)
            .map(|r| (0..=na).map(|c| full[r][c]).collect())
            .collect();
        for (b, branch) in branches.iter().enumerate() {
            let (sr, si) = root_std(&polys[i], &cov, branch[i])?;
            std_re[b].push(sr);
            std_im[b].push(si);
        }
    }
    Ok(PoleTracks {
        times: times.to_vec(),
        branches,
        std_re,
        std_im,
    })
}

/// Frozen zeros (roots of `B(t, s)`) at `times`, tracked, branch-major.
pub fn frozen_zeros(estimate: &LtvEstimate, times: &[f64]) -> Result<Vec<Vec<Complex64>>> {
    if times.is_empty() {
        return Err(AnalysisError::Empty("time grid"));
    }
    let raw = times
        .iter()
        .map(|t| polynomial_roots(&input_polynomial(estimate, *t)?))
        .collect::<Result<Vec<_>>>()?;
    track_roots(&raw)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_forms_against_hand_computed_roots() {
        // s^2 + 2 s + 5 = 0: -1 +- 2j.
        let r = polynomial_roots(&[5.0, 2.0, 1.0]).unwrap();
        assert!((r[0] - Complex64::new(-1.0, 2.0)).norm() < 1e-15);
        assert!((r[1] - Complex64::new(-1.0, -2.0)).norm() < 1e-15);
        // 10 s^2 + s - 98.1 = 0 (pendulum up): (-1 +- sqrt(1 + 3924)) / 20.
        let r = polynomial_roots(&[-98.1, 1.0, 10.0]).unwrap();
        let sq = (1.0f64 + 3924.0).sqrt();
        assert!((r[0].re - (-1.0 + sq) / 20.0).abs() < 1e-14 && r[0].im == 0.0);
        assert!((r[1].re - (-1.0 - sq) / 20.0).abs() < 1e-14);
        assert_eq!(
            polynomial_roots(&[3.0, 2.0]).unwrap(),
            vec![Complex64::new(-1.5, 0.0)]
        );
        assert!(matches!(
            polynomial_roots(&[1.0, 2.0, 0.0]),
            Err(AnalysisError::DegenerateLeading { .. })
        ));
        assert!(polynomial_roots(&[1.0, f64::NAN]).is_err());
    }

    #[test]
    fn companion_eigenvalues_for_degree_three_match_the_known_roots() {
        // (s + 1)(s + 2)(s^2... ) -> (s + 1)(s^2 + 2 s + 10) = s^3 + 3 s^2 + 12 s + 10.
        let r = polynomial_roots(&[10.0, 12.0, 3.0, 1.0]).unwrap();
        let expected = [
            Complex64::new(-1.0, 3.0),
            Complex64::new(-1.0, -3.0),
            Complex64::new(-1.0, 0.0),
        ];
        for e in expected {
            let nearest = r
                .iter()
                .map(|x| (x - e).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(nearest < 1e-12, "{e} not among {r:?}");
        }
        // Residual check on a random-ish quartic.
        let c = [2.0, -3.0, 0.5, 1.5, 0.7];
        for root in polynomial_roots(&c).unwrap() {
            let value: Complex64 = c
                .iter()
                .enumerate()
                .map(|(n, a)| *a * root.powu(n as u32))
                .sum();
            assert!(value.norm() < 1e-10, "residual {value}");
        }
    }

    #[test]
    fn tracking_keeps_branches_continuous_through_a_crossing() {
        // Two real roots crossing: p1 = t, p2 = 1 - t, sorted descending at each time (so the
        // raw order swaps at t = 0.5); tracking must keep p1 = t increasing.
        let times: Vec<f64> = (0..=20).map(|i| i as f64 / 20.0).collect();
        let raw: Vec<Vec<Complex64>> = times
            .iter()
            .map(|t| {
                let mut r = vec![Complex64::new(*t, 0.01), Complex64::new(1.0 - t, -0.01)];
                r.sort_by(|a, b| b.re.total_cmp(&a.re));
                r
            })
            .collect();
        let branches = track_roots(&raw).unwrap();
        let rising = if branches[0][0].re < 0.5 { 0 } else { 1 };
        for (i, t) in times.iter().enumerate() {
            assert!((branches[rising][i].re - t).abs() < 1e-12);
            assert!((branches[1 - rising][i].re - (1.0 - t)).abs() < 1e-12);
        }
    }

    #[test]
    fn root_sensitivity_matches_finite_differences() {
        let c = [98.1, 1.0, 10.0];
        let p = polynomial_roots(&c).unwrap()[0];
        // Unit variance on a0 only: std of p equals |dp/da0|.
        let cov = vec![vec![1.0, 0.0, 0.0], vec![0.0; 3], vec![0.0; 3]];
        let (sr, si) = root_std(&c, &cov, p).unwrap();
        let h = 1e-6;
        let p2 = polynomial_roots(&[98.1 + h, 1.0, 10.0]).unwrap()[0];
        let d = (p2 - p) / h;
        assert!((sr - d.re.abs()).abs() < 1e-6 && (si - d.im.abs()).abs() < 1e-6);
    }

    #[test]
    fn ragged_roots_and_covariances_are_errors_not_panics() {
        let one = vec![Complex64::new(-1.0, 0.0)];
        let two = vec![Complex64::new(-1.0, 0.0), Complex64::new(-2.0, 0.0)];
        let err = track_roots(&[two.clone(), one]).unwrap_err().to_string();
        assert!(err.contains("lengths differ (2 vs 1)"), "{err}");
        let c = [2.0, 3.0, 1.0];
        let ragged = vec![vec![1.0, 0.0, 0.0], vec![0.0; 2], vec![0.0; 3]];
        let err = root_std(&c, &ragged, two[0]).unwrap_err().to_string();
        assert!(err.contains("lengths differ (2 vs 3)"), "{err}");
        assert!(root_std(&c, &ragged[..2], two[0]).is_err());
    }
}
