//! The frozen poles' standard deviations through the posterior's cross terms: against an
//! oracle that differentiates the roots numerically and takes the whole quadratic form,
//! and against Monte Carlo draws of correlated coefficients. A covariance kept to its
//! diagonal moves the std far outside these tolerances (checked below on the same data:
//! the oracle would tell the two apart).

use ltvid_analysis::{frozen_poles, polynomial_roots, root_std};
use ltvid_estimator::{Coefficient, LtvEstimator};
use ltvid_signals::MultisineSpec;
use ltvid_sim::{GeneralLtv, simulate_general_ltv};
use num_complex::Complex64;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

/// The root of `ascending` nearest `p` after the coefficients moved by `delta`.
fn root_near(ascending: &[f64], p: Complex64) -> Complex64 {
    polynomial_roots(ascending)
        .unwrap()
        .into_iter()
        .min_by(|a, b| (a - p).norm().total_cmp(&(b - p).norm()))
        .unwrap()
}

/// `(std Re p, std Im p)` by central differences of the roots and the full quadratic form
/// `g' C g` (`diagonal_only`: the cross terms dropped, the mutation this test guards).
fn oracle_std(
    ascending: &[f64],
    cov: &[Vec<f64>],
    p: Complex64,
    diagonal_only: bool,
) -> (f64, f64) {
    let gradient: Vec<Complex64> = (0..ascending.len())
        .map(|n| {
            let h = 1e-6 * ascending[n].abs().max(1.0);
            let mut up = ascending.to_vec();
            let mut down = ascending.to_vec();
            up[n] += h;
            down[n] -= h;
            (root_near(&up, p) - root_near(&down, p)) / (2.0 * h)
        })
        .collect();
    let quad = |part: fn(Complex64) -> f64| {
        let mut sum = 0.0;
        for (i, gi) in gradient.iter().enumerate() {
            for (j, gj) in gradient.iter().enumerate() {
                if diagonal_only && i != j {
                    continue;
                }
                sum += part(*gi) * cov[i][j] * part(*gj);
            }
        }
        sum.max(0.0).sqrt()
    };
    (quad(|z| z.re), quad(|z| z.im))
}

#[test]
fn root_std_takes_the_cross_terms_as_numerical_differentiation_and_monte_carlo_do() {
    // 10 s^2 + s + 98.1, coefficients strongly correlated (a0 with a2: -0.8, a1 with a2:
    // 0.5), small enough for the linearisation to hold.
    let c = [98.1, 1.0, 10.0];
    let s = [0.05, 0.002, 0.004];
    let rho = [[1.0, 0.1, -0.8], [0.1, 1.0, 0.5], [-0.8, 0.5, 1.0]];
    let cov: Vec<Vec<f64>> = (0..3)
        .map(|i| (0..3).map(|j| rho[i][j] * s[i] * s[j]).collect())
        .collect();
    for p in polynomial_roots(&c).unwrap() {
        let (sr, si) = root_std(&c, &cov, p).unwrap();
        let (or, oi) = oracle_std(&c, &cov, p, false);
        assert!(
            (sr / or - 1.0).abs() < 1e-6 && (si / oi - 1.0).abs() < 1e-6,
            "{sr} {si} vs {or} {oi}"
        );
        let (dr, di) = oracle_std(&c, &cov, p, true);
        assert!(
            (dr / or - 1.0).abs() > 0.1 || (di / oi - 1.0).abs() > 0.1,
            "the cross terms matter here"
        );
    }
    // Monte Carlo: 20 000 seeded draws of the correlated coefficients (Cholesky factor).
    let l = cholesky3(&cov);
    let p = polynomial_roots(&c).unwrap()[0];
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let draws = 20_000;
    let (mut re, mut im) = (Vec::with_capacity(draws), Vec::with_capacity(draws));
    for _ in 0..draws {
        let z: [f64; 3] = std::array::from_fn(|_| StandardNormal.sample(&mut rng));
        let drawn: Vec<f64> = (0..3)
            .map(|i| c[i] + (0..=i).map(|j| l[i][j] * z[j]).sum::<f64>())
            .collect();
        let q = root_near(&drawn, p);
        re.push(q.re);
        im.push(q.im);
    }
    let std = |x: &[f64]| {
        let m = x.iter().sum::<f64>() / x.len() as f64;
        (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (x.len() - 1) as f64).sqrt()
    };
    let (sr, si) = root_std(&c, &cov, p).unwrap();
    // A sample std of 20 000 draws is within 1.5 % of the truth at 3 sigma (its relative
    // std is 1/sqrt(2 n) = 0.5 %); the linearisation adds far less at these std.
    assert!((std(&re) / sr - 1.0).abs() < 0.03, "{} vs {sr}", std(&re));
    assert!((std(&im) / si - 1.0).abs() < 0.03, "{} vs {si}", std(&im));
}

