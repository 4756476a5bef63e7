//! The feedback path of a closed-loop record: the controller's frequency response and its
//! estimation from the recorded reference, input and output.
//!
//! In closed loop with `u = C (r - y_meas)`, sensor noise `n` on the measured output reaches
//! the regressors twice: directly in the output columns, as `S n`, and through the
//! controller in the input columns, as `-F C S n`, with the frozen sensitivity
//! `S = A / (A + B F C)` and `F` the input's intersample factor (ZOH or 1). The
//! errors-in-variables solver ([`crate::Method::Gtls`]) needs `C(j w)` on the band for
//! that; see `docs/method.md`, section "Noisy measurements".

use std::f64::consts::PI;

use num_complex::Complex64;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use ltvid_signals::RealDft;

use crate::error::{EstimatorError, Result, check_finite, check_sample_time};

mod pid_fit;

use pid_fit::PidGrams;

/// A controller's frequency response `C(j w)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", deny_unknown_fields)]
pub enum Controller {
    /// Continuous PID `C(s) = p + i / s + d s / (1 + s / (2 pi f_d))` (no filter when
    /// `derivative_filter_hz` is `None`). Also spelled `kind = "continuous"`, and the gains
    /// `kp`, `ki`, `kd`, as the simulator's controllers.
    #[serde(alias = "continuous")]
    ContinuousPid {
        /// Proportional gain.
        #[serde(alias = "kp")]
        p: f64,
        /// Integral gain, per second.
        #[serde(alias = "ki")]
        i: f64,
        /// Derivative gain, seconds.
        #[serde(alias = "kd")]
        d: f64,
        /// Corner of the first-order derivative filter, Hz.
        derivative_filter_hz: Option<f64>,
    },
    /// Digital PID at the record's sample time `Ts`, with `z = exp(j w Ts)`:
    ///
    /// ```text
    /// C(z) = z^-delay [ p + i Ts / (1 - z^-1) + d (1 - alpha) (1 - z^-1) / (Ts (1 - alpha z^-1)) ],
    /// alpha = exp(-2 pi f_d Ts),
    /// ```
    ///
    /// the backward-Euler integrator and the first-order filtered difference of
    /// `ltvid-sim`'s digital loops (`alpha = 0`, a plain difference, when
    /// `derivative_filter_hz` is infinite). `u[k]` is the value held over `[k Ts, (k+1) Ts)`.
    /// Also spelled `kind = "digital"`, and the gains `kp`, `ki`, `kd`.
    #[serde(alias = "digital")]
    DigitalPid {
        /// Proportional gain.
        #[serde(alias = "kp")]
        p: f64,
        /// Integral gain, per second.
        #[serde(alias = "ki")]
        i: f64,
        /// Derivative gain, seconds.
        #[serde(alias = "kd")]
        d: f64,
        /// Corner of the derivative filter, Hz.
        derivative_filter_hz: f64,
        /// Samples of computation delay.
        delay_samples: usize,
    },
}

impl Controller {
    /// Check that every parameter is finite (gains may be zero or negative).
    pub fn validate(&self) -> Result<()> {
        // The filter corner: finite for the continuous PID; the digital one may be infinite
        // (a plain difference, alpha = 0).
        let (gains, filter_ok, filter) = match *self {
            Self::ContinuousPid {
                p,
                i,
                d,
                derivative_filter_hz,
            } => (
                [p, i, d],
                derivative_filter_hz.is_none_or(|f| f.is_finite() && f > 0.0),
                derivative_filter_hz.unwrap_or(f64::NAN),
            ),
            Self::DigitalPid {
                p,
                i,
                d,
                derivative_filter_hz,
                ..
            } => ([p, i, d], derivative_filter_hz > 0.0, derivative_filter_hz),
        };
        if !filter_ok {
            return Err(EstimatorError::NotPositive {
                what: "controller.derivative_filter_hz",
                value: filter,
            });
        }
        for (what, value) in ["controller.p", "controller.i", "controller.d"]
            .into_iter()
            .zip(gains)
        {
            if !value.is_finite() {
                return Err(EstimatorError::NonFiniteParameter { what, value });
            }
        }
        Ok(())
    }

