//! What a user would do instead of an LTV model (`docs/method.md`, "Baselines"): frozen LTI
//! models fitted on windows of the record, each window's constant coefficients taken as the
//! system's at the window's centre time.
//!
//! Each window length `T/d` (`[baseline] window_divisors`) slides with half overlap; every
//! window is fitted by the run's own estimator (same orders, normalisation, band, weighting,
//! method and transient terms) with no varying coefficient. A window whose fit fails (too
//! few bins in the band, a singular problem) is listed with its reason, not fatal. On a
//! simulation the windows' errors against the truth are measured as the LTV estimate's are
//! (`truth.rs`): a varying coefficient's RMS error over the centres in the middle 80 %
//! relative to `max |truth|`, a constant's RMS relative error.

pub mod ecm;
pub mod nonparametric;
pub(crate) mod outputs;

use ltvid_estimator::{Coefficient, Feedback, LtvEstimate};
use rayon::prelude::*;

use crate::pipeline::PipelineError;
use crate::pipeline::baselines::nonparametric::NonparametricBaseline;
use crate::pipeline::config::ExperimentConfig;
use crate::pipeline::model::estimator::estimator;

/// One window's frozen LTI fit.
#[derive(Debug, Clone, PartialEq)]
pub struct WindowFit {
    /// Centre time of the window, s from the record's start.
    pub t_center_s: f64,
    /// `(name, value, posterior std)` of every coefficient (the fixed one: 1, 0).
    pub coefficients: Vec<(String, f64, f64)>,
}

/// The fits of one window length.
#[derive(Debug, Clone, PartialEq)]
pub struct WindowLength {
    /// The window is `T / divisor` long.
    pub divisor: usize,
    /// Window length, s.
    pub length_s: f64,
    /// The windows that fitted, in time order.
    pub fits: Vec<WindowFit>,
    /// `(centre time, reason)` of the windows that did not.
    pub failed: Vec<(f64, String)>,
    /// Simulations: `(name, error)` against the truth, as the LTV estimate's errors.
    pub errors: Vec<(String, f64)>,
    /// A simulated battery: the median and max over the points of `impedance.csv` of the
    /// relative error of the frozen response of the window centred nearest each time.
    pub impedance_errors: Option<[f64; 2]>,
    /// Simulations with `na = 2`: the median distance of the windows' frozen poles to the
    /// truth's at their centres (middle 80 %), relative to the truth's pole scale
    /// `sqrt(max |a0| / a2)`, as the LTV estimate's.
    pub poles_median: Option<f64>,
    /// Every run: `(name, difference)`, the RMS over the centres in the middle 80 % of the
    /// window's value minus the LTV estimate's there, relative to the largest `|LTV|`: how
    /// far the two methods agree on measured data.
    pub agreement: Vec<(String, f64)>,
}

/// The frozen-LTI-on-windows baseline of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct WindowBaseline {
    /// One entry per window length, in the order of `window_divisors`.
    pub lengths: Vec<WindowLength>,
}

impl WindowBaseline {
    /// The smallest error of `name` over the window lengths, with its divisor.
    pub fn best(&self, name: &str) -> Option<(usize, f64)> {
        self.lengths
            .iter()
            .filter_map(|l| {
                l.errors
                    .iter()
                    .find(|(n, _)| n == name)
                    .map(|(_, e)| (l.divisor, *e))
            })
            .filter(|(_, e)| e.is_finite())
            .min_by(|a, b| a.1.total_cmp(&b.1))
    }
}

/// The run's structure with nothing varying.
pub(crate) fn frozen_config(config: &ExperimentConfig) -> ExperimentConfig {
    let mut frozen = config.clone();
    frozen.model.varying = Vec::new();
    frozen
}

/// Fit one window `[start, start + len)`.
fn fit_window(
    config: &ExperimentConfig,
    feedback: &Feedback,
    (u, y, ts): (&[f64], &[f64], f64),
    (start, len): (usize, usize),
) -> Result<WindowFit, String> {
    let estimate: LtvEstimate = estimator(config, feedback.clone())
        .map_err(|e| e.to_string())?
        .fit(&u[start..start + len], &y[start..start + len], ts)
        .map_err(|e| e.to_string())?;
    let coefficients = estimate
        .coefficients()
        .into_iter()
        .map(|c| {
            let value = estimate.coefficient(c, 0.0).map_err(|e| e.to_string())?;
            let std = estimate
                .coefficient_std(c, 0.0)
                .map_err(|e| e.to_string())?;
            Ok((c.to_string(), value, std))
        })
        .collect::<Result<Vec<_>, String>>()?;
    Ok(WindowFit {
        t_center_s: (start as f64 + 0.5 * len as f64) * ts,
        coefficients,
    })
}

