//! Errors-in-variables refinement: regularised generalised total least squares (GTLS) with
//! the noise Gram of the regressors built from the model's frozen symbols
//! (`docs/method.md`, section "Noisy measurements").
//!
//! Notation: `Phi = [columns, phi_fix]` on the band bins, `x~ = [x; 1]`, `E = Phi x~`,
//! `W = diag(w_k)` (on the real and the imaginary row of each bin),
//! `M = Re(Phi' W Phi) + blkdiag(S^-1, 0)`. Each signal column is
//! `sum_i alpha_i (j w)^{p_i} FFT[chi_i . x]` with `x = y` or `u`; its frozen symbol is
//! `g_c(k, t) = sum_i alpha_i (j w_k)^{p_i} chi_i(t)`. White sensor noise `n` (variance
//! `sigma^2`) on the measured output reaches column `c` as `T_c g_c n` with `T_y = 1`,
//! `T_u = 0` in open loop and `T_y = S = A / (A + B F C)`, `T_u = -F C S` in closed loop
//! (`F` the input's intersample factor, `C` the controller). Then
//! `E[Re(Phi_n' W Phi_n)] = sigma^2 G` with the unit noise Gram
//!
//! ```text
//! G_cd = Re sum_k w_k sum_{samples t} conj(T_c g_c)(k, t) (T_d g_d)(k, t),
//! ```
//!
//! exact in open loop (`E[conj(FFT[chi n]) FFT[chi' n]] = sigma^2 sum_t chi chi'`) and a
//! frozen-symbol approximation in closed loop. The sum over samples is a Gauss-Legendre
//! quadrature over the record (the integrands are smooth), and the sum over bins is done
//! once per node for the moments `sum_k w_k conj(T_s (j w)^p) T_s' (j w)^p'`, so `G` costs
//! `nodes x bins x (na + nb + 2)^2`, not `nodes x bins x P^2`.
//!
//! Each pass: weights `w_k = 2 / v_k` with `v_k` the local mean of `|E_k|^2 / (1 - h_k)`
//! (`h_k` the bin's mean leverage), then `G`, the noise level `lambda = 1 / mu_max` with
//! `mu_max` the largest eigenvalue of `L^-1 G L^-T` (`M = L L'`, Jacobi-scaled), and the
//! solve `(Re(A' W A) + S^-1 - lambda G_AA) x = Re(A' W r) + lambda G_A,fix` (`r = -phi_fix`).
//! The passes stop when no coefficient trajectory `a_n(t)` moves by more than
//! [`TOLERANCE`] of its largest magnitude.

use std::f64::consts::PI;

use faer::linalg::solvers::DenseSolveCore;
use faer::{Mat, Par, Side as FaerSide};
use num_complex::Complex64;
use rayon::prelude::*;

use crate::basis::{CoefficientBasis, HilbertSe};
use crate::controller::Controller;
use crate::error::{EstimatorError, Result};
use crate::estimator::{LtvEstimator, Problem, Spectra, Unknown, binomial, local_mean, residuals};
use crate::model::Side;
use crate::solve::Normal;

/// Where white sensor noise on the measured output goes.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Feedback {
    /// Open loop: the input is not affected by the output's noise.
    #[default]
    Open,
    /// Closed loop `u = C (r - y_meas)`: the noise is fed back through this controller.
    Closed(Controller),
}

/// Largest number of prior-std updates inside one pass.
const PRIOR_ITERATIONS: usize = 50;
/// Largest number of GTLS passes.
pub const MAX_PASSES: usize = 20;
/// The passes stop when no coefficient trajectory moves by more than this fraction of its
/// largest magnitude.
pub const TOLERANCE: f64 = 1e-5;

/// Symbol of one column of `Phi` (the fixed coefficient's column last).
#[derive(Debug, Clone, Copy)]
enum ColumnSymbol {
    /// Transient and smooth columns: no noise.
    Zero,
    /// `sign * phi^(i)` terms of coefficient `(side, order)`; `basis` is `None` for the constant.
    Signal {
        side: Side,
        sign: f64,
        order: usize,
        basis: Option<usize>,
    },
}