    /// `C(j w)` at angular frequency `w` (rad/s) for a record sampled at `ts` seconds.
    pub fn response(&self, w: f64, ts: f64) -> Complex64 {
        let one = Complex64::new(1.0, 0.0);
        match *self {
            Self::ContinuousPid {
                p,
                i,
                d,
                derivative_filter_hz,
            } => {
                let s = Complex64::new(0.0, w);
                let filter = derivative_filter_hz.map_or(one, |f| one + s / (2.0 * PI * f));
                p + i / s + d * s / filter
            }
            Self::DigitalPid {
                p,
                i,
                d,
                derivative_filter_hz,
                delay_samples,
            } => {
                let z_inv = Complex64::from_polar(1.0, -w * ts);
                let alpha = (-2.0 * PI * derivative_filter_hz * ts).exp();
                let pid = p
                    + i * ts / (one - z_inv)
                    + d * (1.0 - alpha) * (one - z_inv) / (ts * (one - alpha * z_inv));
                pid * z_inv.powu(delay_samples as u32)
            }
        }
    }
}

/// What [`estimate_digital_pid`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerEstimate {
    /// The fitted controller ([`Controller::DigitalPid`]).
    pub controller: Controller,
    /// `||U - C E|| / ||U||` over the bins used (after the boundary terms): small for a
    /// controller of this form, large when the loop is not a PID.
    pub relative_residual: f64,
}

/// Estimate a digital PID with a filtered derivative from the recorded reference `r`,
/// input `u` and measured output `y` (sampled at `ts`), by least squares in the frequency
/// domain: with `e = r - y`, `z = exp(j w_k Ts)` and the denominator
/// `D(z) = (1 - z^-1)(1 - alpha z^-1)`, the controller's difference equation gives, at
/// every DFT bin `k` of `(0, f_max_hz]`,
///
/// ```text
/// D U = z^-delay [p D E + i Ts (1 - alpha z^-1) E + d (1 - alpha)/Ts (1 - z^-1)^2 E] + sum_{r=0}^{2+delay} c_r z^-r,
/// ```
///
/// linear in `(p, i, d)` and in the boundary terms `c` (the DFT's wrap-around of the
/// difference equation at the record's ends). The corner of the derivative filter and the delay (0 to 2 samples) are
/// found by a grid search (48 corners per decade between 0.1 Hz and Nyquist) on the residual,
/// the corner then refined by a golden-section search.
/// Exact (to rounding) when the controller is such a PID and `u` is its output.
pub fn estimate_digital_pid(
    r: &[f64],
    u: &[f64],
    y: &[f64],
    ts: f64,
    f_max_hz: f64,
) -> Result<ControllerEstimate> {
    let spectra = LoopSpectra::new(r, u, y, ts, f_max_hz)?;
    let grams = PidGrams::new(&spectra);
    let (corner, delay) = spectra.corner_and_delay(&grams)?;
    let ([p, i, d], relative_residual) =
        grams
            .fit(&spectra, corner, delay)
            .ok_or(EstimatorError::Singular {
                condition: f64::INFINITY,
                hint: "the controller's least-squares problem is singular",
            })?;
    Ok(ControllerEstimate {
        controller: Controller::DigitalPid {
            p,
            i,
            d,
            derivative_filter_hz: corner,
            delay_samples: delay,
        },
        relative_residual,
    })
}

/// Corners of the derivative filter tried per decade.
const CORNERS_PER_DECADE: f64 = 48.0;

