//! The slow part as a smooth function of any shape: Bayesian regression on a reduced-rank
//! squared-exponential basis below a cut-off, its smoothness chosen by the evidence.
//!
//! The paper's trend, a line plus `K` (co)sines of the record ([`crate::detrend()`]), follows
//! a trajectory only as well as a few record harmonics can: a sine whose period does not
//! divide the record, a random smooth path or a ramp with plateaus leave it off by a large
//! share of the small signal. Here the slow part is
//!
//! ```text
//! x_slow(t) = c0 + c1 (t/T - 1/2) + sum_{m=1}^{M} w_m phi_m(t),
//! phi_m(t) = sin(pi m (t + E) / (T + 2E)),        f_m = m / (2 (T + 2E)),
//! ```
//!
//! on the record extended by `E = T/2` on each side (so no function needs to match the
//! record's ends: the Hilbert-space basis of Solin and Särkkä), with every function below
//! the cut-off `f_c` (`M = floor(2 (T + 2E) f_c)`; by default half the band's lowest
//! frequency, where the excitation has no power). The weights have the prior
//! `w_m ~ N(0, s^2 S(2 pi f_m))` with the squared-exponential spectral density
//! `S(w) = sqrt(2 pi) l exp(-w^2 l^2 / 2)`, the line is not penalised, and what is left,
//! the excitation and the noise, is taken as white of variance `sigma^2`. For each length
//! scale `l` of a grid, `s^2` and `sigma^2` maximise the evidence (MacKay's fixed point);
//! the `l` of the largest evidence is kept. The trend is the posterior mean.
//!
//! Every function lies below `f_c`, so the trend takes nothing from the band beyond the
//! leakage of its own finite record; the excitation, band-limited above `f_min > f_c`, is
//! nearly orthogonal to the basis and does not bend the trend.
//!
//! # References
//! - A. Solin, S. Särkkä, "Hilbert space methods for reduced-rank Gaussian process
//!   regression", Statistics and Computing 30, 2020.
//! - D. J. C. MacKay, "Bayesian interpolation", Neural Computation 4, 1992.

use nalgebra::{DMatrix, DVector};

use crate::error::{Result, SignalsError, check_finite, check_positive};

/// The length scales tried, as multiples of `1 / (2 pi f_c)` (the shortest whose spectrum
/// still reaches the cut-off).
const LENGTH_SCALE_GRID: [f64; 9] = [1.0, 1.4, 2.0, 2.8, 4.0, 5.6, 8.0, 11.0, 16.0];

/// The most basis functions (a cut-off far above the record's slowest frequencies asks
/// for a trend of more detail than a slow part has).
pub const MAX_SMOOTH_FUNCTIONS: usize = 400;

/// A smooth slow part and what was chosen for it.
#[derive(Debug, Clone, PartialEq)]
pub struct SmoothTrend {
    /// The slow part at every sample.
    pub trend: Vec<f64>,
    /// The signal minus its slow part.
    pub detrended: Vec<f64>,
    /// The length scale chosen by the evidence, s.
    pub length_scale_s: f64,
    /// The cut-off below which every basis function lies, Hz.
    pub cutoff_hz: f64,
    /// How many basis functions (beside the line).
    pub functions: usize,
    /// `(length scale s, log evidence)` for every length scale tried.
    pub criterion: Vec<(f64, f64)>,
    /// The standard deviation of what the trend leaves, `sigma` (the excitation and noise).
    pub residual_std: f64,
}

/// The basis at the samples: the line, then `phi_1 ... phi_M`; with each function's
/// frequency (Hz, 0 for the line).
fn basis(n: usize, ts: f64, functions: usize) -> (DMatrix<f64>, Vec<f64>) {
    let duration = n as f64 * ts;
    let extended = 2.0 * duration;
    let frequencies: Vec<f64> = (0..functions + 2)
        .map(|c| match c {
            0 | 1 => 0.0,
            c => (c - 1) as f64 / (2.0 * extended),
        })
        .collect();
    // sin(m theta) by the recurrence sin(m theta) = 2 cos(theta) sin((m - 1) theta) -
    // sin((m - 2) theta), a column from the two before (theta in [pi/4, 3pi/4), where its
    // rounding grows as m eps; `tests::the_recurrence_is_the_sine`).
    let mut matrix = DMatrix::zeros(n, functions + 2);
    let theta = |row: usize| std::f64::consts::PI * (row as f64 * ts + 0.5 * duration) / extended;
    let twice_cos: Vec<f64> = (0..n).map(|row| 2.0 * theta(row).cos()).collect();
    for row in 0..n {
        matrix[(row, 0)] = 1.0;
        matrix[(row, 1)] = row as f64 * ts / duration - 0.5;
    }
    for col in 2..functions + 2 {
        for row in 0..n {
            matrix[(row, col)] = match col {
                2 => theta(row).sin(),
                3 => twice_cos[row] * matrix[(row, 2)],
                _ => twice_cos[row] * matrix[(row, col - 1)] - matrix[(row, col - 2)],
            };
        }
    }
    (matrix, frequencies)
}

