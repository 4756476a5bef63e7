//! The slow part of the reference, `r_L(t)`, in rad.

use serde::{Deserialize, Serialize};

use crate::error::{Result, SimError, check_positive};

/// The slow setpoint `r_L(t)` (the `[simulate.setpoint]` section).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Setpoint {
    /// `r_L(t) = start_rad + rate_rad_per_s t` (extended backwards for the pre-roll).
    Ramp {
        /// Value at `t = 0`.
        start_rad: f64,
        /// Slope.
        rate_rad_per_s: f64,
    },
    /// `r_L(t) = mean_rad + amplitude_rad sin(2 pi t / period_s)`.
    Sine {
        /// Mean value.
        mean_rad: f64,
        /// Amplitude.
        amplitude_rad: f64,
        /// Period.
        period_s: f64,
    },
    /// `r_L(t) = value_rad`.
    Constant {
        /// The value.
        value_rad: f64,
    },
}

impl Setpoint {
    /// Check that every parameter is finite (and the sine's period positive).
    pub fn validate(&self) -> Result<()> {
        let finite = |what, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(SimError::Invalid {
                    what,
                    value: v,
                    reason: "must be finite",
                })
            }
        };
        match *self {
            Setpoint::Ramp {
                start_rad,
                rate_rad_per_s,
            } => {
                finite("setpoint.start_rad", start_rad)?;
                finite("setpoint.rate_rad_per_s", rate_rad_per_s)
            }
            Setpoint::Sine {
                mean_rad,
                amplitude_rad,
                period_s,
            } => {
                finite("setpoint.mean_rad", mean_rad)?;
                finite("setpoint.amplitude_rad", amplitude_rad)?;
                check_positive("setpoint.period_s", period_s)
            }
            Setpoint::Constant { value_rad } => finite("setpoint.value_rad", value_rad),
        }
    }

    /// `r_L(t)`.
    pub fn value(&self, t: f64) -> f64 {
        match *self {
            Setpoint::Ramp {
                start_rad,
                rate_rad_per_s,
            } => start_rad + rate_rad_per_s * t,
            Setpoint::Sine {
                mean_rad,
                amplitude_rad,
                period_s,
            } => mean_rad + amplitude_rad * (2.0 * std::f64::consts::PI * t / period_s).sin(),
            Setpoint::Constant { value_rad } => value_rad,
        }
    }

    /// `r_L'(t)`.
    pub fn derivative(&self, t: f64) -> f64 {
        match *self {
            Setpoint::Ramp { rate_rad_per_s, .. } => rate_rad_per_s,
            Setpoint::Sine {
                amplitude_rad,
                period_s,
                ..
            } => {
                let w = 2.0 * std::f64::consts::PI / period_s;
                amplitude_rad * w * (w * t).cos()
            }
            Setpoint::Constant { .. } => 0.0,
        }
    }
}