/// Gauss-Legendre nodes over the record, weights summing to the number of samples (so a
/// weighted sum of a smooth function approximates its sum over the samples).
struct Quadrature {
    times: Vec<f64>,
    weights: Vec<f64>,
}

impl Quadrature {
    fn new(samples: usize, ts: f64, panels: usize) -> Self {
        const NODES: [f64; 4] = [
            -0.861_136_311_594_052_6,
            -0.339_981_043_584_856_3,
            0.339_981_043_584_856_3,
            0.861_136_311_594_052_6,
        ];
        const WEIGHTS: [f64; 4] = [
            0.347_854_845_137_453_8,
            0.652_145_154_862_546_1,
            0.652_145_154_862_546_1,
            0.347_854_845_137_453_8,
        ];
        // The sum over samples n = 0..N-1 is the midpoint rule of the integral over
        // [-Ts/2, N Ts - Ts/2] divided by Ts.
        let (lo, width) = (-0.5 * ts, samples as f64 * ts);
        let h = width / panels as f64;
        let mut times = Vec::with_capacity(4 * panels);
        let mut weights = Vec::with_capacity(4 * panels);
        for p in 0..panels {
            let centre = lo + (p as f64 + 0.5) * h;
            for (x, w) in NODES.iter().zip(WEIGHTS) {
                times.push(centre + 0.5 * h * x);
                weights.push(0.5 * h * w / ts);
            }
        }
        Self { times, weights }
    }
}

/// What the refinement returns.
pub(crate) struct Refined {
    pub x: Vec<f64>,
    pub covariance: Mat<f64>,
    /// `v_k = E|E_k|^2` per bin (the weights are `2 / v_k`).
    pub noise_variance: Vec<f64>,
    /// Estimated variance of the sensor noise per sample, `lambda`.
    pub sensor_variance: f64,
    pub passes: usize,
    pub converged: bool,
    pub last_change: f64,
    pub condition: f64,
    /// Prior std of each varying coefficient after the passes.
    pub prior_std: Vec<f64>,
}

/// The GTLS machinery for one problem.
pub(crate) struct Gtls<'a> {
    estimator: &'a LtvEstimator,
    spectra: &'a Spectra,
    problem: &'a Problem,
    basis: &'a HilbertSe,
    feedback: &'a Feedback,
    symbols: Vec<ColumnSymbol>,
    /// Nodes of the Gram's quadrature, and per node and column the terms `(sp, coefficient)`.
    nodes: Quadrature,
    terms: Vec<Vec<Vec<(usize, f64)>>>,
    /// `F C` on the band bins (closed loop), else empty.
    loop_gain_factor: Vec<Complex64>,
    /// Number of `(side, power)` pairs: `na + 1 + nb + 1`.
    pairs: usize,
}

impl<'a> Gtls<'a> {
    pub(crate) fn new(
        estimator: &'a LtvEstimator,
        spectra: &'a Spectra,
        problem: &'a Problem,
        basis: &'a HilbertSe,
        feedback: &'a Feedback,
    ) -> Self {
        let structure = &estimator.structure;
        let mut symbols: Vec<ColumnSymbol> = problem
            .unknowns
            .iter()
            .map(|u| match *u {
                Unknown::Constant(i) | Unknown::Deviation(i, _) => {
                    let c = structure.free[i].0;
                    ColumnSymbol::Signal {
                        side: c.side,
                        sign: c.sign(),
                        order: c.order,
                        basis: match *u {
                            Unknown::Deviation(_, j) => Some(j),
                            _ => None,
                        },
                    }
                }
                Unknown::Transient(_) | Unknown::Smooth(_) => ColumnSymbol::Zero,
            })
            .collect();
        let fixed = structure.fixed;
        symbols.push(ColumnSymbol::Signal {
            side: fixed.side,
            sign: fixed.sign(),
            order: fixed.order,
            basis: None,
        });
        let panels = (2 * basis.len()).max(24);
        let nodes = Quadrature::new(spectra.n, spectra.ts, panels);
        let gtls = Self {
            estimator,
            spectra,
            problem,
            basis,
            feedback,
            symbols,
            terms: Vec::new(),
            loop_gain_factor: match feedback {
                Feedback::Open => Vec::new(),
                Feedback::Closed(c) => spectra
                    .jw
                    .iter()
                    .zip(&spectra.input_factor)
                    .map(|(s, f)| f * c.response(s.im, spectra.ts))
                    .collect(),
            },
            pairs: structure.na + structure.nb + 2,
            nodes,
        };
        let terms = gtls
            .nodes
            .times
            .iter()
            .map(|t| {
                gtls.symbols
                    .iter()
                    .map(|s| gtls.symbol_terms(*s, *t))
                    .collect()
            })
            .collect();
        Self { terms, ..gtls }
    }