/// The effective number of functions below which the fixed point stops on the boundary of
/// no slow part ([`fit_at`]).
const GAMMA_FLOOR: f64 = 1e-6;

/// The evidence-optimal fit at one length scale: `(log evidence, weights, sigma^2)`.
fn fit_at(
    gram: &DMatrix<f64>,
    projection: &DVector<f64>,
    energy: f64,
    n: usize,
    spectral: &[f64],
) -> Option<(f64, DVector<f64>, f64)> {
    let p = spectral.len();
    // Prior precision per unit of alpha: 1 / S for the functions, ~0 for the line.
    let scale = gram.diagonal().max().max(f64::MIN_POSITIVE);
    let prior: Vec<f64> = spectral
        .iter()
        .map(|s| if *s > 0.0 { 1.0 / s } else { 0.0 })
        .collect();
    let (mut alpha, mut beta) = (1.0, n as f64 / energy.max(f64::MIN_POSITIVE));
    let mut result = None;
    for _ in 0..200 {
        let mut precision = gram * beta;
        for (i, d) in prior.iter().enumerate() {
            // The line's tiny precision keeps the factorisation definite without a prior.
            precision[(i, i)] += alpha * d + 1e-12 * beta * scale;
        }
        let cholesky = precision.cholesky()?;
        let mean = cholesky.solve(&(projection * beta));
        let inverse = cholesky.inverse();
        let fitted_energy = energy - 2.0 * mean.dot(projection) + (gram * &mean).dot(&mean);
        let misfit = fitted_energy.max(energy * 1e-30);
        let penalty: f64 = (0..p).map(|i| prior[i] * mean[i] * mean[i]).sum();
        // The functions' effective number, sum over them of 1 - alpha d_i (P^-1)_ii, which
        // is beta (G P^-1)_ii (as P = beta G + alpha D): read so, it has no cancellation
        // against 1 where the prior holds every function (gamma near 0, where the other
        // form reads rounding and sends alpha's update anywhere).
        let gamma = beta
            * (0..p)
                .filter(|&i| prior[i] > 0.0)
                .map(|i| gram.row(i).dot(&inverse.column(i).transpose()))
                .sum::<f64>();
        let log_det: f64 = cholesky.l().diagonal().iter().map(|v| 2.0 * v.ln()).sum();
        let log_prior: f64 = prior
            .iter()
            .filter(|d| **d > 0.0)
            .map(|d| (alpha * d).ln())
            .sum();
        let evidence = 0.5 * log_prior + 0.5 * n as f64 * beta.ln()
            - 0.5 * beta * misfit
            - 0.5 * alpha * penalty
            - 0.5 * log_det;
        let next_alpha = (gamma / penalty.max(f64::MIN_POSITIVE)).max(f64::MIN_POSITIVE);
        let next_beta = ((n as f64 - gamma - 2.0).max(1.0)) / misfit;
        // Settled, or on the boundary alpha -> infinity: the data resolves less than
        // GAMMA_FLOOR of a function (a signal with no slow part), where alpha grows by a
        // constant factor a step, the trend shrinks as 1 / alpha and the evidence is within
        // gamma / 2 of its limit.
        let settled = gamma < GAMMA_FLOOR
            || ((next_alpha / alpha).ln().abs() < 1e-9) && ((next_beta / beta).ln().abs() < 1e-9);
        result = Some((evidence, mean, 1.0 / beta));
        alpha = next_alpha;
        beta = next_beta;
        if settled {
            break;
        }
    }
    result
}

