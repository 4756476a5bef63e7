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

use ltvid_estimator::{Feedback, LtvEstimate};
use rayon::prelude::*;

use super::PipelineError;
use super::config::ExperimentConfig;
use super::run::estimator;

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
fn frozen_config(config: &ExperimentConfig) -> ExperimentConfig {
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
        .names()
        .into_iter()
        .map(|name| {
            let value = estimate
                .coefficient(&name, 0.0)
                .map_err(|e| e.to_string())?;
            let std = estimate
                .coefficient_std(&name, 0.0)
                .map_err(|e| e.to_string())?;
            Ok((name, value, std))
        })
        .collect::<Result<Vec<_>, String>>()?;
    Ok(WindowFit {
        t_center_s: (start as f64 + 0.5 * len as f64) * ts,
        coefficients,
    })
}

/// The windows' errors against the truth's coefficient series `truth[order]` (sampled on
/// the record), for `a0` up to `a2` as `truth.rs` measures the LTV estimate.
fn errors_against(
    fits: &[WindowFit],
    truth: &ltvid_sim::Truth,
    varying: &[String],
    ts: f64,
) -> Vec<(String, f64)> {
    let n = truth.y_slow.len();
    let (lo, hi) = (n / 10, n - n / 10);
    let mut errors = Vec::new();
    for (order, series) in truth.coefficients.iter().enumerate().take(3) {
        let name = format!("a{order}");
        let mut squares = Vec::new();
        let scale = if varying.contains(&name) {
            series.iter().fold(0.0f64, |m, v| m.max(v.abs()))
        } else {
            (series[lo..hi].iter().sum::<f64>() / (hi - lo) as f64).abs()
        };
        for fit in fits {
            let i = (fit.t_center_s / ts).round() as usize;
            if !(lo..hi).contains(&i) {
                continue;
            }
            let Some((_, value, _)) = fit.coefficients.iter().find(|c| c.0 == name) else {
                continue;
            };
            let reference = if varying.contains(&name) {
                series[i]
            } else {
                series[lo..hi].iter().sum::<f64>() / (hi - lo) as f64
            };
            squares.push((value - reference).powi(2));
        }
        if !squares.is_empty() {
            let rms = (squares.iter().sum::<f64>() / squares.len() as f64).sqrt();
            errors.push((name, rms / scale));
        }
    }
    errors
}