    /// Index of `(side, power)` among the moment pairs.
    fn pair(&self, side: Side, power: usize) -> usize {
        match side {
            Side::Output => power,
            Side::Input => self.estimator.structure.na + 1 + power,
        }
    }

    /// The frozen symbol of a column at `t`: `(pair, coefficient)` terms (adjoint Leibniz).
    fn symbol_terms(&self, symbol: ColumnSymbol, t: f64) -> Vec<(usize, f64)> {
        match symbol {
            ColumnSymbol::Zero => Vec::new(),
            ColumnSymbol::Signal {
                side,
                sign,
                order,
                basis: None,
            } => vec![(self.pair(side, order), sign)],
            ColumnSymbol::Signal {
                side,
                sign,
                order,
                basis: Some(j),
            } => (0..=order)
                .map(|i| {
                    let alternating = if i % 2 == 0 { 1.0 } else { -1.0 };
                    let coefficient =
                        sign * alternating * binomial(order, i) * self.basis.eval(j, t, i);
                    (self.pair(side, order - i), coefficient)
                })
                .collect(),
        }
    }

    /// Coefficients of the frozen `A(t, s) = sum_p a_p s^p` and `B(t, s)` at node `q` for
    /// the augmented estimate (output columns sum to `A`, input columns to `-B`).
    fn polynomials(&self, x_aug: &[f64], q: usize) -> (Vec<f64>, Vec<f64>) {
        let (na, nb) = (self.estimator.structure.na, self.estimator.structure.nb);
        let mut a = vec![0.0; na + 1];
        let mut b = vec![0.0; nb + 1];
        for (c, terms) in self.terms[q].iter().enumerate() {
            for (pair, coefficient) in terms {
                if *pair <= na {
                    a[*pair] += x_aug[c] * coefficient;
                } else {
                    b[*pair - na - 1] -= x_aug[c] * coefficient;
                }
            }
        }
        (a, b)
    }

    /// Moments `m[s][s'] = sum_k w_k conj(T_s (j w_k)^p) T_s' (j w_k)^p'` at node `q`.
    fn moments(&self, x_aug: &[f64], weights: &[f64], q: Option<usize>) -> Vec<Complex64> {
        let (na, nb) = (self.estimator.structure.na, self.estimator.structure.nb);
        let pairs = self.pairs;
        let polynomials = q.map(|q| self.polynomials(x_aug, q));
        let mut m = vec![Complex64::new(0.0, 0.0); pairs * pairs];
        let mut v = vec![Complex64::new(0.0, 0.0); pairs];
        let max_order = na.max(nb);
        let mut powers = vec![Complex64::new(1.0, 0.0); max_order + 1];
        for (k, jw) in self.spectra.jw.iter().enumerate() {
            for p in 1..=max_order {
                powers[p] = powers[p - 1] * jw;
            }
            let (t_y, t_u) = match &polynomials {
                None => (Complex64::new(1.0, 0.0), Complex64::new(0.0, 0.0)),
                Some((a, b)) => {
                    let big_a: Complex64 = a.iter().zip(&powers).map(|(c, p)| c * p).sum();
                    let big_b: Complex64 = b.iter().zip(&powers).map(|(c, p)| c * p).sum();
                    let fc = self.loop_gain_factor[k];
                    let den = big_a + big_b * fc;
                    if den.norm() == 0.0 || !den.is_finite() {
                        continue;
                    }
                    let s = big_a / den;
                    (s, -fc * s)
                }
            };
            for p in 0..=na {
                v[p] = t_y * powers[p];
            }
            for p in 0..=nb {
                v[na + 1 + p] = t_u * powers[p];
            }
            let w = weights[k];
            for i in 0..pairs {
                let ci = v[i].conj() * w;
                for j in i..pairs {
                    m[i * pairs + j] += ci * v[j];
                }
            }
        }
        for i in 0..pairs {
            for j in 0..i {
                m[i * pairs + j] = m[j * pairs + i].conj();
            }
        }
        m
    }

