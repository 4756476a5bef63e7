//! A delay between the logged input and output (`[data] delay_s`): given, or estimated as
//! a parameter of the model (`"auto"`), fractional in samples, with its std.
//!
//! The model's input is the logged input `tau` seconds earlier, `u(t - tau)`, taken on the
//! DFT grid as the band-limited shift `U_k exp(-j w_k tau)` (the Nyquist bin keeps its real
//! part). With `"auto"`, `tau` maximises the fit's log evidence `ln p(y | tau)` over
//! `[-MAX_DELAY_SAMPLES, MAX_DELAY_SAMPLES] Ts`: seven samples of the range, then Brent's
//! method (parabolic steps through the best three points, golden-section steps where they
//! do not shrink the bracket; the grid's best three start it) within a sample of the best
//! to 0.01 of a sample (about 16 fits in all, each the evidence of the least-squares stage
//! alone, `LtvEstimator::log_evidence`, against the output's side of the problem built
//! once, `LtvEstimator::evidence_against`, on the input's spectrum taken once; the grid's
//! seven and the parabola's two side by side); its std is `1 / sqrt(-d^2 ln p / d
//! tau^2)` from a parabola through the maximum and its neighbours at `+- Ts / 20`, whose
//! vertex is the estimate (a flat prior on `tau`: the evidence is its likelihood; it is
//! sharply peaked, and not a parabola over a whole sample). A structure search's delay is
//! that of its first candidate.

use ltvid_estimator::Feedback;
use std::sync::OnceLock;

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
    Shifts::of(u, ts).delayed(delay_s)
}

/// A signal delayed by many delays (the search): its spectrum transformed once, at the
/// first delay that is not zero, so that each is [`delayed`]'s to the bit.
struct Shifts<'a> {
    u: &'a [f64],
    ts: f64,
    plan: RealDft,
    spectrum: OnceLock<Vec<Complex64>>,
}

impl<'a> Shifts<'a> {
    fn of(u: &'a [f64], ts: f64) -> Self {
        Self {
            u,
            ts,
            plan: RealDft::cached(u.len()),
            spectrum: OnceLock::new(),
        }
    }