/// The windows' errors against the truth, their values at their centres
/// ([`crate::pipeline::analyse::errors::errors_at`]).
fn errors_against(
    fits: &[WindowFit],
    truth: &ltvid_sim::Truth,
    varying: &[String],
    ts: f64,
) -> Vec<(String, f64)> {
    let points: Vec<(String, Vec<(usize, f64)>)> = (0..3)
        .map(|order| {
            let name = Coefficient::a(order).to_string();
            let values = fits
                .iter()
                .filter_map(|f| {
                    let (_, value, _) = f.coefficients.iter().find(|c| c.0 == name)?;
                    Some(((f.t_center_s / ts).round() as usize, *value))
                })
                .collect();
            (name, values)
        })
        .collect();
    crate::pipeline::analyse::errors::errors_at(&points, truth, &|name| {
        varying.iter().any(|v| v == name)
    })
}

/// The windows' frozen poles against the truth's (`na = 2` truths): the median distance
/// over the centres in the middle 80 %, relative to `sqrt(max |a0| / mean a2)`.
fn poles_against(fits: &[WindowFit], truth: &ltvid_sim::Truth, ts: f64) -> Option<f64> {
    let n = truth.y_slow.len();
    let (lo, hi) = (n / 10, n - n / 10);
    let scale = crate::pipeline::analyse::errors::pole_scale(truth);
    let mut distances = Vec::new();
    for fit in fits {
        let i = (fit.t_center_s / ts).round() as usize;
        if !(lo..hi).contains(&i) {
            continue;
        }
        let ascending: Vec<f64> = (0..)
            .map_while(|order| {
                let name = Coefficient::a(order).to_string();
                fit.coefficients.iter().find(|c| c.0 == name).map(|c| c.1)
            })
            .collect();
        let Ok(roots) = ltvid_analysis::polynomial_roots(&ascending) else {
            continue;
        };
        for root in roots {
            distances.push(crate::pipeline::analyse::errors::pole_distance(root, truth, i) / scale);
        }
    }
    distances.sort_by(f64::total_cmp);
    distances.get(distances.len() / 2).copied()
}

/// The windows' agreement with the LTV estimate per coefficient (see
/// [`WindowLength::agreement`]).
fn agreement(fits: &[WindowFit], estimate: &LtvEstimate, n: usize, ts: f64) -> Vec<(String, f64)> {
    let (lo, hi) = ((n / 10) as f64 * ts, (n - n / 10) as f64 * ts);
    let mut out = Vec::new();
    for c in estimate.coefficients() {
        let name = c.to_string();
        if c == estimate.fixed() {
            continue;
        }
        let Ok(series) = estimate.sampled_coefficient(c, 0) else {
            continue;
        };
        let scale = series.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let squares: Vec<f64> = fits
            .iter()
            .filter(|f| (lo..hi).contains(&f.t_center_s))
            .filter_map(|f| {
                let (_, value, _) = f.coefficients.iter().find(|c| c.0 == name)?;
                let i = ((f.t_center_s / ts).round() as usize).min(n - 1);
                Some((value - series[i]).powi(2))
            })
            .collect();
        if !squares.is_empty() && scale > 0.0 {
            let rms = (squares.iter().sum::<f64>() / squares.len() as f64).sqrt();
            out.push((name, rms / scale));
        }
    }
    out
}

