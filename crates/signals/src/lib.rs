//! # ltvid-signals
//!
//! Signals for identifying a nonlinear system as a linear time-varying (LTV) model along a
//! slow setpoint: the experiment's excitation, the split of measured signals into a slow
//! trend and a small fast part, and DFT helpers with a documented normalisation.
//!
//! - [`multisine`]: `r(t) = sum_l A_l cos(2 pi f_l t + phi_l)` on a grid `f_l = k_l / T_ms`;
//!   line selection (all, odd, random-odd, random count), phases (random, Schroeder,
//!   crest-factor optimised, see [`crest`]), exact continuous-time value and derivative.
//! - [`detrend()`]: `x ~ c0 + c1 t + K slow (co)sines`, `K` fixed or chosen by BIC.
//! - [`dft`]: planned real FFTs (`X(k) = sum x[n] exp(-j 2 pi k n / N)`), bins of a band,
//!   excited and non-excited bins of a periodic multisine; [`BandDft`], the DFT on a band's
//!   bins alone by the chirp-z transform where a record's length has a large prime factor.
//! - [`noise_floor`]: the level of white noise in a signal, from second differences of its
//!   DFT over a band where the signal has no content of its own.
//! - [`between_lines`]: the slow part's remainder inside the band, read on the DFT bins
//!   between an excitation's lines (a scheduling signal whose harmonics reach the band).
//! - [`period`]: the lag at which an excitation repeats, against its declared period (a
//!   clock-rate error or dropped samples).
//!
//! The crate depends on no other crate of the workspace and reads no file.
//!
//! # Example
//! ```
//! use ltvid_signals::{LineSelection, MultisineSpec, PhaseMethod, detrend, TrendTerms};
//!
//! // The paper's pendulum multisine: 150 random lines in [0.01, 4] Hz, period 100 s.
//! let mut spec = MultisineSpec::new(100.0, [0.01, 4.0], std::f64::consts::PI / 50.0);
//! spec.selection = LineSelection::Random;
//! spec.lines = Some(150);
//! spec.phases = PhaseMethod::Schroeder;
//! let ms = spec.design()?;
//! assert_eq!(ms.lines().len(), 150);
//! assert!((ms.rms() - std::f64::consts::PI / 50.0).abs() < 1e-12);
//!
//! // A slow ramp plus the multisine, sampled at 100 Hz over 4 periods; remove the ramp.
//! let r = ms.sample(100.0, 40_000);
//! let x: Vec<f64> = r.iter().enumerate().map(|(n, v)| 0.01 * n as f64 / 100.0 + v).collect();
//! let out = detrend(&x, 0.01, TrendTerms::Fixed(4), Some(0.01))?;
//! let err2: f64 = out.detrended.iter().zip(&r).map(|(a, b)| (a - b).powi(2)).sum();
//! let pow2: f64 = r.iter().map(|v| v * v).sum();
//! assert!(err2 / pow2 < 0.01); // the trend took less than 1 % of the multisine's power
//! # Ok::<(), ltvid_signals::SignalsError>(())
//! ```

pub mod between_lines;
pub mod crest;
pub mod detrend;
pub mod dft;
pub mod error;
pub mod leakage;
mod lines;
pub mod multisine;
pub mod noise_floor;
pub mod period;
pub mod phases;
pub mod roots;
pub mod smooth;
pub mod tones;

pub use between_lines::slow_part_between_lines;
pub use crest::{CrestOptions, CrestResult, optimise_phases};
pub use detrend::{Detrended, TrendTerms, detrend};
pub use dft::{
    BandDft, BandWorkspace, BinClasses, DftBuffers, RealDft, band_bins, bin_frequency_hz,
    check_band, check_band_edges, classify_bins,
};
pub use error::{Result, SignalsError, first_non_finite, is_positive_finite};
pub use leakage::{REMAINDER_CUTOFF_SHARE, SlowLeakage, slow_leakage};
pub use multisine::{
    Line, LineSelection, Multisine, MultisineSpec, PhaseMethod, crest_factor, schroeder_phases,
    select_lines,
};
pub use noise_floor::{
    HighestFloor, MIN_NOISE_BINS, NoiseFloor, highest_white_noise_floor,
    highest_white_noise_floor_given_input, white_noise_floor,
};
pub use period::{PERIOD_TOLERANCE, PeriodReading, read_period};
pub use roots::quadratic_roots;
pub use smooth::{MAX_SMOOTH_FUNCTIONS, SmoothTrend, smooth_trend};
pub use tones::{NarrowbandTone, narrowband_tones};
