//! Multisine design: line selection, phases, crest-factor optimisation, evaluation.
//!
//! A multisine of period `T_ms` is
//!
//! ```text
//! r(t) = sum_l A_l cos(2 pi f_l t + phi_l),     f_l = k_l / T_ms,
//! ```
//!
//! with lines on harmonics `k_l` of `1/T_ms` inside a band `[f_min, f_max]`. Its crest
//! factor is `max |r| / RMS(r)` of the sampled periodic signal; a low one lets the
//! experiment put the most power into the system for a given peak.
//!
//! # Phases
//! - **Random**: independent uniform phases (seeded ChaCha8 generator).
//! - **Schroeder**: `phi_l = -2 pi sum_{i<l} (l - i) p_i` with `p_i = A_i^2 / sum A^2`
//!   (for a flat spectrum `phi_l = -pi l (l - 1) / L`). Schroeder (1970).
//! - **Optimised** ([`crate::crest`]): time-domain clipping with amplitude restoration
//!   (Van der Ouderaa, Schoukens and Renneboog, 1988), then minimisation of the `L_p`
//!   norm of the signal for increasing even `p` (Guillaume, Schoukens, Pintelon and Kollár,
//!   1991), from several starts; the iterate with the lowest sampled crest factor is kept.
//!
//! # References
//! - M. R. Schroeder, "Synthesis of low-peak-factor signals and binary sequences with low
//!   autocorrelation", IEEE Trans. Inf. Theory 16, 1970.
//! - E. Van der Ouderaa, J. Schoukens, J. Renneboog, "Peak factor minimization using a
//!   time-frequency domain swapping algorithm", IEEE Trans. Instrum. Meas. 37, 1988.
//! - P. Guillaume, J. Schoukens, R. Pintelon, I. Kollár, "Crest-factor minimization using
//!   nonlinear Chebyshev approximation methods", IEEE Trans. Instrum. Meas. 40, 1991.

use std::f64::consts::PI;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::crest::{CrestOptions, optimise_phases};
use crate::dft::RealDft;
use crate::error::{Result, SignalsError, check_positive};
pub use crate::lines::{LineSelection, select_lines};
pub use crate::phases::{crest_factor, random_phases, schroeder_phases};

/// The most samples one multisine period may hold at its design rate: 10^7 (the design
/// tabulates a period and takes its FFT in every crest-factor iteration).
pub const MAX_PERIOD_SAMPLES: f64 = 1e7;

/// How many designs [`MultisineSpec::design`] remembers (the oldest is forgotten first).
pub const REMEMBERED_DESIGNS: usize = 16;

/// The designs remembered, oldest first; a slot is filled once, by the first caller.
type DesignSlot = std::sync::Arc<std::sync::OnceLock<Option<Multisine>>>;
static DESIGNS: std::sync::Mutex<Vec<(MultisineSpec, DesignSlot)>> =
    std::sync::Mutex::new(Vec::new());

/// How the phases are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PhaseMethod {
    /// Independent uniform phases in `[0, 2 pi)`.
    Random,
    /// Schroeder's closed-form phases.
    Schroeder,
    /// Crest-factor optimisation (clipping, then `L_p` descent); see [`crate::crest`].
    #[serde(alias = "optimized")]
    Optimised,
}

fn default_selection() -> LineSelection {
    LineSelection::All
}
fn default_phases() -> PhaseMethod {
    PhaseMethod::Optimised
}
fn default_seed() -> u64 {
    1
}
fn default_rate() -> f64 {
    100.0
}

/// Plain-data description of a multisine (the `[simulate.multisine]` section of an
/// experiment file, and the spec of `cargo xtask multisine`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MultisineSpec {
    /// Period `T_ms` in seconds; lines sit on harmonics of `1 / period_s`.
    pub period_s: f64,
    /// Band `[f_min, f_max]` in Hz.
    pub band_hz: [f64; 2],
    /// Line selection (default `all`).
    #[serde(default = "default_selection")]
    pub selection: LineSelection,
    /// Number of lines for `selection = "random"` (ignored otherwise).
    #[serde(default)]
    pub lines: Option<usize>,
    /// Phase method (default `optimised`).
    #[serde(default = "default_phases")]
    pub phases: PhaseMethod,
    /// RMS of the signal, in the signal's unit.
    pub rms: f64,
    /// Relative amplitudes, one per selected line (default flat).
    #[serde(default)]
    pub amplitudes: Option<Vec<f64>>,
    /// Seed of the random line selection and phases (default 1).
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Rate in Hz at which the crest factor is measured and optimised (default 100 Hz).
    #[serde(default = "default_rate")]
    pub sample_rate_hz: f64,
}

impl MultisineSpec {
    /// A flat multisine on all lines of the band, optimised phases, seed 1, 100 Hz.
    pub fn new(period_s: f64, band_hz: [f64; 2], rms: f64) -> Self {
        Self {
            period_s,
            band_hz,
            selection: LineSelection::All,
            lines: None,
            phases: PhaseMethod::Optimised,
            rms,
            amplitudes: None,
            seed: 1,
            sample_rate_hz: 100.0,
        }
    }