    /// The unit noise Gram `G` ((P+1) x (P+1), the fixed column last).
    fn gram(&self, x_aug: &[f64], weights: &[f64]) -> Mat<f64> {
        let size = self.symbols.len();
        let pairs = self.pairs;
        let open = matches!(self.feedback, Feedback::Open);
        let shared = open.then(|| self.moments(x_aug, weights, None));
        let contribution = |q: usize| -> Vec<f64> {
            let local;
            let m = match &shared {
                Some(m) => m,
                None => {
                    local = self.moments(x_aug, weights, Some(q));
                    &local
                }
            };
            let mut g = vec![0.0; size * size];
            let terms = &self.terms[q];
            for c in 0..size {
                for d in c..size {
                    let mut acc = 0.0;
                    for (pc, ac) in &terms[c] {
                        for (pd, ad) in &terms[d] {
                            acc += ac * ad * m[pc * pairs + pd].re;
                        }
                    }
                    g[c * size + d] = acc * self.nodes.weights[q];
                }
            }
            g
        };
        let total = (0..self.nodes.times.len())
            .into_par_iter()
            .map(contribution)
            .reduce(
                || vec![0.0; size * size],
                |mut a, b| {
                    for (x, y) in a.iter_mut().zip(b) {
                        *x += y;
                    }
                    a
                },
            );
        Mat::from_fn(size, size, |i, j| {
            let (lo, hi) = if i <= j { (i, j) } else { (j, i) };
            total[lo * size + hi]
        })
    }

    /// Every free coefficient's trajectory at the quadrature nodes.
    fn trajectories(&self, x: &[f64]) -> Vec<Vec<f64>> {
        let free = self.estimator.structure.free.len();
        let mut out = vec![vec![0.0; self.nodes.times.len()]; free];
        for (q, t) in self.nodes.times.iter().enumerate() {
            for (unknown, value) in self.problem.unknowns.iter().zip(x) {
                match *unknown {
                    Unknown::Constant(i) => out[i][q] += value,
                    Unknown::Deviation(i, j) => out[i][q] += value * self.basis.eval(j, *t, 0),
                    _ => {}
                }
            }
        }
        out
    }

    /// Mean leverage `h_k = (w_k / 2) Re(a_k^H H^-1 a_k)` of each bin's two real rows.
    fn leverage(&self, weights: &[f64], inverse: &Mat<f64>) -> Vec<f64> {
        let p = self.problem.columns.len();
        let bins = weights.len();
        let re = Mat::from_fn(bins, p, |k, c| self.problem.columns[c][k].re);
        let im = Mat::from_fn(bins, p, |k, c| self.problem.columns[c][k].im);
        let (re_h, im_h) = (&re * inverse, &im * inverse);
        (0..bins)
            .map(|k| {
                let quad: f64 = (0..p)
                    .map(|c| re_h[(k, c)] * re[(k, c)] + im_h[(k, c)] * im[(k, c)])
                    .sum();
                0.5 * weights[k] * quad
            })
            .collect()
    }

