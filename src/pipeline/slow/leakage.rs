//! How well the slow part was separated (`summary.json` `slow_part`,
//! `slow_part_not_separated`): after the separation, each small signal's own slow remainder,
//! its leakage into the band against the noise floor above the band
//! (`ltvid_signals::slow_leakage`), and, when the scheduling variable is the output's slow
//! part, the remainder as a share of the scheduling range (docs/method.md "How well the
//! slow part was separated").
//!
//! The warning reads the share, not the leakage: the remainder is smooth, so its leakage is
//! a smooth function of frequency, which the transient terms absorb (the shipped pendulum's
//! output leaks 145 times its floor, and its coefficients are the same without the smooth
//! term); what no term absorbs is the scheduling variable off by the remainder, and every
//! coefficient read against it.

use ltvid_estimator::{FLOOR_WINDOWS, out_of_band_window};
use ltvid_signals::{SlowLeakage, highest_white_noise_floor, slow_leakage};
use serde::Serialize;

use crate::pipeline::config::{DetrendMode, ExperimentConfig, SlowPartMethod};
use crate::pipeline::warning::{Warning, WarningCode};

/// The remainder's share of the scheduling range above which `slow_part_not_separated` is
/// raised. Measured on the pendulum along a sine setpoint of period 170 s (which does not
/// divide the record; `tests/slow_part.rs`): the smooth slow part leaves 1e-9, the line
/// plus (co)sines by BIC 0.37 % with the LPV map of a0 as good (residual 6.19 against
/// 6.10), four fixed terms 16 % with the map's residual tripled (18.9); the shipped
/// experiments read at most 0.017 %.
pub const SCHEDULING_SHARE: f64 = 0.01;

/// One signal's reading: its remainder, its leakage and the floor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SignalLeakage {
    /// RMS of the slow remainder over the record, in the signal's units.
    pub remainder_rms: f64,
    /// The remainder's RMS per band bin (unnormalised DFT).
    pub leakage_bin_rms: f64,
    /// The noise floor's RMS per band bin.
    pub noise_bin_rms: f64,
    /// The leakage over the floor (above 1: not separated).
    pub ratio: f64,
}

impl From<SlowLeakage> for SignalLeakage {
    fn from(reading: SlowLeakage) -> Self {
        Self {
            remainder_rms: reading.remainder_rms,
            leakage_bin_rms: reading.band_bin_rms,
            noise_bin_rms: reading.noise_bin_rms,
            ratio: reading.ratio(),
        }
    }
}

/// The reading of both signals (`summary.json` `slow_part`); a signal is `None` when the
/// floor cannot be read (no room above the band, or the record too short for the smooth
/// remainder).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SlowPartReading {
    /// The input's small signal.
    pub input: Option<SignalLeakage>,
    /// The output's small signal.
    pub output: Option<SignalLeakage>,
    /// The output's remainder RMS over the range of its slow part, when the scheduling
    /// variable is the output's slow part (`None` for a scheduling column).
    pub scheduling_share: Option<f64>,
}

/// One signal's reading against its own floor above the band, `None` when either cannot be
/// read (the floor's window is empty or has too few bins, the remainder's basis is too
/// large for the record).
fn read_signal(small: &[f64], ts: f64, band_hz: [f64; 2]) -> Option<SignalLeakage> {
    // Read where and as the estimator's noise check reads it.
    let window = out_of_band_window(band_hz, ts)?;
    let floor = highest_white_noise_floor(small, ts, window, FLOOR_WINDOWS).ok()?;
    // A zero or non-finite floor (a noiseless simulation reads its rounding) has no ratio.
    let variance = Some(floor.variance).filter(|v| v.is_finite() && *v > 0.0)?;
    slow_leakage(small, ts, band_hz, variance)
        .ok()
        .map(SignalLeakage::from)
}

/// The reading of the small signals `(u_used, y_used)` in small-signal mode (`None` in
/// large-signal mode, where nothing is separated); `output_trend` the output's slow part.
pub(crate) fn slow_part_reading(
    config: &ExperimentConfig,
    (u_used, y_used, ts): (&[f64], &[f64], f64),
    output_trend: Option<&[f64]>,
) -> Option<SlowPartReading> {
    if config.detrend.mode == DetrendMode::LargeSignal {
        return None;
    }
    let band = config.estimator.band_hz;
    let output = read_signal(y_used, ts, band);
    let scheduled_on_output = config.scheduling_column().is_none();
    let scheduling_share = match (output, output_trend) {
        (Some(reading), Some(trend)) if scheduled_on_output => {
            let (low, high) = trend
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                    (l.min(*v), h.max(*v))
                });
            Some(reading.remainder_rms / (high - low)).filter(|s| s.is_finite())
        }
        _ => None,
    };
    Some(SlowPartReading {
        input: read_signal(u_used, ts, band),
        output,
        scheduling_share,
    })
}

/// `slow_part_not_separated` when the output's remainder exceeds [`SCHEDULING_SHARE`] of
/// the scheduling range.
pub(crate) fn slow_part_warning(
    config: &ExperimentConfig,
    reading: Option<&SlowPartReading>,
) -> Option<Warning> {
    let reading = reading?;
    let share = reading.scheduling_share.filter(|s| *s > SCHEDULING_SHARE)?;
    let output = reading.output?;
    let remedy = match config.detrend.method {
        SlowPartMethod::Harmonics => {
            "a slow trajectory the line plus (co)sines cannot follow: set [detrend] method = \"smooth\""
        }
        SlowPartMethod::Smooth => {
            "slow content near the band's lower edge, above the smooth part's cut-off: raise [detrend] cutoff_hz toward f_min, or raise band_hz's f_min"
        }
    };
    Some(Warning::new(
        WarningCode::SlowPartNotSeparated,
        format!(
            "the output's small signal keeps a slow remainder of RMS {:.3e}, {:.2} % of the scheduling range (above {} %): the scheduling variable, the output's slow part, is off by that much, and so is every coefficient read against it; likely {remedy}",
            output.remainder_rms,
            100.0 * share,
            100.0 * SCHEDULING_SHARE
        ),
    ))
}

impl SlowPartReading {
    /// report.md's line: each signal's remainder and leakage, and the scheduling share.
    pub(crate) fn report_line(&self) -> String {
        let signal = |name: &str, r: Option<SignalLeakage>| match r {
            Some(r) => format!(
                "{name}: remainder RMS {:.3e}, leakage into the band {:.3} times the noise floor",
                r.remainder_rms, r.ratio
            ),
            None => format!("{name}: not read (no room above the band for the floor)"),
        };
        let share = match self.scheduling_share {
            Some(share) => format!(
                "; the output's remainder is {:.3} % of the scheduling range (warned above {} %)",
                100.0 * share,
                100.0 * SCHEDULING_SHARE
            ),
            None => String::new(),
        };
        format!(
            "Slow part left in the small signals (docs/method.md \"How well the slow part was separated\"): {}; {}{share}. A smooth remainder's leakage is absorbed by the transient terms; the share is what the scheduling variable is off by.",
            signal("input", self.input),
            signal("output", self.output)
        )
    }
}