    /// The signal delayed by `delay_s`: itself at zero, else the band-limited shift
    /// `U_k exp(-j w_k tau)` (the Nyquist bin keeps its real part).
    fn delayed(&self, delay_s: f64) -> Vec<f64> {
        if delay_s == 0.0 {
            return self.u.to_vec();
        }
        let mut spectrum = self
            .spectrum
            .get_or_init(|| self.plan.forward(self.u))
            .clone();
        let n = self.plan.len();
        let last = spectrum.len() - 1;
        for (k, value) in spectrum.iter_mut().enumerate() {
            let phase = -2.0 * std::f64::consts::PI * k as f64 / (n as f64 * self.ts) * delay_s;
            *value *= Complex64::from_polar(1.0, phase);
            if n.is_multiple_of(2) && k == last {
                *value = Complex64::new(value.re, 0.0);
            }
        }
        self.plan.inverse(&spectrum)
    }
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
    // The input's spectrum once: each point is `delayed(u, ts, tau)` to the bit.
    let shifts = Shifts::of(u, ts);
    let evidence = |tau: f64| -> Result<f64, PipelineError> {
        let delayed_u = shifts.delayed(tau);
        // The evidence alone: the fit's, without its refinement (`LtvEstimator::log_evidence`).
        against
            .log_evidence(&delayed_u)
            .map_err(|source| PipelineError::Estimation {
                cause: Some(format!("[data] delay_s = \"auto\" at {tau} s")),
                source,
            })
    };
    let grid: [f64; 7] = std::array::from_fn(|k| (k as f64 - 3.0) * MAX_DELAY_SAMPLES / 3.0 * ts);
    let values = side_by_side(&evidence, grid)?;
    let known: Vec<(f64, f64)> = grid.into_iter().zip(values).collect();
    let step = MAX_DELAY_SAMPLES / 3.0 * ts;
    let (tau, curvature) = maximum(&evidence, step, &known, ts)?;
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

/// The maximum of `evidence` within `step` of the best of the grid's points and values
/// `known`, and its curvature there: Brent's method, then a parabola (module docs).
fn maximum(
    evidence: &(dyn Fn(f64) -> Result<f64, PipelineError> + Sync),
    step: f64,
    known: &[(f64, f64)],
    ts: f64,
) -> Result<(f64, f64), PipelineError> {
    let (centre, _) = known
        .iter()
        .copied()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .expect("the grid's points");
    let (tau, best) = brent_maximum(evidence, (centre - step, centre + step), known, 0.01 * ts)?;
    // The std from the curvature at a twentieth of a sample about the maximum (the
    // evidence is sharply peaked: a parabola over a whole sample does not hold).
    let h = 0.05 * ts;
    let [left, right] = side_by_side(evidence, [tau - h, tau + h])?;
    let curvature = (left - 2.0 * best + right) / (h * h);
    // That parabola's vertex, below Brent's tolerance (kept within `h`).
    let vertex = match curvature < 0.0 {
        true => tau + (0.5 * (left - right) / (curvature * h)).clamp(-h, h),
        false => tau,
    };
    Ok((vertex, curvature))
}

/// The maximum of `f` on `[lo, hi]` to `tolerance` by Brent's method: parabolic steps
/// through the best three points, golden-section steps where a parabola does not shrink
/// the bracket fast enough (R. P. Brent, "Algorithms for minimization without
/// derivatives", Prentice-Hall 1973, ch. 5). It starts from the best of `known` points
/// inside the bracket (the grid's), the next two best as its other points, so that its
/// first step is already a parabola's. Returns the point and its value.
fn brent_maximum(
    f: &dyn Fn(f64) -> Result<f64, PipelineError>,
    (mut lo, mut hi): (f64, f64),
    known: &[(f64, f64)],
    tolerance: f64,
) -> Result<(f64, f64), PipelineError> {
    const GOLDEN: f64 = 0.381_966_011_250_105_2; // (3 - sqrt 5) / 2
    // The known points in the bracket (the grid's neighbours at its ends, to rounding).
    let slack = 1e-9 * (hi - lo);
    let mut inside: Vec<(f64, f64)> = known
        .iter()
        .copied()
        .filter(|(x, _)| lo - slack <= *x && *x <= hi + slack)
        .collect();
    for (x, _) in &inside {
        (lo, hi) = (lo.min(*x), hi.max(*x));
    }
    inside.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut x = inside.first().copied().expect("the grid's best is inside");
    let (mut w, mut v) = (
        inside.get(1).copied().unwrap_or(x),
        inside.get(2).or(inside.get(1)).copied().unwrap_or(x),
    );
    // With two other points the first step may be a parabola's (up to half the bracket).
    let (mut step, mut before) = (0.0f64, if w.0 == x.0 { 0.0 } else { hi - lo });
    loop {
        let middle = 0.5 * (lo + hi);
        if (x.0 - middle).abs() <= 2.0 * tolerance - 0.5 * (hi - lo) {
            return Ok(x);
        }
        let parabola = match before.abs() > tolerance {
            true => parabolic_step((x, w, v), before, (lo, hi)),
            false => None,
        };
        match parabola {
            Some(vertex) => {
                before = step;
                step = vertex;
                let next = x.0 + step;
                if next - lo < 2.0 * tolerance || hi - next < 2.0 * tolerance {
                    step = tolerance.copysign(middle - x.0);
                }
            }
            None => {
                before = if x.0 >= middle { lo - x.0 } else { hi - x.0 };
                step = GOLDEN * before;
            }
        }
        let next = x.0
            + match step.abs() >= tolerance {
                true => step,
                false => tolerance.copysign(step),
            };
        let value = (next, f(next)?);
        if value.1 >= x.1 {
            match next >= x.0 {
                true => lo = x.0,
                false => hi = x.0,
            }
            (v, w, x) = (w, x, value);
        } else {
            match next < x.0 {
                true => lo = next,
                false => hi = next,
            }
            if value.1 >= w.1 || w.0 == x.0 {
                (v, w) = (w, value);
            } else if value.1 >= v.1 || v.0 == x.0 || v.0 == w.0 {
                v = value;
            }
        }
    }
}

/// The step from `x` to the vertex of the parabola through `x`, `w`, `v` (points and
/// values), `None` where Brent's method takes a golden step instead: a degenerate
/// parabola, a step of half the step before last `before` or more, or a vertex outside
/// `(lo, hi)`.
fn parabolic_step(
    (x, w, v): ((f64, f64), (f64, f64), (f64, f64)),
    before: f64,
    (lo, hi): (f64, f64),
) -> Option<f64> {
    let r = (x.0 - w.0) * (x.1 - v.1);
    let q = (x.0 - v.0) * (x.1 - w.1);
    let mut p = (x.0 - v.0) * q - (x.0 - w.0) * r;
    let mut q = 2.0 * (q - r);
    if q > 0.0 {
        p = -p;
    }
    q = q.abs();
    let accepted = p.abs() < (0.5 * q * before).abs() && p > q * (lo - x.0) && p < q * (hi - x.0);
    accepted.then(|| p / q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    /// Brent's method against known maxima: a parabola (found by its first parabolic
    /// step), a peak that is no parabola, and a maximum at the bracket's end, each to the
    /// tolerance, in fewer evaluations than a golden section's.
    #[test]
    fn brents_method_finds_known_maxima_to_the_tolerance() {
        let tolerance = 1e-3;
        type Case<'a> = (&'a dyn Fn(f64) -> f64, f64, (f64, f64));
        let cases: [Case; 3] = [
            (&|x: f64| -(x - 0.3).powi(2), 0.3, (-1.0, 1.0)),
            // The slope moves the peak to 0.62 - (0.1 / 1.5)^2.
            (
                &|x: f64| -(x - 0.62).abs().powf(1.5) - 0.1 * x,
                0.62 - (0.1f64 / 1.5).powi(2),
                (0.0, 2.0),
            ),
            (&|x: f64| x, 1.0, (-1.0, 1.0)),
        ];
        for (f, truth, (lo, hi)) in cases {
            let calls = Cell::new(0);
            let counted = |x: f64| -> Result<f64, PipelineError> {
                calls.set(calls.get() + 1);
                Ok(f(x))
            };
            let centre = 0.5 * (lo + hi);
            let known = [(lo, f(lo)), (centre, f(centre)), (hi, f(hi))];
            let (x, value) = brent_maximum(&counted, (lo, hi), &known, tolerance).unwrap();
            assert!((x - truth).abs() <= 4.0 * tolerance, "{x} against {truth}");
            assert_eq!(value, f(x));
            // A golden section from the same bracket takes ln(2000) / ln(1.618) = 16.
            assert!(calls.get() <= 14, "{} evaluations", calls.get());
        }
    }
}