    /// One GTLS solve at fixed weights: `(x, lambda, H)` with `H = G0 + S^-1 - lambda G_AA`.
    fn solve(
        &self,
        normal: &Normal,
        precision: &[f64],
        gram: &Mat<f64>,
    ) -> Result<(Vec<f64>, f64, Mat<f64>)> {
        let p = normal.scale.len();
        // Augmented M, Jacobi-scaled, with a tiny ridge (noiseless data make it singular).
        let m_aug = |i: usize, j: usize| -> f64 {
            match (i < p, j < p) {
                (true, true) => normal.g0[(i, j)] + if i == j { precision[i] } else { 0.0 },
                (true, false) => -normal.rhs[i],
                (false, true) => -normal.rhs[j],
                (false, false) => normal.b0,
            }
        };
        let d: Vec<f64> = (0..=p).map(|i| 1.0 / m_aug(i, i).sqrt()).collect();
        let ms = Mat::from_fn(p + 1, p + 1, |i, j| {
            d[i] * m_aug(i, j) * d[j] + if i == j { 1e-13 } else { 0.0 }
        });
        let gs = Mat::from_fn(p + 1, p + 1, |i, j| d[i] * gram[(i, j)] * d[j]);
        let llt = ms.llt(FaerSide::Lower).map_err(|_| EstimatorError::Singular {
            condition: f64::INFINITY,
            hint: "the augmented normal matrix of the errors-in-variables solve is not positive definite",
        })?;
        let l = llt.L();
        let mut x = gs.clone();
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(l, x.as_mut(), Par::Seq);
        let mut k = x.transpose().to_owned();
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(l, k.as_mut(), Par::Seq);
        let k_sym = Mat::from_fn(p + 1, p + 1, |i, j| 0.5 * (k[(i, j)] + k[(j, i)]));
        let mu_max = k_sym
            .self_adjoint_eigenvalues(FaerSide::Lower)
            .ok()
            .and_then(|ev| ev.last().copied())
            .unwrap_or(0.0);
        let lambda = if mu_max > 0.0 && mu_max.is_finite() {
            1.0 / mu_max
        } else {
            0.0
        };
        let h = Mat::from_fn(p, p, |i, j| {
            normal.g0[(i, j)] + if i == j { precision[i] } else { 0.0 } - lambda * gram[(i, j)]
        });
        let rhs: Vec<f64> = (0..p)
            .map(|i| normal.rhs[i] + lambda * gram[(i, p)])
            .collect();
        let x = solve_spd(&h, &rhs)?;
        Ok((x, lambda, h))
    }

    /// Banded correlation of the equation error across bins from the frozen `A(t, j w)`:
    /// `rho(k, k + d)` for `|d| <= half_width`, from
    /// `c(k, k') = sum_t A(t, j w_k) conj(A(t, j w_k')) exp(-j (w_k - w_k') t)`.
    fn correlation(&self, x_aug: &[f64], half_width: usize) -> Vec<Vec<Complex64>> {
        let na = self.estimator.structure.na;
        let panels = (2 * (self.basis.len() + half_width) + 8).max(32);
        let nodes = Quadrature::new(self.spectra.n, self.spectra.ts, panels);
        let record = self.spectra.n as f64 * self.spectra.ts;
        // A's coefficients at the sandwich's nodes (re-evaluate the symbols there).
        let alphas: Vec<Vec<f64>> = nodes
            .times
            .iter()
            .map(|t| {
                let mut a = vec![0.0; na + 1];
                for (c, s) in self.symbols.iter().enumerate() {
                    for (pair, coefficient) in self.symbol_terms(*s, *t) {
                        if pair <= na {
                            a[pair] += x_aug[c] * coefficient;
                        }
                    }
                }
                a
            })
            .collect();
        let offsets: Vec<i64> = (-(half_width as i64)..=half_width as i64).collect();
        // Gamma_{p p'}(d) = sum_t a_p(t) a_p'(t) exp(j 2 pi d t / T).
        let gamma: Vec<Vec<Complex64>> = offsets
            .iter()
            .map(|d| {
                let mut g = vec![Complex64::new(0.0, 0.0); (na + 1) * (na + 1)];
                for ((t, w), a) in nodes.times.iter().zip(&nodes.weights).zip(&alphas) {
                    let phase = Complex64::from_polar(*w, 2.0 * PI * *d as f64 * t / record);
                    for p in 0..=na {
                        for p2 in 0..=na {
                            g[p * (na + 1) + p2] += phase * a[p] * a[p2];
                        }
                    }
                }
                g
            })
            .collect();
        let bins = self.spectra.jw.len();
        let c = |k: usize, d_index: usize| -> Complex64 {
            let k2 = k as i64 + offsets[d_index];
            let (s1, s2) = (self.spectra.jw[k], self.spectra.jw[k2 as usize]);
            let mut acc = Complex64::new(0.0, 0.0);
            for p in 0..=na {
                for p2 in 0..=na {
                    acc += s1.powu(p as u32)
                        * s2.powu(p2 as u32).conj()
                        * gamma[d_index][p * (na + 1) + p2];
                }
            }
            acc
        };
        let centre = half_width;
        let diagonal: Vec<f64> = (0..bins).map(|k| c(k, centre).re.max(0.0)).collect();
        (0..bins)
            .map(|k| {
                (0..offsets.len())
                    .map(|di| {
                        let k2 = k as i64 + offsets[di];
                        if k2 < 0 || k2 >= bins as i64 {
                            return Complex64::new(0.0, 0.0);
                        }
                        let norm = (diagonal[k] * diagonal[k2 as usize]).sqrt();
                        if norm > 0.0 {
                            c(k, di) / norm
                        } else {
                            Complex64::new(0.0, 0.0)
                        }
                    })
                    .collect()
            })
            .collect()
    }

