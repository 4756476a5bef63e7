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
    /// A smooth random path: `r_L(t) = mean_rad + amplitude_rad sum_k w_k sin(2 pi t / P_k
    /// + phi_k) / sqrt(sum_k w_k^2 / 2)` over [`SMOOTH_RANDOM_COMPONENTS`] components, the
    /// periods `P_k` log-uniform in `[shortest_period_s, 4 shortest_period_s]`, the phases
    /// uniform, the weights `w_k` uniform in `[0.5, 1]`, all drawn from `seed`: RMS about
    /// `amplitude_rad`, no period of the record.
    SmoothRandom {
        /// Mean value.
        mean_rad: f64,
        /// The RMS of the path about its mean (about: the components are not orthogonal
        /// over a finite record).
        amplitude_rad: f64,
        /// The shortest component period.
        shortest_period_s: f64,
        /// The seed of the components.
        seed: u64,
    },
}

/// `sum_k w_k term(omega_k, phi_k)` over a smooth random path's components.
fn summed((shortest_period_s, seed): (f64, u64), term: impl Fn(f64, f64) -> f64) -> f64 {
    components(shortest_period_s, seed)
        .iter()
        .map(|(w, phase, weight)| weight * term(*w, *phase))
        .sum()
}

/// The number of sines of a [`Setpoint::SmoothRandom`] path.
pub const SMOOTH_RANDOM_COMPONENTS: usize = 6;

/// A smooth random path's components `(angular frequency, phase, weight)`, the weights
/// scaled to give the path an RMS of 1 (drawn afresh from `seed` each time: a few
/// nanoseconds against the simulator's step).
fn components(shortest_period_s: f64, seed: u64) -> [(f64, f64, f64); SMOOTH_RANDOM_COMPONENTS] {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut out = [(0.0, 0.0, 0.0); SMOOTH_RANDOM_COMPONENTS];
    for c in &mut out {
        let period = shortest_period_s * 4f64.powf(rng.random_range(0.0..1.0));
        let phase = rng.random_range(0.0..std::f64::consts::TAU);
        *c = (
            std::f64::consts::TAU / period,
            phase,
            rng.random_range(0.5..1.0),
        );
    }
    let norm = (out.iter().map(|c| c.2 * c.2).sum::<f64>() / 2.0).sqrt();
    out.iter_mut().for_each(|c| c.2 /= norm);
    out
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
        let periodic = |mean, amplitude, (what, period)| {
            finite("setpoint.mean_rad", mean)?;
            finite("setpoint.amplitude_rad", amplitude)?;
            check_positive(what, period)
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
            } => periodic(mean_rad, amplitude_rad, ("setpoint.period_s", period_s)),
            Setpoint::Constant { value_rad } => finite("setpoint.value_rad", value_rad),
            Setpoint::SmoothRandom {
                mean_rad,
                amplitude_rad,
                shortest_period_s,
                ..
            } => periodic(
                mean_rad,
                amplitude_rad,
                ("setpoint.shortest_period_s", shortest_period_s),
            ),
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
            Setpoint::SmoothRandom {
                mean_rad,
                amplitude_rad,
                shortest_period_s,
                seed,
            } => {
                let sum = summed((shortest_period_s, seed), |w, phase| (w * t + phase).sin());
                mean_rad + amplitude_rad * sum
            }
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
            Setpoint::SmoothRandom {
                amplitude_rad,
                shortest_period_s,
                seed,
                ..
            } => {
                amplitude_rad
                    * summed((shortest_period_s, seed), |w, phase| {
                        w * (w * t + phase).cos()
                    })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth random path: its derivative is the derivative (central differences), its
    /// RMS about its mean near `amplitude_rad` over many periods, the same for one seed
    /// and another for another.
    #[test]
    fn a_smooth_random_path_is_smooth_scaled_and_seeded() {
        let path = |seed| Setpoint::SmoothRandom {
            mean_rad: 0.3,
            amplitude_rad: 0.5,
            shortest_period_s: 100.0,
            seed,
        };
        let p = path(7);
        p.validate().unwrap();
        let h = 1e-3;
        for t in [0.0, 37.0, 512.5] {
            let numeric = (p.value(t + h) - p.value(t - h)) / (2.0 * h);
            assert!((numeric - p.derivative(t)).abs() < 1e-8, "{numeric}");
        }
        let n = 200_000;
        let values: Vec<f64> = (0..n).map(|k| p.value(k as f64 * 0.5)).collect();
        let mean = values.iter().sum::<f64>() / n as f64;
        let rms = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
        assert!(
            (mean - 0.3).abs() < 0.05 && (rms - 0.5).abs() < 0.05,
            "{mean} {rms}"
        );
        assert_eq!(p.value(123.0), path(7).value(123.0));
        assert_ne!(p.value(123.0), path(8).value(123.0));
    }
}
