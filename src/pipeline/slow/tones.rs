//! Narrowband output between the excitation's lines (`[estimator] tones_hz`,
//! docs/method.md "Tones between the lines"): a tone the input does not explain, such as a
//! battery's OCV ripple swept through in time, found in the output's small signal
//! (`ltvid_signals::narrowband_tones`) and handed to the estimator, which fits it beside
//! the model as a disturbance whose amplitude drifts slowly.

use std::borrow::Cow;

use ltvid_signals::narrowband_tones;
use serde::Serialize;

use crate::pipeline::config::{AutoOr, ExperimentConfig};
use crate::pipeline::data::period::declared_period;

/// One tone the estimator models (`summary.json` `tones`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OutputTone {
    /// Its frequency, Hz.
    pub hz: f64,
    /// Its amplitude in the output's units, when found (`None` when given).
    pub amplitude: Option<f64>,
    /// Its peak's power over the same place in the neighbouring gaps, when found.
    pub power_ratio: Option<f64>,
}

/// The tones of the experiment: the given ones, or with `"auto"` those found in the
/// output's small signal `y_small` between the lines of the declared period (none without
/// a period, or on a record that holds no whole number of periods).
pub(crate) fn output_tones(config: &ExperimentConfig, y_small: &[f64], ts: f64) -> Vec<OutputTone> {
    match &config.estimator.tones_hz {
        AutoOr::Value(given) => given
            .iter()
            .map(|hz| OutputTone {
                hz: *hz,
                amplitude: None,
                power_ratio: None,
            })
            .collect(),
        AutoOr::Auto => declared_period(config)
            .and_then(|period| narrowband_tones(y_small, ts, period, config.estimator.band_hz).ok())
            .unwrap_or_default()
            .into_iter()
            .map(|tone| OutputTone {
                hz: tone.hz,
                amplitude: Some(tone.amplitude),
                power_ratio: Some(tone.power_ratio),
            })
            .collect(),
    }
}

/// `config` with its tones resolved to `tones` (itself when they were given).
pub(crate) fn with_tones<'a>(
    config: &'a ExperimentConfig,
    tones: &[OutputTone],
) -> Cow<'a, ExperimentConfig> {
    match config.estimator.tones_hz {
        AutoOr::Value(_) => Cow::Borrowed(config),
        AutoOr::Auto => {
            let mut resolved = config.clone();
            resolved.estimator.tones_hz = AutoOr::Value(tones.iter().map(|t| t.hz).collect());
            Cow::Owned(resolved)
        }
    }
}

/// report.md's line: each tone's frequency, amplitude and ratio (or "given"); `None`
/// without tones.
pub(crate) fn tones_line(tones: &[OutputTone]) -> Option<String> {
    if tones.is_empty() {
        return None;
    }
    let each: Vec<String> = tones
        .iter()
        .map(|t| match (t.amplitude, t.power_ratio) {
            (Some(a), Some(q)) => format!(
                "{:.6} Hz (amplitude {a:.3e}, {q:.2e} times the same place in the neighbouring gaps)",
                t.hz
            ),
            _ => format!("{:.6} Hz (given)", t.hz),
        })
        .collect();
    Some(format!(
        "Narrowband output between the excitation's lines, fitted as disturbances beside the model (docs/method.md \"Tones between the lines\"): {}.",
        each.join("; ")
    ))
}