    /// Sandwich covariance `H^-1 (F + S^-1) H^-1`, `F = 1/2 Re(Psi^H C_E Psi)`,
    /// `Psi = W Phi_A`, `C_E(k, k') = sqrt(v_k v_k') rho(k, k')`.
    fn sandwich(
        &self,
        x_aug: &[f64],
        weights: &[f64],
        variance: &[f64],
        precision: &[f64],
        h_inverse: &Mat<f64>,
    ) -> Mat<f64> {
        let bins = weights.len();
        let p = self.problem.columns.len();
        let half_width = (self.basis.len() + 8).min(bins.saturating_sub(1));
        let rho = self.correlation(x_aug, half_width);
        let psi = |k: usize, c: usize| self.problem.columns[c][k] * weights[k];
        let sd: Vec<f64> = variance.iter().map(|v| v.sqrt()).collect();
        // Y = C_E Psi (banded).
        let mut y_re = Mat::<f64>::zeros(bins, p);
        let mut y_im = Mat::<f64>::zeros(bins, p);
        for k in 0..bins {
            for (di, r) in rho[k].iter().enumerate() {
                let k2 = k as i64 + di as i64 - half_width as i64;
                if k2 < 0 || k2 >= bins as i64 || r.norm() == 0.0 {
                    continue;
                }
                let k2 = k2 as usize;
                let ckk = r * (sd[k] * sd[k2]);
                for c in 0..p {
                    let v = ckk * psi(k2, c);
                    y_re[(k, c)] += v.re;
                    y_im[(k, c)] += v.im;
                }
            }
        }
        let z_re = Mat::from_fn(bins, p, |k, c| psi(k, c).re);
        let z_im = Mat::from_fn(bins, p, |k, c| psi(k, c).im);
        let fisher = (z_re.transpose() * &y_re + z_im.transpose() * &y_im) * 0.5;
        let middle = Mat::from_fn(p, p, |i, j| {
            0.5 * (fisher[(i, j)] + fisher[(j, i)]) + if i == j { precision[i] } else { 0.0 }
        });
        h_inverse * &middle * h_inverse
    }

    /// MacKay's update of each group's prior precision `1 / s^2`:
    /// `s^2 = sum_j theta_j^2 / u_j / gamma`, `gamma = sum_j (1 - Cov_jj / (s^2 u_j))`, with
    /// `u_j` the unit-std prior variance of basis function `j`.
    fn prior_update(&self, x: &[f64], covariance: &Mat<f64>, lambda_abs: &[f64]) -> Vec<f64> {
        let groups = lambda_abs.len();
        let mut energy = vec![0.0; groups];
        let mut gamma = vec![0.0; groups];
        for (e, unknown) in self.problem.unknowns.iter().enumerate() {
            if let Unknown::Deviation(i, _) = *unknown {
                let g = self.estimator.group(i);
                let u = self.problem.unit_variance[e];
                let s2 = 1.0 / lambda_abs[g];
                energy[g] += x[e] * x[e] / u;
                gamma[g] += 1.0 - covariance[(e, e)] / (s2 * u);
            }
        }
        (0..groups)
            .map(|g| {
                if gamma[g] > 0.0 && energy[g] > 0.0 && energy[g].is_finite() {
                    gamma[g] / energy[g]
                } else {
                    lambda_abs[g]
                }
            })
            .collect()
    }