/// The DFTs of the error `e = r - y` and of the input on the bins `(0, f_max]`.
pub(crate) struct LoopSpectra {
    pub(crate) bins: Vec<usize>,
    pub(crate) error: Vec<Complex64>,
    pub(crate) input: Vec<Complex64>,
    pub(crate) n: usize,
    pub(crate) ts: f64,
    /// `||U||` over the bins.
    pub(crate) input_norm: f64,
    /// `z^-r` at each bin for `r = 0..=4` (the boundary terms' `2 + delay`, delay ≤ 2),
    /// shared by the grid's fits (computed as each fit did: the same to the bit).
    shifts: Vec<[Complex64; 5]>,
}

impl LoopSpectra {
    pub(crate) fn new(r: &[f64], u: &[f64], y: &[f64], ts: f64, f_max_hz: f64) -> Result<Self> {
        let n = u.len();
        if r.len() != n || y.len() != n {
            return Err(EstimatorError::LengthMismatch {
                u: n,
                y: if r.len() != n { r.len() } else { y.len() },
            });
        }
        for (signal, x) in [("r", r), ("u", u), ("y", y)] {
            check_finite(signal, x)?;
        }
        check_sample_time(ts)?;
        if n < 64 {
            return Err(EstimatorError::TooFewSamples {
                samples: n,
                needed: 64,
            });
        }
        let plan = RealDft::cached(n);
        let e: Vec<f64> = r.iter().zip(y).map(|(a, b)| a - b).collect();
        let (error, input) = (plan.forward(&e), plan.forward(u));
        let top = ((f_max_hz.min(0.5 / ts) * n as f64 * ts).floor() as usize).min(n / 2);
        let bins: Vec<usize> = (1..=top).collect();
        if bins.len() < 16 {
            return Err(EstimatorError::TooFewEquations {
                bins: bins.len(),
                equations: 2 * bins.len(),
                unknowns: 6,
            });
        }
        let input_norm: f64 = bins
            .iter()
            .map(|k| input[*k].norm_sqr())
            .sum::<f64>()
            .sqrt();
        if input_norm <= 0.0 || !input_norm.is_finite() {
            return Err(EstimatorError::Singular {
                condition: f64::INFINITY,
                hint: "the input is zero on the band: no controller to estimate",
            });
        }
        let shifts = bins
            .iter()
            .map(|k| {
                let z_inv = Complex64::from_polar(1.0, -2.0 * PI * *k as f64 / n as f64);
                std::array::from_fn(|r| z_inv.powu(r as u32))
            })
            .collect();
        Ok(Self {
            bins,
            error,
            input,
            n,
            ts,
            input_norm,
            shifts,
        })
    }

