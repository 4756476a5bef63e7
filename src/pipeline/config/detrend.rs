//! `[detrend]`: how the slow part is separated from the small signal.

use serde::Deserialize;

use crate::pipeline::config::AutoOr;

/// Detrending mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DetrendMode {
    /// Detrend (the paper's Proposition 1).
    #[default]
    SmallSignal,
    /// No detrending; the smooth term absorbs the large signal (Proposition 2).
    LargeSignal,
}

/// `[detrend]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DetrendConfig {
    /// `small_signal` (default) or `large_signal`.
    #[serde(default)]
    pub mode: DetrendMode,
    /// Number of (co)sine functions, or `"auto"` (BIC); default 4.
    #[serde(default = "default_terms")]
    pub terms: AutoOr<usize>,
    /// Largest number tried with `terms = "auto"` (default 10).
    #[serde(default = "default_max_terms")]
    pub max_terms: usize,
    /// The slow part's form: `harmonics` (default: the paper's line plus `terms`
    /// (co)sines) or `smooth` (`ltvid_signals::smooth_trend`, any smooth trajectory).
    #[serde(default)]
    pub method: SlowPartMethod,
    /// `smooth`: every basis function below this frequency (Hz); default 0.8 of the band's
    /// lower edge.
    #[serde(default)]
    pub cutoff_hz: Option<f64>,
    /// The output's slow part as a prediction's scheduling variable reads it (a model
    /// scheduled on the output's trend): the trend plus its remainder on the DFT bins
    /// between the excitation's lines up to this frequency (Hz;
    /// `ltvid_signals::slow_part_between_lines`); default [`SCHEDULING_CUTOFF_SHARE`] times
    /// the band's lower edge, `0` for the trend alone. Needs the excitation's period (the
    /// simulated multisine's, or `[data] period_s`) and a record of whole periods.
    #[serde(default)]
    pub scheduling_cutoff_hz: Option<f64>,
}

/// `[detrend] method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SlowPartMethod {
    /// A line plus `terms` (co)sines of the record (the paper's).
    #[default]
    Harmonics,
    /// A smooth function below `cutoff_hz`, its smoothness chosen by the evidence.
    Smooth,
}

/// The default cut-off of the smooth slow part, as a share of the band's lower edge.
pub const SMOOTH_CUTOFF_SHARE: f64 = 0.8;

/// The default cut-off of the scheduling variable's remainder read between the lines, as a
/// multiple of the band's lower edge (the pendulum along sine setpoints of 130-530 s reads
/// the same `a0` within 0.02 points for 3 to 8: `docs/benchmarks.md`).
pub const SCHEDULING_CUTOFF_SHARE: f64 = 3.0;

fn default_terms() -> AutoOr<usize> {
    AutoOr::Value(4)
}
fn default_max_terms() -> usize {
    10
}

impl Default for DetrendConfig {
    fn default() -> Self {
        Self {
            mode: DetrendMode::SmallSignal,
            terms: default_terms(),
            max_terms: default_max_terms(),
            method: SlowPartMethod::default(),
            cutoff_hz: None,
            scheduling_cutoff_hz: None,
        }
    }
}