    /// Run the passes from the least-squares estimate `x0` with absolute weights `w0`.
    pub(crate) fn refine(
        &self,
        x0: &[f64],
        w0: &[f64],
        lambda_abs: &[f64],
        sandwich: bool,
    ) -> Result<Refined> {
        let p = x0.len();
        let window = self.estimator.noise_window_bins();
        let mut x = x0.to_vec();
        let mut lambda_abs = lambda_abs.to_vec();
        let mut weights = w0.to_vec();
        let mut normal = Normal::new(&self.problem.columns, &self.problem.rhs, &weights)?;
        let mut precision = self
            .estimator
            .relative_precision(self.problem, &normal, &lambda_abs);
        let mut trajectories = self.trajectories(&x);
        let (mut passes, mut converged, mut last_change) = (0, false, f64::NAN);
        let mut state: Option<(f64, Mat<f64>, Vec<f64>)> = None;
        for pass in 0..MAX_PASSES {
            if pass > 0 {
                // Leverage at the current weights, then the new weights from the residual
                // (the first pass keeps the least-squares weights, so that a noiseless
                // record, where lambda ~ 0, keeps its least-squares estimate).
                let regularised = Mat::from_fn(p, p, |i, j| {
                    normal.g0[(i, j)] + if i == j { precision[i] } else { 0.0 }
                });
                let inverse = spd_inverse(&regularised)?;
                let leverage = self.leverage(&weights, &inverse);
                let residual = residuals(self.problem, &x);
                let raw: Vec<f64> = residual
                    .iter()
                    .zip(&leverage)
                    .map(|(e, h)| e.norm_sqr() / (1.0 - h.clamp(0.0, 0.5)))
                    .collect();
                let variance = local_mean(&raw, window);
                if variance.iter().any(|v| !(*v > 0.0 && v.is_finite())) {
                    break; // an exact fit: nothing to weight or correct
                }
                weights = variance.iter().map(|v| 2.0 / v).collect();
                normal = Normal::new(&self.problem.columns, &self.problem.rhs, &weights)?;
                precision = self
                    .estimator
                    .relative_precision(self.problem, &normal, &lambda_abs);
            }
            let variance: Vec<f64> = weights.iter().map(|w| 2.0 / w).collect();
            let mut x_aug = x.clone();
            x_aug.push(1.0);
            let gram = self.gram(&x_aug, &weights);
            let (mut next, mut lambda, mut h) = self.solve(&normal, &precision, &gram)?;
            if pass > 0 && self.estimator.prior_is_tuned() {
                // The evidence of the (biased) least-squares fit underrates the variation
                // at low SNR: re-estimate each group's prior std by MacKay's fixed point
                // with the corrected posterior (the noise level is known here).
                for _ in 0..PRIOR_ITERATIONS {
                    let inverse = spd_inverse(&h)?;
                    let updated = self.prior_update(&next, &inverse, &lambda_abs);
                    let moved = updated
                        .iter()
                        .zip(&lambda_abs)
                        .map(|(a, b)| (a / b).ln().abs())
                        .fold(0.0, f64::max);
                    lambda_abs = updated;
                    precision =
                        self.estimator
                            .relative_precision(self.problem, &normal, &lambda_abs);
                    (next, lambda, h) = self.solve(&normal, &precision, &gram)?;
                    if moved < 1e-3 {
                        break;
                    }
                }
            }
            passes += 1;
            let next_trajectories = self.trajectories(&next);
            last_change = trajectories
                .iter()
                .zip(&next_trajectories)
                .map(|(old, new)| {
                    let size = old.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                    let moved = old
                        .iter()
                        .zip(new)
                        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
                    moved / size.max(f64::MIN_POSITIVE)
                })
                .fold(0.0, f64::max);
            x = next;
            trajectories = next_trajectories;
            let stop = last_change < TOLERANCE;
            state = Some((lambda, h, variance));
            if stop {
                converged = true;
                break;
            }
        }
        let (sensor_variance, h, variance) = match state {
            Some(s) => s,
            None => {
                // Exact fit from the start: the least-squares answer stands.
                let h = Mat::from_fn(p, p, |i, j| {
                    normal.g0[(i, j)] + if i == j { precision[i] } else { 0.0 }
                });
                let variance = weights.iter().map(|w| 2.0 / w).collect();
                (0.0, h, variance)
            }
        };
        let condition = scaled_condition(&h);
        if condition.is_nan() || condition >= 1e14 {
            return Err(EstimatorError::Singular {
                condition,
                hint: "collinear regressors after the errors-in-variables correction",
            });
        }
        let h_inverse = spd_inverse(&h)?;
        let mut x_aug = x.clone();
        x_aug.push(1.0);
        let covariance = if sandwich {
            self.sandwich(&x_aug, &weights, &variance, &precision, &h_inverse)
        } else {
            h_inverse
        };
        let prior_std = lambda_abs.iter().map(|l| 1.0 / l.sqrt()).collect();
        Ok(Refined {
            prior_std,
            x,
            covariance,
            noise_variance: variance,
            sensor_variance,
            passes,
            converged,
            last_change,
            condition,
        })
    }
}

