//! Simulated records and their ground truth.

use ltvid_signals::{Multisine, quadratic_roots};
use num_complex::Complex64;

/// The true linearisation of a simulated experiment.
///
/// The model is `a2 y~'' + a1 y~' + a0 y~ = u~ + f~` (`b0 = 1`). `coefficients` are along
/// the slow trajectory (what accuracy is scored against); `coefficients_raw` on the raw
/// recorded signal (the paper's plotting convention, jittering with the small signal).
#[derive(Debug, Clone, PartialEq)]
pub struct Truth {
    /// The slow trajectory `y_L(t)`: the same loop driven by the slow reference alone.
    pub y_slow: Vec<f64>,
    /// The input along the slow trajectory.
    pub u_slow: Vec<f64>,
    /// `[a0, a1, a2]` along the slow trajectory, one value per sample.
    pub coefficients: [Vec<f64>; 3],
    /// `[a0, a1, a2]` on the raw signal.
    pub coefficients_raw: [Vec<f64>; 3],
    /// Frozen poles along the slow trajectory (roots of `a2 s^2 + a1 s + a0`).
    pub poles: Vec<[Complex64; 2]>,
    /// Frozen poles on the raw signal.
    pub poles_raw: Vec<[Complex64; 2]>,
}

impl Truth {
    pub(crate) fn from_coefficients(
        y_slow: Vec<f64>,
        u_slow: Vec<f64>,
        coefficients: [Vec<f64>; 3],
        coefficients_raw: [Vec<f64>; 3],
    ) -> Self {
        let roots = |c: &[Vec<f64>; 3]| {
            (0..c[0].len())
                .map(|i| quadratic_roots(c[2][i], c[1][i], c[0][i]))
                .collect()
        };
        let poles = roots(&coefficients);
        let poles_raw = roots(&coefficients_raw);
        Self {
            y_slow,
            u_slow,
            coefficients,
            coefficients_raw,
            poles,
            poles_raw,
        }
    }
}

/// Facts about a simulation worth reporting.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Diagnostics {
    /// Fraction of the recorded samples at which the actuator saturated (joint only).
    pub saturated_fraction: f64,
    /// Largest `|y' - y_L'|` over the record, rad/s: how far the velocity fluctuations go.
    pub max_velocity_deviation_rad_per_s: f64,
    /// The smooth-Coulomb velocity scale `v_s` (joint only; 0 for the pendulum), for
    /// comparison with the line above: its local slope is a fair truth only within it.
    pub coulomb_velocity_rad_per_s: f64,
    /// Integration steps taken (pre-roll included), for both runs.
    pub steps: usize,
}

/// A simulated record sampled at `ts`: `t`, reference `r`, input `u`, output `y`, truth.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    /// Sample time in seconds.
    pub ts: f64,
    /// Sample times `n ts`, from 0.
    pub t: Vec<f64>,
    /// The reference `r = r_L + r~` at the sample times.
    pub r: Vec<f64>,
    /// The input: force (pendulum, sampled) or held voltage (joint, `u[n]` held over
    /// `[n ts, (n+1) ts)`).
    pub u: Vec<f64>,
    /// The output angle (joint: the encoder reading).
    pub y: Vec<f64>,
    /// The true linearisation.
    pub truth: Truth,
    /// Facts about the run.
    pub diagnostics: Diagnostics,
    /// The multisine of the reference.
    pub multisine: Multisine,
}
