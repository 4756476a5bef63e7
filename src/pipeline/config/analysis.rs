//! The `[analysis]` and `[baseline]` tables of an experiment file (`docs/experiment.md`): a
//! leaf of `config.rs`, which re-exports them.

use serde::Deserialize;

/// A serde default.
pub(crate) fn default_true() -> bool {
    true
}

/// `[analysis]` (an extension of the contract).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AnalysisConfig {
    /// Simulate a validation record (another multisine realisation) when simulated
    /// (default true).
    #[serde(default = "default_true")]
    pub validation: bool,
    /// Time points of coefficients.csv and poles.csv (default 1000).
    #[serde(default = "default_points")]
    pub output_points: usize,
    /// Largest harmonic of the LPV Fourier fits, or largest degree of the polynomial ones
    /// (default 4).
    #[serde(default = "default_harmonics")]
    pub lpv_max_harmonics: usize,
    /// How a second scheduling variable enters the LPV maps (`[data] scheduling = [first,
    /// second]`): `"additive"` (default: its powers added to the map of the first),
    /// `"tensor"` (products with every function of the first) or `"either"` (BIC chooses).
    #[serde(default)]
    pub second_basis: SecondBasisKind,
    /// Write the frozen response as `impedance.csv` and a Nyquist figure: `"b_over_a"`
    /// (`B/A`) or `"minus_b_over_a"` (`-B/A`: the impedance of a cell whose current is
    /// positive on discharge); default none.
    #[serde(default)]
    pub impedance: Option<ImpedanceSign>,
    /// What the scheduling variable is: `angle` (a Fourier LPV fit) or `linear` (a
    /// polynomial one, e.g. a state of charge or a load). Default: `angle` for the simulated
    /// pendulum and joint, `linear` for the simulated battery and for measured data.
    #[serde(default)]
    pub scheduling_kind: Option<SchedulingKind>,
    /// Write figures (default true).
    #[serde(default = "default_true")]
    pub figures: bool,
}

fn default_points() -> usize {
    1000
}
fn default_harmonics() -> usize {
    4
}

/// The sign convention of the frozen response written to `impedance.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ImpedanceSign {
    /// `B/A`.
    BOverA,
    /// `-B/A`.
    MinusBOverA,
}

impl ImpedanceSign {
    /// `+1` or `-1`.
    pub fn sign(self) -> f64 {
        match self {
            ImpedanceSign::BOverA => 1.0,
            ImpedanceSign::MinusBOverA => -1.0,
        }
    }
}

/// The kind of the scheduling variable of the LPV fits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SchedulingKind {
    /// An angle in rad: a Fourier series.
    Angle,
    /// Any other variable: a polynomial over its range.
    Linear,
}

impl AnalysisConfig {
    /// The output grid's sample indices on a record of `n` samples: `output_points` (at
    /// most `n`), evenly spread from the first sample to the last.
    pub fn grid(&self, n: usize) -> Vec<usize> {
        evenly_spread(self.output_points, n)
    }
}

/// `points` sample indices (at most `n`) evenly spread from the first sample of `n` to the
/// last.
pub fn evenly_spread(points: usize, n: usize) -> Vec<usize> {
    let points = points.min(n);
    (0..points)
        .map(|i| i * (n - 1) / (points - 1).max(1))
        .collect()
}

impl Default for AnalysisConfig {
    fn default() -> Self {
        Self {
            validation: true,
            output_points: default_points(),
            lpv_max_harmonics: default_harmonics(),
            second_basis: SecondBasisKind::default(),
            scheduling_kind: None,
            impedance: None,
            figures: true,
        }
    }
}

/// `[analysis] second_basis`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SecondBasisKind {
    /// Powers of the second variable added to the map of the first.
    #[default]
    Additive,
    /// Products with every function of the first.
    Tensor,
    /// Both, chosen by BIC.
    Either,
}

impl SecondBasisKind {
    /// The analysis crate's choice.
    pub fn bases(self) -> ltvid_analysis::SecondBases {
        match self {
            Self::Additive => ltvid_analysis::SecondBases::Additive,
            Self::Tensor => ltvid_analysis::SecondBases::Tensor,
            Self::Either => ltvid_analysis::SecondBases::Either,
        }
    }
}

/// The largest `[analysis] lpv_max_harmonics` accepted.
pub const MAX_LPV_HARMONICS: usize = 20;

/// `[baseline]`: what a user would fit instead, beside the LTV estimate
/// (`docs/method.md`, "Baselines").
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaselineConfig {
    /// Fit frozen LTI models on windows of the record (default false).
    #[serde(default)]
    pub windows: bool,
    /// The window lengths as divisors of the record: `T/d` (default `[4, 8, 16, 32]`).
    #[serde(default = "default_divisors")]
    pub window_divisors: Vec<usize>,
    /// The nonparametric response at the excited lines per period of the excitation,
    /// smoothed in time (default false; needs the period: simulated, or `[data] period_s`).
    #[serde(default)]
    pub nonparametric: bool,
    /// Degree of the nonparametric response's polynomials in time (default 3).
    #[serde(default = "default_degree")]
    pub nonparametric_degree: usize,
    /// The battery engineer's equivalent circuit `R0 + n RC` (n by BIC, up to
    /// `ecm_max_stages`), fitted on the whole record along the scheduling column and kept in
    /// `lpv.json` for `predict` (`crate::pipeline::baselines::ecm`).
    #[serde(default)]
    pub ecm: bool,
    /// The most RC stages the equivalent circuit tries.
    #[serde(default = "default_ecm_stages")]
    pub ecm_max_stages: usize,
}

fn default_ecm_stages() -> usize {
    3
}

fn default_degree() -> usize {
    3
}

fn default_divisors() -> Vec<usize> {
    vec![4, 8, 16, 32]
}

impl Default for BaselineConfig {
    fn default() -> Self {
        Self {
            windows: false,
            window_divisors: default_divisors(),
            nonparametric: false,
            nonparametric_degree: default_degree(),
            ecm: false,
            ecm_max_stages: default_ecm_stages(),
        }
    }
}