fn cholesky3(a: &[Vec<f64>]) -> [[f64; 3]; 3] {
    let mut l = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            l[i][j] = match i == j {
                true => (a[i][i] - s).sqrt(),
                false => (a[i][j] - s) / l[j][j],
            };
        }
    }
    l
}

#[test]
fn frozen_poles_std_uses_the_estimates_whole_covariance() {
    // 10 y'' + y' + a0(t) y = u with 5 % output noise: a posterior with correlated a0, a1,
    // a2 (seeded noise).
    let (n, ts) = (8000, 0.05);
    let a0 = |t: f64| 50.0 + 30.0 * (2.0 * std::f64::consts::PI * t / 400.0).cos();
    let mut spec = MultisineSpec::new(100.0, [0.02, 4.0], 1.0);
    spec.lines = Some(150);
    spec.sample_rate_hz = 40.0;
    let ode = GeneralLtv {
        a: vec![Box::new(a0), Box::new(|_| 1.0), Box::new(|_| 10.0)],
        b: vec![Box::new(|_| 1.0)],
    };
    let (u, mut y) = simulate_general_ltv(&ode, &spec.design().unwrap(), n, ts, 4).unwrap();
    let rms = (y.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    for v in &mut y {
        let z: f64 = StandardNormal.sample(&mut rng);
        *v += 0.05 * rms * z;
    }
    let estimate = LtvEstimator::builder()
        .orders(2, 0)
        .varying([Coefficient::a(0)])
        .band_hz(0.02, 4.0)
        .length_scale_s(80.0)
        .build()
        .unwrap()
        .fit(&u, &y, ts)
        .unwrap();
    let times = [100.0, 200.0, 300.0];
    let tracks = frozen_poles(&estimate, &times).unwrap();
    let mut cross_terms_matter = false;
    for (i, t) in times.iter().enumerate() {
        let a: Vec<f64> = (0..3)
            .map(|k| estimate.coefficient(Coefficient::a(k), *t).unwrap())
            .collect();
        let full = estimate.coefficient_covariance(*t);
        let cov: Vec<Vec<f64>> = (0..3).map(|r| full[r][..3].to_vec()).collect();
        for b in 0..tracks.branches.len() {
            let p = tracks.branches[b][i];
            let (or, oi) = oracle_std(&a, &cov, p, false);
            let (sr, si) = (tracks.std_re[b][i], tracks.std_im[b][i]);
            assert!(
                (sr / or - 1.0).abs() < 1e-4 && (si / oi - 1.0).abs() < 1e-4,
                "t {t}: {sr} {si} vs {or} {oi}"
            );
            let (dr, di) = oracle_std(&a, &cov, p, true);
            cross_terms_matter |= (dr / or - 1.0).abs() > 0.05 || (di / oi - 1.0).abs() > 0.05;
        }
    }
    assert!(
        cross_terms_matter,
        "a record where the cross terms move the std"
    );
}