/// Solve `H x = b` for a symmetric positive definite `H` (Jacobi-scaled Cholesky).
fn solve_spd(h: &Mat<f64>, b: &[f64]) -> Result<Vec<f64>> {
    let p = b.len();
    let (d, scaled) = jacobi(h)?;
    let llt = scaled
        .llt(FaerSide::Lower)
        .map_err(|_| EstimatorError::Singular {
            condition: f64::INFINITY,
            hint: "the errors-in-variables correction made the normal matrix indefinite (noise level too high for the band)",
        })?;
    let rhs = Mat::from_fn(p, 1, |i, _| d[i] * b[i]);
    let z = faer::linalg::solvers::Solve::solve(&llt, &rhs);
    let x: Vec<f64> = (0..p).map(|i| d[i] * z[(i, 0)]).collect();
    if x.iter().any(|v| !v.is_finite()) {
        return Err(EstimatorError::Singular {
            condition: f64::INFINITY,
            hint: "the errors-in-variables solve produced non-finite values",
        });
    }
    Ok(x)
}

/// `H^-1` for a symmetric positive definite `H`.
fn spd_inverse(h: &Mat<f64>) -> Result<Mat<f64>> {
    let p = h.nrows();
    let (d, scaled) = jacobi(h)?;
    let llt = scaled
        .llt(FaerSide::Lower)
        .map_err(|_| EstimatorError::Singular {
            condition: f64::INFINITY,
            hint: "the normal matrix is not positive definite (collinear regressors)",
        })?;
    let inv = llt.inverse();
    Ok(Mat::from_fn(p, p, |i, j| d[i] * inv[(i, j)] * d[j]))
}

fn jacobi(h: &Mat<f64>) -> Result<(Vec<f64>, Mat<f64>)> {
    let p = h.nrows();
    let mut d = Vec::with_capacity(p);
    for i in 0..p {
        let v = h[(i, i)];
        if !(v > 0.0 && v.is_finite()) {
            return Err(EstimatorError::Singular {
                condition: f64::INFINITY,
                hint: "a diagonal entry of the normal matrix is not positive",
            });
        }
        d.push(1.0 / v.sqrt());
    }
    let scaled = Mat::from_fn(p, p, |i, j| d[i] * h[(i, j)] * d[j]);
    Ok((d, scaled))
}

fn scaled_condition(h: &Mat<f64>) -> f64 {
    let Ok((_, scaled)) = jacobi(h) else {
        return f64::INFINITY;
    };
    match scaled.self_adjoint_eigenvalues(FaerSide::Lower) {
        Ok(ev) => {
            let min = ev.first().copied().unwrap_or(0.0);
            let max = ev.last().copied().unwrap_or(0.0);
            if min > 0.0 { max / min } else { f64::INFINITY }
        }
        Err(_) => f64::INFINITY,
    }
}