    /// Build the multisine: select lines, choose phases, scale to the RMS.
    ///
    /// The design is a pure function of the spec, and the crest-factor optimisation costs
    /// about 0.1 s for 10 000 samples a period; so the last [`REMEMBERED_DESIGNS`] specs
    /// designed in this process are remembered (their lines only: a few kB each), and a
    /// spec designed again, or at the same time on another thread, is designed once. The
    /// result is the same to the bit as [`MultisineSpec::design_with`] with the default
    /// options.
    pub fn design(&self) -> Result<Multisine> {
        let slot = {
            let mut designs = DESIGNS.lock().unwrap_or_else(|e| e.into_inner());
            match designs.iter().find(|(spec, _)| spec == self) {
                Some((_, slot)) => std::sync::Arc::clone(slot),
                None => {
                    if designs.len() == REMEMBERED_DESIGNS {
                        designs.remove(0);
                    }
                    let slot = std::sync::Arc::new(std::sync::OnceLock::new());
                    designs.push((self.clone(), std::sync::Arc::clone(&slot)));
                    slot
                }
            }
        };
        // An error is not remembered: it is computed again (a spec's checks are cheap).
        match slot.get_or_init(|| self.design_with(&CrestOptions::default()).ok()) {
            Some(multisine) => Ok(multisine.clone()),
            None => self.design_with(&CrestOptions::default()),
        }
    }

    /// As [`MultisineSpec::design`], with explicit crest-factor optimisation options.
    pub fn design_with(&self, options: &CrestOptions) -> Result<Multisine> {
        check_positive("multisine period", self.period_s)?;
        check_positive("multisine RMS", self.rms)?;
        check_positive("multisine sample rate", self.sample_rate_hz)?;
        let table = self.period_s * self.sample_rate_hz;
        if table.is_nan() || table > MAX_PERIOD_SAMPLES {
            return Err(SignalsError::TooLarge {
                what: "the multisine period (period_s x sample_rate_hz samples)",
                count: table,
                limit: MAX_PERIOD_SAMPLES,
            });
        }
        crate::dft::check_band(self.band_hz, 1.0 / self.sample_rate_hz)?;
        if self.band_hz[1] >= 0.5 * self.sample_rate_hz {
            return Err(SignalsError::InvalidBand {
                f_min: self.band_hz[0],
                f_max: self.band_hz[1],
                reason: format!(
                    "reaches Nyquist {} Hz of the design rate; lines must lie strictly below it",
                    0.5 * self.sample_rate_hz
                ),
            });
        }
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let harmonics = select_lines(
            self.period_s,
            self.band_hz,
            self.selection,
            self.lines,
            &mut rng,
        )?;
        let amplitudes = match &self.amplitudes {
            None => vec![1.0; harmonics.len()],
            Some(a) => {
                if a.len() != harmonics.len() {
                    return Err(SignalsError::AmplitudeCount {
                        given: a.len(),
                        lines: harmonics.len(),
                    });
                }
                crate::error::check_finite("multisine amplitudes", a)?;
                if a.iter().any(|v| *v < 0.0) || a.iter().all(|v| *v == 0.0) {
                    return Err(SignalsError::NotPositive {
                        what: "multisine amplitudes (all non-negative, one positive)",
                        value: a.iter().cloned().fold(f64::INFINITY, f64::min),
                    });
                }
                a.clone()
            }
        };
        let samples_per_period = (self.period_s * self.sample_rate_hz).round() as usize;
        let phases = match self.phases {
            PhaseMethod::Random => random_phases(harmonics.len(), &mut rng),
            PhaseMethod::Schroeder => schroeder_phases(&amplitudes),
            PhaseMethod::Optimised => {
                optimise_phases(
                    &harmonics,
                    &amplitudes,
                    samples_per_period,
                    options,
                    &mut rng,
                )
                .phases
            }
        };
        let mut multisine = Multisine::from_lines(self.period_s, harmonics, amplitudes, phases)?;
        multisine.scale_to_rms(self.rms)?;
        Ok(multisine)
    }
}

/// One line of a multisine.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Line {
    /// Harmonic number `k_l` of `1 / T_ms`.
    pub harmonic: usize,
    /// Frequency `k_l / T_ms` in Hz.
    pub f_hz: f64,
    /// Amplitude `A_l` (peak of the cosine, signal's unit).
    pub amplitude: f64,
    /// Phase `phi_l` in rad.
    pub phase_rad: f64,
}

/// A periodic multisine, evaluable in continuous time.
#[derive(Debug, Clone, PartialEq)]
pub struct Multisine {
    period_s: f64,
    lines: Vec<Line>,
}

