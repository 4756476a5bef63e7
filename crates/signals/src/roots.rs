//! The roots of a real quadratic `a2 s^2 + a1 s + a0`, shared by the simulators' true
//! frozen poles (`ltvid-sim`) and the estimate's (`ltvid-analysis`): one home for the
//! formula.
//!
//! Real roots by the cancellation-free form `q = -(a1 + sign(a1) sqrt(D)) / 2`, roots
//! `q / a2` and `a0 / q` (Press et al., *Numerical Recipes*, section 5.6), `D = a1^2 - 4 a2 a0`;
//! a complex pair as `-a1 / (2 a2) ± j sqrt(-D) / (2 |a2|)`.

use num_complex::Complex64;

/// The two roots of `a2 s^2 + a1 s + a0` (`a2 != 0`): real ones in decreasing order, a
/// complex pair with the positive imaginary part first.
pub fn quadratic_roots(a2: f64, a1: f64, a0: f64) -> [Complex64; 2] {
    let disc = a1 * a1 - 4.0 * a2 * a0;
    if disc >= 0.0 {
        let q = -0.5 * (a1 + a1.signum() * disc.sqrt());
        let (r1, r2) = if q == 0.0 {
            (0.0, 0.0)
        } else {
            (q / a2, a0 / q)
        };
        let (hi, lo) = if r1 >= r2 { (r1, r2) } else { (r2, r1) };
        [Complex64::new(hi, 0.0), Complex64::new(lo, 0.0)]
    } else {
        let re = -a1 / (2.0 * a2);
        let im = (-disc).sqrt() / (2.0 * a2).abs();
        [Complex64::new(re, im), Complex64::new(re, -im)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Vieta: the roots' sum is `-a1 / a2` and their product `a0 / a2`.
    fn check_vieta(a2: f64, a1: f64, a0: f64) {
        let [r1, r2] = quadratic_roots(a2, a1, a0);
        let (sum, product) = (r1 + r2, r1 * r2);
        let scale = (a1 / a2).abs().max((a0 / a2).abs()).max(1e-300);
        assert!(
            (sum.re + a1 / a2).abs() <= 1e-12 * scale.max(1.0),
            "{a2} {a1} {a0}: sum {sum}"
        );
        assert!(
            (product.re - a0 / a2).abs() <= 1e-12 * (a0 / a2).abs().max(1e-300),
            "{a2} {a1} {a0}: product {product}"
        );
        assert!(sum.im.abs() < 1e-12 && product.im.abs() < 1e-9 * (a0 / a2).abs().max(1.0));
    }

    #[test]
    fn complex_pairs_keep_vieta_and_the_damping() {
        // The pendulum hanging down: 10 s^2 + s + 98.1, poles -0.05 ± j 3.132.
        check_vieta(10.0, 1.0, 98.1);
        let [p, q] = quadratic_roots(10.0, 1.0, 98.1);
        assert!(
            (p.re + 0.05).abs() < 1e-15 && p.im > 0.0 && q == p.conj(),
            "{p} {q}"
        );
        check_vieta(-2.0, 0.3, -5.0);
    }

    #[test]
    fn real_roots_keep_vieta_without_cancellation() {
        check_vieta(10.0, 1.0, -98.1); // the pendulum up: a saddle
        check_vieta(1.0, 1e8, 1.0); // roots -1e8 and -1e-8: the small one by a0 / q
        let [hi, lo] = quadratic_roots(1.0, 1e8, 1.0);
        assert!(
            (hi.re + 1e-8).abs() < 1e-22 && (lo.re + 1e8).abs() < 1e-6,
            "{hi} {lo}"
        );
        assert_eq!(
            quadratic_roots(1.0, 0.0, 0.0),
            [Complex64::new(0.0, 0.0); 2]
        );
    }
}
