//! A delay between the logged input and output (`[data] delay_s`): given, or estimated as
//! a parameter of the model (`"auto"`), fractional in samples, with its std.
//!
//! The model's input is the logged input `tau` seconds earlier, `u(t - tau)`, taken on the
//! DFT grid as the band-limited shift `U_k exp(-j w_k tau)` (the Nyquist bin keeps its real
//! part). With `"auto"`, `tau` maximises the fit's log evidence `ln p(y | tau)` over
//! `[-MAX_DELAY_SAMPLES, MAX_DELAY_SAMPLES] Ts`: seven samples of the range, then a golden
//! section about the best to 0.02 of a sample (about 22 fits in all, each the evidence of
//! the least-squares stage alone, `LtvEstimator::log_evidence`, against the output's side
//! of the problem built once, `LtvEstimator::evidence_against`; the grid's seven, the
//! section's first two and the parabola's three side by side); its std is
//! `1 / sqrt(-d^2 ln p / d tau^2)` from a parabola through the maximum and its neighbours
//! at `+- Ts / 20`, whose vertex is the estimate (a flat prior on `tau`: the evidence is
//! its likelihood; it is sharply peaked, and not a parabola over a whole sample). A structure search's delay is that of its first candidate.

use ltvid_estimator::Feedback;
use ltvid_signals::RealDft;
use num_complex::Complex64;

use crate::pipeline::PipelineError;
use crate::pipeline::config::{AutoOr, ExperimentConfig};
use crate::pipeline::model::estimator::estimator;
use crate::pipeline::model::noise::NoisePath;

/// The largest delay searched, in samples, either way.
pub const MAX_DELAY_SAMPLES: f64 = 3.0;

/// The delay applied to the input before the fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Delay {
    /// The delay, s (`> 0`: the output lags the input).
    pub delay_s: f64,
    /// Its posterior std, s (`None` when given).
    pub std_s: Option<f64>,
}

/// `u` delayed by `delay_s` (a fraction of a sample or more), band-limited, on the record's
/// DFT grid (the record wraps around: its ends are what the transient terms model).
pub fn delayed(u: &[f64], ts: f64, delay_s: f64) -> Vec<f64> {
    if delay_s == 0.0 {
        return u.to_vec();
    }
    let n = u.len();
    let plan = RealDft::cached(n);
    let mut spectrum = plan.forward(u);
    let last = spectrum.len() - 1;
    for (k, value) in spectrum.iter_mut().enumerate() {
        let phase = -2.0 * std::f64::consts::PI * k as f64 / (n as f64 * ts) * delay_s;
        let shift = Complex64::from_polar(1.0, phase);
        *value *= shift;
        if n.is_multiple_of(2) && k == last {
            *value = Complex64::new(value.re, 0.0);
        }
    }
    plan.inverse(&spectrum)
}

/// `u` delayed by `delay_s` as [`delayed`], the record held at its first and last values
/// beyond its ends instead of wrapping around: for a whole record simulated from rest (the
/// full-output model, the equivalent circuit), where the record's end must not leak into
/// its start.
pub fn delayed_held(u: &[f64], ts: f64, delay_s: f64) -> Vec<f64> {
    if delay_s == 0.0 || u.is_empty() {
        return u.to_vec();
    }
    let pad = 2 * (delay_s.abs() / ts).ceil() as usize + 64;
    let (first, last) = (u[0], u[u.len() - 1]);
    let mut extended = vec![first; pad];
    extended.extend_from_slice(u);
    extended.extend(std::iter::repeat_n(last, pad));
    delayed(&extended, ts, delay_s)[pad..pad + u.len()].to_vec()
}