    /// The filter corner and the delay with the smallest residual: a grid of
    /// [`CORNERS_PER_DECADE`] from 0.1 Hz to Nyquist for delays 0-2, then the corner
    /// refined between its grid neighbours by golden section on its logarithm.
    fn corner_and_delay(&self, grams: &PidGrams) -> Result<(f64, usize)> {
        let nyquist = 0.5 / self.ts;
        let decades = (nyquist / 0.1).log10().max(0.1);
        let corners: Vec<f64> = (0..=(CORNERS_PER_DECADE * decades).ceil() as usize)
            .map(|i| 0.1 * 10f64.powf(i as f64 / CORNERS_PER_DECADE))
            .filter(|f| *f < nyquist)
            .collect();
        // The grid's fits are independent: in parallel, then compared in order (the same
        // choice as one after the other, to the bit).
        let grid: Vec<(usize, f64)> = (0..=2usize)
            .flat_map(|delay| corners.iter().map(move |c| (delay, *c)))
            .collect();
        let residuals: Vec<Option<f64>> = grid
            .par_iter()
            .map(|(delay, corner)| grams.fit(self, *corner, *delay).map(|f| f.1))
            .collect();
        let mut best: Option<(f64, f64, usize)> = None;
        for ((delay, corner), residual) in grid.iter().zip(residuals) {
            if let Some(residual) = residual
                && best.as_ref().is_none_or(|b| residual < b.0)
            {
                best = Some((residual, *corner, *delay));
            }
        }
        let (_, grid_corner, delay) = best.ok_or(EstimatorError::Singular {
            condition: f64::INFINITY,
            hint: "the controller's least-squares problem is singular at every filter corner",
        })?;
        let step = 1.0 / CORNERS_PER_DECADE;
        let (log_corner, _) = crate::solve::golden_min(
            |log_corner| {
                grams
                    .fit(self, 10f64.powf(log_corner), delay)
                    .map_or(f64::INFINITY, |f| f.1)
            },
            grid_corner.log10() - step,
            (grid_corner.log10() + step).min(nyquist.log10() - 1e-9),
            40,
        );
        Ok((10f64.powf(log_corner), delay))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validate_names_the_bad_parameter() {
        let digital = |p: f64, filter: f64| Controller::DigitalPid {
            p,
            i: 1.0,
            d: 1.0,
            derivative_filter_hz: filter,
            delay_samples: 0,
        };
        let continuous = |filter: Option<f64>| Controller::ContinuousPid {
            p: 1.0,
            i: 1.0,
            d: 1.0,
            derivative_filter_hz: filter,
        };
        let err = digital(f64::NAN, 10.0).validate().unwrap_err();
        assert!(matches!(
            err,
            EstimatorError::NonFiniteParameter {
                what: "controller.p",
                ..
            }
        ));
        for bad in [0.0, -1.0, f64::NAN] {
            let err = digital(1.0, bad).validate().unwrap_err();
            assert!(matches!(
                err,
                EstimatorError::NotPositive {
                    what: "controller.derivative_filter_hz",
                    ..
                }
            ));
        }
        for bad in [0.0, f64::INFINITY] {
            let err = continuous(Some(bad)).validate().unwrap_err();
            assert!(matches!(
                err,
                EstimatorError::NotPositive {
                    what: "controller.derivative_filter_hz",
                    ..
                }
            ));
        }
        // A plain difference (infinite corner) is a valid digital PID; no filter is valid.
        assert!(digital(1.0, f64::INFINITY).validate().is_ok());
        assert!(continuous(None).validate().is_ok());
        let err = Controller::ContinuousPid {
            p: 1.0,
            i: 1.0,
            d: f64::INFINITY,
            derivative_filter_hz: None,
        }
        .validate()
        .unwrap_err();
        assert!(matches!(
            err,
            EstimatorError::NonFiniteParameter {
                what: "controller.d",
                ..
            }
        ));
    }

    #[test]
    fn continuous_pid_response_is_the_closed_form() {
        let c = Controller::ContinuousPid {
            p: 3.0,
            i: 2.0,
            d: 0.5,
            derivative_filter_hz: None,
        };
        // At w = 2: 3 + 2/(2j) + 0.5 * 2j = 3 - j + j = 3.
        let v = c.response(2.0, 0.01);
        assert!((v - Complex64::new(3.0, 0.0)).norm() < 1e-12, "{v}");
    }

    #[test]
    fn digital_pid_tends_to_the_continuous_one_at_low_frequency() {
        let digital = Controller::DigitalPid {
            p: 300.0,
            i: 20.0,
            d: 10.0,
            derivative_filter_hz: 20.0,
            delay_samples: 0,
        };
        let continuous = Controller::ContinuousPid {
            p: 300.0,
            i: 20.0,
            d: 10.0,
            derivative_filter_hz: Some(20.0),
        };
        // At 0.1 Hz with Ts = 1 ms the discretisation error is O(w Ts) ~ 6e-4 relative.
        let w = 2.0 * PI * 0.1;
        let (a, b) = (digital.response(w, 1e-3), continuous.response(w, 1e-3));
        assert!((a - b).norm() / b.norm() < 2e-3, "{a} vs {b}");
    }
}