/// The baseline of `config` on the detrended record, `None` when `[baseline] windows` is
/// off. Errors: a divisor of 0 or one that leaves windows shorter than 4 samples.
pub(crate) fn window_baseline(
    config: &ExperimentConfig,
    (u, y, ts): (&[f64], &[f64], f64),
    feedback: &Feedback,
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
        lengths.push(WindowLength {
            divisor,
            length_s: len as f64 * ts,
            fits,
            failed,
            errors,
            impedance_errors: None,
        });
    }
    Ok(Some(WindowBaseline { lengths }))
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
    pub(crate) fn measure_impedance(
        &mut self,
        truth: &[(f64, f64, num_complex::Complex64)],
        sign: f64,
    ) {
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

/// `baseline.csv`: `method,window,t,quantity,f_hz,value,std` in long format: a window's
/// coefficient (`f_hz` empty), or the real or imaginary part (`re`, `im`) of the
/// nonparametric response at a line.
pub(crate) fn baseline_csv(
    windows: Option<&WindowBaseline>,
    nonparametric: Option<&super::nonparametric::NonparametricBaseline>,
) -> Result<Vec<u8>, PipelineError> {
    let mut writer = csv::Writer::from_writer(Vec::new());
    let io = |e: csv::Error| PipelineError::Io(format!("CSV: {e}"));
    writer
        .write_record(["method", "window", "t", "quantity", "f_hz", "value", "std"])
        .map_err(io)?;
    let number = |v: f64| format!("{v:.12e}");
    for length in windows.iter().flat_map(|w| &w.lengths) {
        for fit in &length.fits {
            for (name, value, std) in &fit.coefficients {
                writer
                    .write_record([
                        "windows".to_string(),
                        format!("T/{}", length.divisor),
                        number(fit.t_center_s),
                        name.clone(),
                        String::new(),
                        number(*value),
                        number(*std),
                    ])
                    .map_err(io)?;
            }
        }
    }
    if let Some(np) = nonparametric {
        for p in &np.points {
            for (part, value, std) in [("re", p.value.re, p.std_re), ("im", p.value.im, p.std_im)] {
                writer
                    .write_record([
                        "nonparametric".to_string(),
                        format!("degree {}", np.degree),
                        number(p.t_s),
                        part.to_string(),
                        number(p.f_hz),
                        number(value),
                        number(std),
                    ])
                    .map_err(io)?;
            }
        }
    }
    writer
        .into_inner()
        .map_err(|e| PipelineError::Io(format!("CSV: {e}")))
}

/// summary.json's `baseline`: per window length its count, failures and errors; the
/// nonparametric response's degree, periods, coverage and errors next to the LTV ones.
pub(crate) fn to_json(
    windows: Option<&WindowBaseline>,
    nonparametric: Option<&super::nonparametric::NonparametricBaseline>,
) -> serde_json::Value {
    let rows: Vec<serde_json::Value> = windows
        .iter()
        .flat_map(|w| &w.lengths)
        .map(|l| {
            let errors: serde_json::Map<String, serde_json::Value> = l
                .errors
                .iter()
                .map(|(name, e)| (name.clone(), serde_json::json!(e)))
                .collect();
            serde_json::json!({
                "window": format!("T/{}", l.divisor),
                "length_s": l.length_s,
                "windows_fitted": l.fits.len(),
                "windows_failed": l.failed.len(),
                "first_failure": l.failed.first().map(|f| f.1.clone()),
                "errors": errors,
                "impedance_error_median": l.impedance_errors.map(|e| e[0]),
                "impedance_error_max": l.impedance_errors.map(|e| e[1]),
            })
        })
        .collect();
    let nonparametric = nonparametric.map(|np| {
        let errors: Vec<serde_json::Value> = np
            .errors
            .iter()
            .map(|e| {
                serde_json::json!({
                    "t": e.t_s,
                    "nonparametric_median": e.nonparametric[0],
                    "nonparametric_max": e.nonparametric[1],
                    "ltv_median": e.ltv[0],
                    "ltv_max": e.ltv[1],
                })
            })
            .collect();
        serde_json::json!({
            "degree": np.degree,
            "periods": np.periods,
            "points": np.points.len(),
            "coverage_2sigma": np.coverage,
            "errors": errors,
        })
    });
    serde_json::json!({ "windows": rows, "nonparametric": nonparametric })
}

/// report.md's section: per window length the windows fitted and, on a simulation, each
/// coefficient's error next to the LTV estimate's (`ltv_errors`: `(name, error, varying)`).
pub(crate) fn report_section(
    baseline: &WindowBaseline,
    ltv_errors: Option<&[(String, f64, bool)]>,
    ltv_impedance: Option<[f64; 2]>,
) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let names: Vec<String> = baseline
        .lengths
        .iter()
        .flat_map(|l| l.errors.iter().map(|(n, _)| n.clone()))
        .fold(Vec::new(), |mut acc, n| {
            if !acc.contains(&n) {
                acc.push(n);
            }
            acc
        });
    let _ = writeln!(
        s,
        "\n## Baseline: frozen LTI models on windows (`baseline.csv`, docs/method.md \"Baselines\")\n\nEach window (half overlap) fitted by the same estimator with no varying coefficient; its coefficients taken at the window's centre. Errors as for the LTV estimate: a varying coefficient's RMS over the middle 80 % relative to max |truth|, a constant's relative error.\n"
    );
    let impedance = baseline
        .lengths
        .iter()
        .any(|l| l.impedance_errors.is_some());
    let mut header: String = names.iter().map(|n| format!(" {n} error |")).collect();
    if impedance {
        header.push_str(" frozen response error, median / max |");
    }
    let columns = names.len() + usize::from(impedance);
    let _ = writeln!(
        s,
        "| model | windows fitted (failed) |{header}\n|---|---|{}",
        "---|".repeat(columns)
    );
    let impedance_cell = |e: Option<[f64; 2]>| match e {
        Some([median, max]) => format!(" {:.3} % / {:.2} % |", 100.0 * median, 100.0 * max),
        None => " - |".to_string(),
    };
    if let Some(ltv) = ltv_errors {
        let cells: String = names
            .iter()
            .map(|n| match ltv.iter().find(|e| &e.0 == n) {
                Some((_, e, _)) => format!(" {:.3} % |", 100.0 * e.abs()),
                None => " - |".to_string(),
            })
            .collect();
        let extra = if impedance {
            impedance_cell(ltv_impedance)
        } else {
            String::new()
        };
        let _ = writeln!(s, "| **LTV (this run)** | 1 record |{cells}{extra}");
    } else if impedance {
        let blanks = " - |".repeat(names.len());
        let _ = writeln!(
            s,
            "| **LTV (this run)** | 1 record |{blanks}{}",
            impedance_cell(ltv_impedance)
        );
    }
    for l in &baseline.lengths {
        let cells: String = names
            .iter()
            .map(|n| match l.errors.iter().find(|e| &e.0 == n) {
                Some((_, e)) => format!(" {:.3} % |", 100.0 * e),
                None => " - |".to_string(),
            })
            .collect();
        let extra = if impedance {
            impedance_cell(l.impedance_errors)
        } else {
            String::new()
        };
        let _ = writeln!(
            s,
            "| LTI on T/{} ({:.1} s) | {} ({}) |{cells}{extra}",
            l.divisor,
            l.length_s,
            l.fits.len(),
            l.failed.len()
        );
    }
    if let Some(first) = baseline.lengths.iter().find_map(|l| l.failed.first()) {
        let _ = writeln!(
            s,
            "\nFirst failed window (centre {:.1} s): {}",
            first.0, first.1
        );
    }
    s
}