/// The smooth slow part of `x` sampled at `ts` seconds, every basis function below
/// `cutoff_hz`, its length scale chosen by the evidence (module docs).
///
/// ```
/// use ltvid_signals::smooth_trend;
/// // A sine of period 300 s on a 400 s record at 20 Hz, plus a fast ripple.
/// let ts = 0.05;
/// let x: Vec<f64> = (0..8000)
///     .map(|k| {
///         let t = k as f64 * ts;
///         (2.0 * std::f64::consts::PI * t / 300.0).sin() + 0.05 * (2.0 * std::f64::consts::PI * 0.5 * t).sin()
///     })
///     .collect();
/// let slow = smooth_trend(&x, ts, 0.005)?;
/// let worst = (0..8000)
///     .map(|k| (slow.trend[k] - (2.0 * std::f64::consts::PI * k as f64 * ts / 300.0).sin()).abs())
///     .fold(0.0, f64::max);
/// assert!(worst < 5e-3, "{worst}");
/// # Ok::<(), ltvid_signals::SignalsError>(())
/// ```
pub fn smooth_trend(x: &[f64], ts: f64, cutoff_hz: f64) -> Result<SmoothTrend> {
    check_finite("signal to detrend", x)?;
    check_positive("sample time", ts)?;
    check_positive("slow part's cut-off", cutoff_hz)?;
    let n = x.len();
    let duration = n as f64 * ts;
    let functions = (4.0 * duration * cutoff_hz).floor() as usize;
    if functions > MAX_SMOOTH_FUNCTIONS {
        return Err(SignalsError::TooManyTrendTerms {
            terms: functions,
            reason: format!(
                "a cut-off of {cutoff_hz} Hz on a {duration} s record asks for {functions} functions, above the limit {MAX_SMOOTH_FUNCTIONS}"
            ),
        });
    }
    if functions + 2 > n / 2 {
        return Err(SignalsError::TooManyTrendTerms {
            terms: functions,
            reason: format!("the record has only {n} samples"),
        });
    }
    let (phi, frequencies) = basis(n, ts, functions);
    let xv = DVector::from_column_slice(x);
    let phi_t = phi.transpose();
    let gram = &phi_t * &phi;
    let projection = &phi_t * &xv;
    let energy = xv.norm_squared();
    let shortest = 1.0 / (2.0 * std::f64::consts::PI * cutoff_hz);
    let mut criterion = Vec::with_capacity(LENGTH_SCALE_GRID.len());
    let mut best: Option<(f64, f64, DVector<f64>, f64)> = None;
    for factor in LENGTH_SCALE_GRID {
        let length_scale = factor * shortest;
        let spectral: Vec<f64> = frequencies
            .iter()
            .enumerate()
            .map(|(i, f)| match i {
                0 | 1 => 0.0,
                _ => {
                    let w = 2.0 * std::f64::consts::PI * f;
                    (2.0 * std::f64::consts::PI).sqrt()
                        * length_scale
                        * (-0.5 * w * w * length_scale * length_scale).exp()
                }
            })
            .collect();
        let Some((evidence, weights, variance)) = fit_at(&gram, &projection, energy, n, &spectral)
        else {
            continue;
        };
        criterion.push((length_scale, evidence));
        if best.as_ref().is_none_or(|b| evidence > b.0) {
            best = Some((evidence, length_scale, weights, variance));
        }
    }
    let Some((_, length_scale_s, weights, variance)) = best else {
        return Err(SignalsError::RankDeficient {
            rank: 0,
            columns: functions + 2,
        });
    };
    let trend_vector = &phi * &weights;
    let trend = trend_vector.as_slice().to_vec();
    let detrended = x.iter().zip(&trend).map(|(a, b)| a - b).collect();
    Ok(SmoothTrend {
        trend,
        detrended,
        length_scale_s,
        cutoff_hz,
        functions,
        criterion,
        residual_std: variance.sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::{basis, smooth_trend};
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// White noise has no slow part: at every length scale the fixed point reaches the
    /// boundary of none (the same evidence), and the trend is the line's. Before the
    /// effective number of functions was read without cancellation, the update of `alpha`
    /// went anywhere from rounding: the evidences here spread over 174 nats (2800 on US06's
    /// small signal) and the trend took the noise's slow share.
    #[test]
    fn white_noise_has_no_slow_part_at_any_length_scale() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let normal = Normal::new(0.0, 0.01).unwrap();
        let x: Vec<f64> = (0..20_000).map(|_| normal.sample(&mut rng)).collect();
        let slow = smooth_trend(&x, 0.1, 0.004).unwrap();
        let evidences: Vec<f64> = slow.criterion.iter().map(|c| c.1).collect();
        let spread = evidences.iter().fold(f64::NEG_INFINITY, |a, b| a.max(*b))
            - evidences.iter().fold(f64::INFINITY, |a, b| a.min(*b));
        let trend_rms =
            (slow.trend.iter().map(|v| v * v).sum::<f64>() / slow.trend.len() as f64).sqrt();
        println!("evidences {evidences:?}, trend RMS {trend_rms:e}");
        assert_eq!(evidences.len(), 9);
        assert!(spread < 1.0, "{spread}");
        // Within a nat (noise has some power at the cut-off, which the shortest length
        // scales take: measured 0.05 nats); the trend the line's fit to noise, of RMS about
        // 0.01 sqrt(2 / N) = 1e-4.
        assert!(trend_rms < 3e-4, "{trend_rms}");
    }

    /// The basis by its recurrence against `sin` itself, at the most functions allowed.
    #[test]
    fn the_recurrence_is_the_sine() {
        let (n, ts) = (3000, 0.1);
        let (matrix, _) = basis(n, ts, super::MAX_SMOOTH_FUNCTIONS);
        let duration = n as f64 * ts;
        let mut worst: f64 = 0.0;
        for row in 0..n {
            let t = row as f64 * ts;
            assert_eq!(matrix[(row, 0)], 1.0);
            assert!((matrix[(row, 1)] - (t / duration - 0.5)).abs() < 1e-15);
            for m in 1..=super::MAX_SMOOTH_FUNCTIONS {
                let exact = (std::f64::consts::PI * m as f64 * (t + 0.5 * duration)
                    / (2.0 * duration))
                    .sin();
                worst = worst.max((matrix[(row, m + 1)] - exact).abs());
            }
        }
        println!("worst error {worst:e}");
        assert!(worst < 1e-12, "{worst}");
    }
}
