//! The settings of an [`LtvEstimator`](crate::LtvEstimator) (the enums of the builder's
//! setters, their limits) and `Settings`, the validated whole that the fit's stages read:
//! a leaf module, imported by every stage, importing none.

use serde::{Deserialize, Serialize};

use crate::controller::Controller;
use crate::model::ModelStructure;

/// The largest output or input order accepted.
pub const MAX_ORDER: usize = 20;

/// The most IWLS passes accepted (the passes stop earlier when they converge).
pub const MAX_IWLS_ITERATIONS: usize = 100;

/// The most transient terms accepted.
pub const MAX_TRANSIENT_TERMS: usize = 50;

/// The widest local mean of the noise estimate, in bins.
pub const MAX_NOISE_WINDOW_BINS: usize = 100_001;

/// The range of a fixed length scale or prior std: their squares and inverse squares stay
/// normal numbers.
pub const HYPER_RANGE: [f64; 2] = [1e-150, 1e150];

/// How the input behaves between samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum Intersample {
    /// Sampled band-limited signal: the DFT is the Fourier coefficient.
    #[default]
    BandLimited,
    /// Zero-order hold: `u[n]` held over `[n Ts, (n+1) Ts)`; the input's DFT is multiplied
    /// by `(1 - exp(-j w Ts)) / (j w Ts)`.
    Zoh,
}

impl Intersample {
    /// The setting's name in an experiment file: `band_limited` or `zoh`.
    pub fn name(self) -> &'static str {
        match self {
            Self::BandLimited => "band_limited",
            Self::Zoh => "zoh",
        }
    }
}

/// How the coefficients are solved for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum Method {
    /// Least squares, then regularised generalised total least squares with the noise Gram
    /// of the regressors (consistent under sensor noise on the output, in open and closed
    /// loop; `docs/method.md`, "Noisy measurements").
    #[default]
    Gtls,
    /// Least squares with IWLS only (biased when the measured output is noisy).
    Ls,
}

impl Method {
    /// True for the methods that correct the sensor noise on the output (their passes
    /// report `gtls_passes` and `gtls_converged`): decided by a `match`, so a new method
    /// must say.
    pub fn errors_in_variables(self) -> bool {
        match self {
            Method::Gtls => true,
            Method::Ls => false,
        }
    }
}

/// How the frequency bins are weighted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum BinWeighting {
    /// [`BinWeighting::Residual`] without input dynamics (`nb = 0`, the paper's
    /// structures), [`BinWeighting::OutputError`] with them (`nb >= 1`: impedances and
    /// other responses over decades).
    #[default]
    Auto,
    /// IWLS: each bin by the inverse of the local mean of the squared residual (the paper's).
    Residual,
    /// The output error (Sanathanan-Koerner): each bin by `c_k / mean_t |A(t, jw_k)|^2`
    /// from the previous estimate (first `c_k / |w_k|^(2 na)`), with `c_k = 1 / f_k` (a
    /// uniform density over log-frequency): the equation error divided by `A` is the
    /// output error, so every decade of the band counts alike (`docs/method.md`).
    OutputError,
}

/// Whether [`Method::Gtls`] checks its noise level against the output's noise floor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum NoiseCheck {
    /// Read the white-noise floor of the measured output above the band, on
    /// `[1.25 f_max, 0.8 f_Nyquist]` where the model has no signal
    /// ([`ltvid_signals::white_noise_floor`]). When the GTLS noise level exceeds
    /// [`NOISE_FLOOR_RATIO`] times that floor, the residual is model error (a nonlinearity,
    /// a misfit), not sensor noise, and correcting for it as noise would be wrong: the
    /// least-squares estimate is kept. Without 32 bins there, no check.
    #[default]
    OutOfBand,
    /// [`NoiseCheck::OutOfBand`] on the output less its response to the input there
    /// ([`ltvid_signals::highest_white_noise_floor_given_input`]): for an open loop whose
    /// input has power above the band (a drive cycle, a PRBS), where the output's floor is
    /// its response, not noise. In a closed loop the input carries the output's noise,
    /// which this would take away: there it reads as [`NoiseCheck::OutOfBand`].
    GivenInput,
    /// Trust the GTLS noise level as it is.
    Off,
}

/// The GTLS noise level may exceed the out-of-band noise floor by this factor (10 in std)
/// before the residual counts as model error ([`NoiseCheck::OutOfBand`]).
pub const NOISE_FLOOR_RATIO: f64 = 100.0;

/// A hyperparameter fixed by the user or tuned by the evidence.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Hyper {
    /// Maximise the log marginal likelihood.
    Auto,
    /// This value.
    Fixed(f64),
}

impl From<f64> for Hyper {
    /// A fixed value.
    fn from(value: f64) -> Self {
        Self::Fixed(value)
    }
}

/// The validated settings of an [`LtvEstimator`], on which the fit's stages work (a leaf
/// type, so that the stages need not import the estimator that calls them).
#[derive(Debug, Clone)]
pub(crate) struct Settings {
    pub(crate) structure: ModelStructure,
    pub(crate) band_hz: [f64; 2],
    pub(crate) length_scale: Hyper,
    pub(crate) prior_std: Hyper,
    pub(crate) iwls_iterations: usize,
    pub(crate) tolerance: f64,
    pub(crate) smooth_term: bool,
    /// Output tones (Hz) the input does not explain, each entering with a slowly varying
    /// amplitude: [`TONE_MODULATORS`] Legendre polynomials times a cosine and a sine
    /// (`spectra::tone_column`).
    pub(crate) tones_hz: Vec<f64>,
    pub(crate) transient_terms: usize,
    pub(crate) intersample: Intersample,
    pub(crate) padding_factor: f64,
    pub(crate) cutoff: f64,
    pub(crate) basis_count: Option<usize>,
    pub(crate) noise_window_bins: usize,
    pub(crate) method: Method,
    pub(crate) feedback: Feedback,
    pub(crate) sandwich: bool,
    pub(crate) noise_check: NoiseCheck,
    /// Never `Auto`: resolved by `build`.
    pub(crate) weighting: BinWeighting,
}

/// Where white sensor noise on the measured output goes.
#[derive(Debug, Clone, PartialEq, Default)]
#[non_exhaustive]
pub enum Feedback {
    /// Open loop: the input is not affected by the output's noise.
    #[default]
    Open,
    /// Closed loop `u = C (r - y_meas)`: the noise is fed back through this controller.
    Closed(Controller),
}

/// The amplitude modulators of each tone (Legendre polynomials of degree 0 to 2 in `t/T`):
/// enough for an amplitude that drifts with slowly varying coefficients, narrow enough
/// (about `1.5 / T` wide) to leave the neighbouring lines to the model.
pub const TONE_MODULATORS: usize = 3;

/// The most tones an estimator takes (each adds `2 TONE_MODULATORS` unknowns): a record
/// with more narrowband output than this is not what the model of a few disturbances beside
/// the dynamics is for. The same bound as the tones `ltvid_signals::narrowband_tones` finds.
pub const MAX_TONES: usize = ltvid_signals::tones::MAX_NARROWBAND_TONES;