impl Multisine {
    /// A multisine from explicit harmonics, amplitudes and phases.
    pub fn from_lines(
        period_s: f64,
        harmonics: Vec<usize>,
        amplitudes: Vec<f64>,
        phases: Vec<f64>,
    ) -> Result<Self> {
        check_positive("multisine period", period_s)?;
        if harmonics.len() != amplitudes.len() || harmonics.len() != phases.len() {
            return Err(SignalsError::LengthMismatch {
                what: "multisine harmonics, amplitudes and phases",
                left: harmonics.len(),
                right: amplitudes.len().min(phases.len()),
            });
        }
        if harmonics.is_empty() {
            return Err(SignalsError::Empty {
                what: "multisine line list",
            });
        }
        crate::error::check_finite("multisine amplitudes", &amplitudes)?;
        crate::error::check_finite("multisine phases", &phases)?;
        let lines = harmonics
            .into_iter()
            .zip(amplitudes)
            .zip(phases)
            .map(|((harmonic, amplitude), phase_rad)| Line {
                harmonic,
                f_hz: harmonic as f64 / period_s,
                amplitude,
                phase_rad,
            })
            .collect();
        Ok(Self { period_s, lines })
    }

    /// The period `T_ms` in seconds.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// The lines, in increasing frequency.
    pub fn lines(&self) -> &[Line] {
        &self.lines
    }

    /// The harmonic numbers of the lines.
    pub fn harmonics(&self) -> Vec<usize> {
        self.lines.iter().map(|l| l.harmonic).collect()
    }

    /// Continuous-time RMS, `sqrt(sum A_l^2 / 2)` (exact for distinct non-zero lines).
    pub fn rms(&self) -> f64 {
        (self
            .lines
            .iter()
            .map(|l| l.amplitude * l.amplitude)
            .sum::<f64>()
            / 2.0)
            .sqrt()
    }

    /// Scale all amplitudes so that the RMS equals `rms`.
    pub fn scale_to_rms(&mut self, rms: f64) -> Result<()> {
        check_positive("multisine RMS", rms)?;
        let factor = rms / self.rms();
        self.lines.iter_mut().for_each(|l| l.amplitude *= factor);
        Ok(())
    }

    /// Value `r(t)` at any time `t` (seconds).
    pub fn value(&self, t: f64) -> f64 {
        self.lines
            .iter()
            .map(|l| l.amplitude * (2.0 * PI * l.f_hz * t + l.phase_rad).cos())
            .sum()
    }

    /// First derivative `r'(t)` at any time `t`.
    pub fn derivative(&self, t: f64) -> f64 {
        self.derivative_of_order(1, t)
    }

    /// The derivative of order `m` at any time `t`, in closed form from the lines:
    /// `r^(m)(t) = sum_k A_k w_k^m cos(w_k t + phi_k + m pi/2)` (`m = 0` is [`Self::value`]).
    pub fn derivative_of_order(&self, m: usize, t: f64) -> f64 {
        self.lines
            .iter()
            .map(|l| {
                let w = 2.0 * PI * l.f_hz;
                l.amplitude * w.powi(m as i32) * (w * t + l.phase_rad + m as f64 * PI / 2.0).cos()
            })
            .sum()
    }

    /// Value and derivative on the grid `t_n = n T_ms / samples_per_period`, one period,
    /// exact (inverse FFT). Requires every line below `samples_per_period / 2`; use this
    /// to tabulate the signal for a fixed-step simulation.
    ///
    /// # Panics
    /// If a line is at or above half the grid's sample count (a programmer error:
    /// choose a finer grid).
    pub fn tabulate_period(&self, samples_per_period: usize) -> (Vec<f64>, Vec<f64>) {
        let plan = RealDft::new(samples_per_period);
        let mut values = vec![num_complex::Complex64::new(0.0, 0.0); plan.bins()];
        let mut slopes = values.clone();
        let half = samples_per_period as f64 / 2.0;
        for l in &self.lines {
            assert!(
                (l.harmonic as f64) < half,
                "tabulate_period: harmonic {} needs more than {samples_per_period} samples per period",
                l.harmonic
            );
            let c = num_complex::Complex64::from_polar(half * l.amplitude, l.phase_rad);
            let w = 2.0 * PI * l.f_hz;
            values[l.harmonic] += c;
            slopes[l.harmonic] += c * num_complex::Complex64::new(0.0, w);
        }
        (plan.inverse(&values), plan.inverse(&slopes))
    }

    /// Sample `n` values at rate `sample_rate_hz` from `t = 0` (repeating over periods).
    /// Uses the exact FFT tabulation when the record is a whole number of grid samples
    /// per period, a direct sum otherwise.
    pub fn sample(&self, sample_rate_hz: f64, n: usize) -> Vec<f64> {
        let per_period = self.period_s * sample_rate_hz;
        let whole = per_period.round();
        let max_harmonic = self.lines.iter().map(|l| l.harmonic).max().unwrap_or(0);
        if (per_period - whole).abs() < 1e-9 * per_period && (max_harmonic as f64) < whole / 2.0 {
            let (period, _) = self.tabulate_period(whole as usize);
            (0..n).map(|i| period[i % period.len()]).collect()
        } else {
            (0..n)
                .map(|i| self.value(i as f64 / sample_rate_hz))
                .collect()
        }
    }

    /// Crest factor `max |r| / RMS(r)` of one period sampled at `sample_rate_hz`.
    pub fn crest_factor(&self, sample_rate_hz: f64) -> f64 {
        let n = (self.period_s * sample_rate_hz).round() as usize;
        crest_factor(&self.sample(sample_rate_hz, n))
    }
}
