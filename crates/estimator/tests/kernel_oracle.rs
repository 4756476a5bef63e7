//! The reduced-rank primal solver against an exact-kernel dual solve (the representer
//! theorem: Gram matrix of the linear functionals applied to the SE kernel), on a small
//! problem, and convergence of the primal as the basis and the padding grow.

use std::f64::consts::PI;

use crate::common::{LtvOde, multisine, simulate};
use faer::linalg::solvers::{DenseSolveCore, Solve};
use faer::{Mat, Side};
use ltvid_estimator::{Coefficient, LtvEstimator};
use ltvid_signals::LineSelection;

const TS: f64 = 0.05;
const N: usize = 1000;
const BAND: [f64; 2] = [0.1, 5.0];
const LENGTH: f64 = 10.0;
const PRIOR_STD: f64 = 5.0;

fn a0_true(t: f64) -> f64 {
    20.0 + 8.0 * (2.0 * PI * t / 40.0).sin()
}

fn record() -> (Vec<f64>, Vec<f64>) {
    let ms = multisine(50.0, BAND, 1.0, LineSelection::All, None, 11);
    let steps = 16;
    let a1 = |_t: f64| 1.5;
    simulate(
        LtvOde {
            a2: 1.0,
            a1: &a1,
            a0: &a0_true,
            pid: None,
        },
        &ms,
        N,
        TS,
        steps,
    )
}

/// Exact dual solve with noise precision `omega` per real row; returns a0(t) on `times`.
fn dual_a0(u: &[f64], y: &[f64], omega: f64, times: &[f64]) -> Vec<f64> {
    let t_total = N as f64 * TS;
    let bins: Vec<usize> = ltvid_signals::band_bins(N, TS, BAND).unwrap().collect();
    let f = bins.len();
    let m = 2 * f;
    let plan = ltvid_signals::RealDft::new(N);
    let (ud, yd) = (plan.forward(u), plan.forward(y));
    let w_top = 2.0 * PI * *bins.last().unwrap() as f64 / t_total;
    // Flat columns: alpha2 (jw)^2 Y, alpha1 jw Y, alpha0 Y, transient (jw/w_top)^r, r < 4.
    let flat_cols = 7;
    let mut a_flat = Mat::<f64>::zeros(m, flat_cols);
    let mut b = Mat::<f64>::zeros(m, 1);
    for (i, k) in bins.iter().enumerate() {
        let s = num_complex::Complex64::new(0.0, 2.0 * PI * *k as f64 / t_total);
        let y = yd[*k];
        let cols = [
            s * s * y,
            s * y,
            y,
            num_complex::Complex64::new(1.0, 0.0),
            s / w_top,
            (s / w_top).powu(2),
            (s / w_top).powu(3),
        ];
        for (c, v) in cols.iter().enumerate() {
            a_flat[(2 * i, c)] = v.re;
            a_flat[(2 * i + 1, c)] = v.im;
        }
        b[(2 * i, 0)] = ud[*k].re;
        b[(2 * i + 1, 0)] = ud[*k].im;
    }
    // Functionals of the deviation: DFT{delta y}(k) = sum_n delta(t_n) y_n exp(-j w_k t_n).
    let l = Mat::from_fn(m, N, |r, n| {
        let k = bins[r / 2] as f64;
        let angle = -2.0 * PI * k * n as f64 / N as f64;
        y[n] * if r % 2 == 0 { angle.cos() } else { angle.sin() }
    });
    let kernel = |t: f64, t2: f64| {
        PRIOR_STD * PRIOR_STD * (-(t - t2) * (t - t2) / (2.0 * LENGTH * LENGTH)).exp()
    };
    let ktt = Mat::from_fn(N, N, |i, j| kernel(i as f64 * TS, j as f64 * TS));
    let lk = &l * &ktt;
    let mut c = &lk * l.transpose();
    for i in 0..m {
        c[(i, i)] += 1.0 / omega;
    }
    let chol = c.llt(Side::Lower).unwrap();
    let ci_a = chol.solve(&a_flat);
    let ci_b = chol.solve(&b);
    let normal = a_flat.transpose() * &ci_a;
    let beta = normal
        .llt(Side::Lower)
        .unwrap()
        .solve(a_flat.transpose() * &ci_b);
    let resid = &b - &a_flat * &beta;
    let coef = chol.solve(&resid);
    let lt_c = l.transpose() * &coef;
    let _ = chol.inverse();
    times
        .iter()
        .map(|t| {
            let dev: f64 = (0..N)
                .map(|n| kernel(*t, n as f64 * TS) * lt_c[(n, 0)])
                .sum();
            beta[(2, 0)] + dev
        })
        .collect()
}

#[test]
fn primal_reduced_rank_agrees_with_the_exact_kernel_dual_and_converges() {
    let (u, y) = record();
    let times: Vec<f64> = (0..50).map(|i| i as f64).collect();
    let primal = |padding: f64, extra: usize| {
        let mut builder = LtvEstimator::builder()
            .orders(2, 0)
            .varying([Coefficient::a(0)])
            .band_hz(BAND[0], BAND[1])
            .length_scale_s(LENGTH)
            .prior_std(PRIOR_STD)
            .iwls(0)
            .smooth_term(false)
            .padding_factor(padding);
        if extra > 0 {
            let default =
                ltvid_estimator::HilbertSe::new(N as f64 * TS, LENGTH, padding, 4.0).count;
            builder = builder.basis_count(default + extra);
        }
        builder.build().unwrap().fit(&u, &y, TS).unwrap()
    };
    let reference = primal(2.0, 0);
    let omega = 2.0 / reference.diagnostics.noise_variance[0];
    let dual = dual_a0(&u, &y, omega, &times);
    let gap = |fit: &ltvid_estimator::LtvEstimate| {
        times
            .iter()
            .zip(&dual)
            .map(|(t, d)| (fit.coefficient(Coefficient::a(0), *t).unwrap() - d).abs())
            .fold(0.0, f64::max)
    };
    let gaps: Vec<(f64, usize, f64)> = [(1.0, 0), (2.0, 0), (2.0, 8), (3.0, 8)]
        .iter()
        .map(|(p, e)| (*p, *e, gap(&primal(*p, *e))))
        .collect();
    println!("max |primal - dual| of a0 (range 16): {gaps:?}");
    // The reduced-rank kernel is within 3e-4 s^2 of the exact one with the default padding
    // (module test of `basis`); the estimates inherit an error of that relative order.
    // Measured: 1.7e-3 with the default rule (1.1e-4 of a0's range of 16), 2.5e-5 with
    // L' = 3 l and 8 more functions.
    let default_gap = gaps[1].2;
    assert!(
        default_gap < 2e-4 * 16.0,
        "default basis differs from the exact kernel by {default_gap}"
    );
    assert!(
        gaps[3].2 < 1e-5 * 16.0,
        "the largest basis differs by {}",
        gaps[3].2
    );
    // Convergence: more padding and more functions bring the primal to the dual.
    assert!(gaps[0].2 > gaps[1].2, "padding l -> 2l must help: {gaps:?}");
    assert!(
        gaps[2].2 < gaps[1].2 && gaps[3].2 < gaps[2].2,
        "a larger basis and padding must converge: {gaps:?}"
    );
}