/// The baseline of `config` on the detrended record, `None` when `[baseline] windows` is
/// off. Errors: a divisor of 0 or one that leaves windows shorter than 4 samples.
fn window_baseline(
    config: &ExperimentConfig,
    (u, y, ts): (&[f64], &[f64], f64),
    (feedback, estimate): (&Feedback, &LtvEstimate),
    truth: Option<&ltvid_sim::Truth>,
) -> Result<Option<WindowBaseline>, PipelineError> {
    if !config.baseline.windows {
        return Ok(None);
    }
    let n = u.len();
    let frozen = frozen_config(config);
    let mut lengths = Vec::new();
    for &divisor in &config.baseline.window_divisors {
        let len = n.checked_div(divisor).unwrap_or(0);
        if len < 4 {
            return Err(PipelineError::Config(format!(
                "[baseline] window_divisors: {divisor} leaves windows of {len} samples of the {n}; use divisors from 1 to {}",
                n / 4
            )));
        }
        let hop = (len / 2).max(1);
        let starts: Vec<usize> = (0..)
            .map(|k| k * hop)
            .take_while(|s| s + len <= n)
            .collect();
        let results: Vec<(usize, Result<WindowFit, String>)> = starts
            .par_iter()
            .map(|&start| {
                (
                    start,
                    fit_window(&frozen, feedback, (u, y, ts), (start, len)),
                )
            })
            .collect();
        let mut fits = Vec::new();
        let mut failed = Vec::new();
        for (start, result) in results {
            match result {
                Ok(fit) => fits.push(fit),
                Err(why) => failed.push(((start as f64 + 0.5 * len as f64) * ts, why)),
            }
        }
        let errors = truth
            .map(|t| errors_against(&fits, t, &config.model.varying, ts))
            .unwrap_or_default();
        let poles_median = truth
            .filter(|_| config.model.na == 2)
            .and_then(|t| poles_against(&fits, t, ts));
        let agreement = agreement(&fits, estimate, n, ts);
        lengths.push(WindowLength {
            divisor,
            length_s: len as f64 * ts,
            fits,
            failed,
            errors,
            impedance_errors: None,
            poles_median,
            agreement,
        });
    }
    Ok(Some(WindowBaseline { lengths }))
}

/// What a simulation knows: the loop's truth, a battery's record, and the battery's
/// frozen-impedance truth at the points of `impedance.csv` `(t, f, value)`.
pub(crate) type Truths<'a> = (
    Option<&'a ltvid_sim::Truth>,
    Option<&'a ltvid_sim::BatteryRecord>,
    &'a [(f64, f64, num_complex::Complex64)],
);

/// The baselines of a run (`[baseline]`): the windows, measured against a battery's
/// frozen-impedance truth `impedance_truth` (the points of `impedance.csv`) when there is
/// one, and the nonparametric response.
pub(crate) fn baselines(
    config: &ExperimentConfig,
    record: (&[f64], &[f64], f64),
    (feedback, estimate): (&Feedback, &LtvEstimate),
    (truth, battery, impedance_truth): Truths<'_>,
) -> Result<(Option<WindowBaseline>, Option<NonparametricBaseline>), PipelineError> {
    let mut windows = window_baseline(config, record, (feedback, estimate), truth)?;
    if let (Some(windows), Some(sign)) = (windows.as_mut(), config.analysis.impedance) {
        windows.measure_impedance(impedance_truth, sign.sign());
    }
    let nonparametric = crate::pipeline::baselines::nonparametric::nonparametric_baseline(
        config, record, estimate, battery,
    )?;
    Ok((windows, nonparametric))
}

/// `sign B(jw) / A(jw)` of one window's constant coefficients.
fn window_response(fit: &WindowFit, f_hz: f64, sign: f64) -> num_complex::Complex64 {
    let s = num_complex::Complex64::new(0.0, 2.0 * std::f64::consts::PI * f_hz);
    let polynomial = |side: char| -> num_complex::Complex64 {
        fit.coefficients
            .iter()
            .filter_map(|(name, value, _)| {
                let order: i32 = name.strip_prefix(side)?.parse().ok()?;
                Some(value * s.powi(order))
            })
            .sum()
    };
    sign * polynomial('b') / polynomial('a')
}

impl WindowBaseline {
    /// Measure each window length's frozen response against a battery's truth `(t, f,
    /// value)` in the sign `sign` (the points of `impedance.csv`): at each time, the window
    /// whose centre is nearest.
    fn measure_impedance(&mut self, truth: &[(f64, f64, num_complex::Complex64)], sign: f64) {
        if truth.is_empty() {
            return;
        }
        for length in &mut self.lengths {
            let mut relative: Vec<f64> = truth
                .iter()
                .filter_map(|(t, f, z)| {
                    let nearest = length.fits.iter().min_by(|a, b| {
                        (a.t_center_s - t)
                            .abs()
                            .total_cmp(&(b.t_center_s - t).abs())
                    })?;
                    Some((window_response(nearest, *f, sign) - z).norm() / z.norm())
                })
                .collect();
            if relative.is_empty() {
                continue;
            }
            relative.sort_by(f64::total_cmp);
            length.impedance_errors =
                Some([relative[relative.len() / 2], relative[relative.len() - 1]]);
        }
    }
}