/// The delay of `config`'s `[data] delay_s` on the used record: zero without `[data]` or
/// when not given, the given one, or the evidence's estimate (module docs).
pub(crate) fn delay_of(
    config: &ExperimentConfig,
    (u, y, ts): (&[f64], &[f64], f64),
    feedback: &Feedback,
) -> Result<Delay, PipelineError> {
    match config
        .data
        .as_ref()
        .map_or(AutoOr::Value(0.0), |d| d.delay_s)
    {
        AutoOr::Value(delay_s) => {
            return Ok(Delay {
                delay_s,
                std_s: None,
            });
        }
        AutoOr::Auto => {}
    }
    // `[model]`'s fields hold the first candidate until a search chooses one.
    let fit = estimator(config, feedback.clone())?;
    // The output's side of the problem once for every delay (`LtvEstimator::evidence_against`).
    let against = fit.evidence_against(y, ts);
    let evidence = |tau: f64| -> Result<f64, PipelineError> {
        // The evidence alone: the fit's, without its refinement (`LtvEstimator::log_evidence`).
        against
            .log_evidence(&delayed(u, ts, tau))
            .map_err(|source| PipelineError::Estimation {
                cause: Some(format!("[data] delay_s = \"auto\" at {tau} s")),
                source,
            })
    };
    let grid: [f64; 7] = std::array::from_fn(|k| (k as f64 - 3.0) * MAX_DELAY_SAMPLES / 3.0 * ts);
    let values = side_by_side(&evidence, grid)?;
    let best = (0..grid.len())
        .max_by(|a, b| values[*a].total_cmp(&values[*b]))
        .expect("seven points");
    let (tau, curvature) = maximum(&evidence, grid[best], MAX_DELAY_SAMPLES / 3.0 * ts, ts)?;
    Ok(Delay {
        delay_s: tau,
        std_s: Some(match curvature < 0.0 {
            true => (-1.0 / curvature).sqrt(),
            false => f64::INFINITY,
        }),
    })
}

/// The delay of `[data] delay_s` (given, or estimated on the used record) and the used
/// input delayed by it.
pub(crate) fn delay_stage(
    config: &ExperimentConfig,
    (u_used, y_used, ts): (Vec<f64>, &[f64], f64),
    noise_path: &NoisePath,
    lap: &mut dyn FnMut(&'static str),
) -> Result<(Vec<f64>, Delay), PipelineError> {
    let delay = delay_of(config, (&u_used, y_used, ts), &noise_path.feedback)?;
    if config
        .data
        .as_ref()
        .is_some_and(|d| d.delay_s == AutoOr::Auto)
    {
        lap("delay");
    }
    if delay.delay_s == 0.0 {
        return Ok((u_used, delay));
    }
    Ok((delayed(&u_used, ts, delay.delay_s), delay))
}

/// `evidence` at each of `points`, side by side (each fit's numbers are its own alone), in
/// their order; the error is the first point's.
fn side_by_side<const N: usize>(
    evidence: &(dyn Fn(f64) -> Result<f64, PipelineError> + Sync),
    points: [f64; N],
) -> Result<[f64; N], PipelineError> {
    use rayon::prelude::*;
    let mut values: [Result<f64, PipelineError>; N] = std::array::from_fn(|_| Ok(0.0));
    values
        .par_iter_mut()
        .zip(points)
        .for_each(|(value, point)| *value = evidence(point));
    let mut out = [0.0; N];
    for (o, value) in out.iter_mut().zip(values) {
        *o = value?;
    }
    Ok(out)
}

/// The maximum of `evidence` within `step` of `centre` and its curvature there: a golden
/// section, then a parabola (module docs).
fn maximum(
    evidence: &(dyn Fn(f64) -> Result<f64, PipelineError> + Sync),
    centre: f64,
    step: f64,
    ts: f64,
) -> Result<(f64, f64), PipelineError> {
    // A golden section on the best sample's neighbourhood, to 0.02 of a sample.
    let (mut lo, mut hi) = (centre - step, centre + step);
    let ratio = 0.5 * (5f64.sqrt() - 1.0);
    let (mut a, mut b) = (hi - ratio * (hi - lo), lo + ratio * (hi - lo));
    let [mut fa, mut fb] = side_by_side(evidence, [a, b])?;
    while hi - lo > 0.02 * ts {
        if fa > fb {
            hi = b;
            (b, fb) = (a, fa);
            a = hi - ratio * (hi - lo);
            fa = evidence(a)?;
        } else {
            lo = a;
            (a, fa) = (b, fb);
            b = lo + ratio * (hi - lo);
            fb = evidence(b)?;
        }
    }
    // The std from the curvature at a twentieth of a sample about the maximum (the
    // evidence is sharply peaked: a parabola over a whole sample does not hold).
    let middle = 0.5 * (lo + hi);
    let h = 0.05 * ts;
    let [left, centre, right] = side_by_side(evidence, [middle - h, middle, middle + h])?;
    let curvature = (left - 2.0 * centre + right) / (h * h);
    // That parabola's vertex, below the section's tolerance (kept within `h`).
    let tau = match curvature < 0.0 {
        true => middle + (0.5 * (left - right) / (curvature * h)).clamp(-h, h),
        false => middle,
    };
    Ok((tau, curvature))
}
