//! Pieces shared by the digital loops (the joint, the digital pendulum, the digital LTV
//! loop): the controller's settings (`DigitalPid`), the PID law with a filtered derivative
//! and a computation delay, and the RK4 integration of the plant over one hold interval.

use std::collections::VecDeque;
use std::f64::consts::PI;

use nalgebra::Vector2;
use ode_solvers::{Rk4, System};

use serde::{Deserialize, Serialize};

use crate::error::{Result, SimError};

/// Digital PID (`[simulate.controller]` for the joint). Defaults: Kp = 95 V/rad,
/// Ki = 180 V/(rad s), Kd = 6.6 V s/rad, derivative filter 100 Hz, 1 kHz.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DigitalPid {
    /// Proportional gain, V/rad (also spelled `p`, as the pendulum's and `[data]
    /// controller`'s).
    #[serde(alias = "p")]
    pub kp: f64,
    /// Integral gain, V/(rad s) (also `i`).
    #[serde(alias = "i")]
    pub ki: f64,
    /// Derivative gain, V s/rad (also `d`).
    #[serde(alias = "d")]
    pub kd: f64,
    /// Corner of the first-order derivative filter, Hz.
    pub derivative_filter_hz: f64,
}

impl Default for DigitalPid {
    fn default() -> Self {
        Self {
            kp: 95.0,
            ki: 180.0,
            kd: 6.6,
            derivative_filter_hz: 100.0,
        }
    }
}

/// The state of a digital PID at the start of the record (or of the pre-roll).
pub(crate) struct PidStart {
    /// The integrator state `I[-1]`.
    pub integral: f64,
    /// The command held during the first `delay` samples.
    pub command: f64,
    /// `e[-1]`; `None` takes the first error, so the first derivative is zero.
    pub previous_error: Option<f64>,
}

/// The digital PID: `e[k]` in, the command held over `[k Ts, (k+1) Ts)` out,
///
/// ```text
/// I[k] = I[k-1] + Ts e[k],   D[k] = alpha D[k-1] + (1 - alpha) (e[k] - e[k-1]) / Ts,
/// c[k] = Kp e[k] + Ki I[k] + Kd D[k],   held u[k] = c[k - delay],
/// ```
///
/// with `alpha = exp(-2 pi f_d Ts)`. With a saturation `c_max` ([`PidLaw::saturating`]) the
/// command is clamped to `[-c_max, c_max]` and the integrator is frozen while the unclamped
/// command exceeds `c_max` in the direction of the error (conditional integration).
pub(crate) struct PidLaw {
    gains: [f64; 3],
    alpha: f64,
    ts: f64,
    integral: f64,
    derivative: f64,
    previous_error: Option<f64>,
    commands: VecDeque<f64>,
    saturation: Option<f64>,
}

impl PidLaw {
    /// Gains `[Kp, Ki, Kd]`, the derivative filter's corner, the sample time and the delay.
    pub(crate) fn new(
        gains: [f64; 3],
        derivative_filter_hz: f64,
        ts: f64,
        delay_samples: usize,
        start: PidStart,
    ) -> Self {
        Self {
            gains,
            alpha: (-2.0 * PI * derivative_filter_hz * ts).exp(),
            ts,
            integral: start.integral,
            derivative: 0.0,
            previous_error: start.previous_error,
            commands: VecDeque::from(vec![start.command; delay_samples]),
            saturation: None,
        }
    }

    /// The same law with its command clamped to `[-limit, limit]` and conditional
    /// integration (the joint's amplifier).
    pub(crate) fn saturating(mut self, limit: f64) -> Self {
        self.saturation = Some(limit);
        self
    }

    /// One sample: the error in, the command held over this sample's interval out.
    pub(crate) fn step(&mut self, error: f64) -> f64 {
        let [kp, ki, kd] = self.gains;
        let previous = self.previous_error.unwrap_or(error);
        self.derivative =
            self.alpha * self.derivative + (1.0 - self.alpha) * (error - previous) / self.ts;
        self.previous_error = Some(error);
        let candidate = self.integral + self.ts * error;
        let command = match self.saturation {
            None => {
                self.integral = candidate;
                kp * error + ki * self.integral + kd * self.derivative
            }
            Some(limit) => {
                let unclamped = kp * error + ki * candidate + kd * self.derivative;
                if !(unclamped.abs() > limit && unclamped.signum() == error.signum()) {
                    self.integral = candidate;
                }
                (kp * error + ki * self.integral + kd * self.derivative).clamp(-limit, limit)
            }
        };
        self.commands.push_back(command);
        self.commands.pop_front().expect("one command per sample")
    }
}

/// Integrate a held (time-invariant over the interval) plant over one sample interval
/// `[0, Ts]` with steps `h` from `state`; `t_s` is the interval's start, for the errors.
/// On the local interval the step count is exact (with absolute times, rounding in
/// `t + Ts - t` can add a step).
pub(crate) fn hold_interval<S: System<f64, Vector2<f64>>>(
    system: S,
    state: Vector2<f64>,
    ts: f64,
    h: f64,
    t_s: f64,
) -> Result<Vector2<f64>> {
    let mut stepper = Rk4::new(system, 0.0, state, ts, h);
    stepper
        .integrate()
        .map_err(|_| SimError::Diverged { t_s })?;
    let last = *stepper.y_out().last().expect("at least the initial state");
    if !(last.iter().all(|v| v.is_finite()) && last[0].abs() < 1e6) {
        return Err(SimError::Diverged { t_s: t_s + ts });
    }
    Ok(last)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The saturating law by hand: Kp = 1, Ki = 10, Kd = 0, Ts = 0.1, no delay, limit 2.
    #[test]
    fn the_saturating_law_clamps_and_freezes_its_integrator() {
        let mut law = PidLaw::new([1.0, 10.0, 0.0], 5.0, 0.1, 0, start_at_zero()).saturating(2.0);
        // e = 5: unclamped 5 + 10 * 0.5 = 10 > 2 in the error's direction: clamp, I stays 0.
        assert_eq!(law.step(5.0), 2.0);
        assert_eq!(law.integral, 0.0);
        // e = -1: unclamped -1 + 10 * (-0.1) = -2, not beyond the limit: I = -0.1.
        assert!((law.step(-1.0) - (-2.0)).abs() < 1e-12);
        assert!((law.integral + 0.1).abs() < 1e-12);
        // Without saturation the same errors integrate: I = 0.5 after the first.
        let mut free = PidLaw::new([1.0, 10.0, 0.0], 5.0, 0.1, 0, start_at_zero());
        assert!((free.step(5.0) - 10.0).abs() < 1e-12);
    }

    fn start_at_zero() -> PidStart {
        PidStart {
            integral: 0.0,
            command: 0.0,
            previous_error: None,
        }
    }
}
