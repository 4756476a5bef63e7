//! The multisine part of the reference tabulated on the integrator's half-step grid.
//!
//! RK4 evaluates the right-hand side at `t`, `t + h/2` and `t + h`; on the grid of
//! half-steps the table (an inverse FFT of the lines) is exact, and it costs one lookup per
//! stage instead of a sum over all lines.

use ltvid_signals::Multisine;

use crate::error::{Result, SimError};

/// One period of `r~` and `r~'` on a grid of spacing `spacing_s`.
pub struct ReferenceTable {
    values: Vec<f64>,
    slopes: Vec<f64>,
    spacing_s: f64,
}

/// The whole number of grid steps `spacing_s` in one period `period_s` (at least 2), or
/// `PeriodOffGrid`.
pub fn grid_steps(period_s: f64, spacing_s: f64) -> Result<f64> {
    let per_period = period_s / spacing_s;
    let whole = per_period.round();
    if (per_period - whole).abs() > 1e-6 || whole < 2.0 {
        return Err(SimError::PeriodOffGrid {
            period_s,
            grid_step_s: spacing_s,
        });
    }
    Ok(whole)
}

/// `SampleRateTooLow` unless every line of `multisine` lies below the Nyquist frequency of
/// the grid `spacing_s`.
pub fn check_nyquist(multisine: &Multisine, spacing_s: f64) -> Result<()> {
    let top_hz = multisine.lines().iter().map(|l| l.f_hz).fold(0.0, f64::max);
    if top_hz >= 0.5 / spacing_s {
        return Err(SimError::SampleRateTooLow {
            rate_hz: 1.0 / spacing_s,
            f_max_hz: top_hz,
        });
    }
    Ok(())
}

impl ReferenceTable {
    /// Tabulate `multisine` on the grid `j spacing_s`; the period must be a whole number of
    /// grid steps.
    pub fn new(multisine: &Multisine, spacing_s: f64) -> Result<Self> {
        let whole = grid_steps(multisine.period_s(), spacing_s)?;
        check_nyquist(multisine, spacing_s)?;
        let (values, slopes) = multisine.tabulate_period(whole as usize);
        Ok(Self {
            values,
            slopes,
            spacing_s,
        })
    }

    /// `(r~(t), r~'(t))` at the grid point nearest to `t` (any `t`, the signal repeats).
    pub fn at(&self, t: f64) -> (f64, f64) {
        let j = (t / self.spacing_s).round() as i64;
        let idx = j.rem_euclid(self.values.len() as i64) as usize;
        (self.values[idx], self.slopes[idx])
    }
}
