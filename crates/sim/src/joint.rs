//! A simulated stand-in for the paper's Example 2: one joint of an RRR robot under a
//! digital PID. The robot's data is not public; **every parameter here is an assumption**
//! of this project, chosen to resemble the paper's description (voltage in, angle out,
//! unstable pointing up, angle-dependent friction), and all are configurable.
//!
//! Plant (theta = 0 arm down):
//!
//! ```text
//! J theta'' = k_m sat(u) - G sin(theta) - F_v(theta) theta' - F_c tanh(theta' / v_s),
//! F_v(theta) = F_v0 (1 + c cos(theta)).
//! ```
//!
//! Controller at `1/Ts` (default 1 kHz): encoder reading `y[n]` (quantised, plus optional
//! noise) at `n Ts`, error `e = r - y`, PID with a first-order filtered derivative
//! (`d[n] = alpha d[n-1] + (1 - alpha)(e[n] - e[n-1]) / Ts`, `alpha = exp(-2 pi f_d Ts)`)
//! and conditional-integration anti-windup; one sample of computation delay: the voltage
//! computed at `n Ts` is held (zero-order hold) over `[(n+1) Ts, (n+2) Ts)`. The recorded
//! `u[n]` is the (saturated) voltage held over `[n Ts, (n+1) Ts)`.
//!
//! **Truth** (`b0 = 1`, dividing the linearised plant by `k_m`):
//! `a2 = J / k_m`, `a1 = (F_v(theta_L) + F_c / v_s sech^2(theta_L' / v_s)) / k_m`,
//! `a0 = (G cos(theta_L) + F_v'(theta_L) theta_L') / k_m`, along the slow trajectory (the
//! same loop driven by `r_L` alone, without quantisation or noise).

use std::f64::consts::PI;

use nalgebra::Vector2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use ltvid_signals::{LineSelection, MultisineSpec, PhaseMethod};

use crate::Noise;
use crate::digital::{DigitalPid, PidLaw, PidStart, hold_interval};
use crate::error::{Result, SimError, check_non_negative, check_positive};
use crate::joint_plant::{HeldPlant, JointPlant};
use crate::record::{Diagnostics, Record, Truth};
use crate::setpoint::Setpoint;

fn default_duration() -> f64 {
    200.0
}
fn default_rate() -> f64 {
    1000.0
}
fn default_seed() -> u64 {
    1
}
fn default_substeps() -> usize {
    4
}
fn default_setpoint() -> Setpoint {
    Setpoint::Ramp {
        start_rad: 0.0,
        rate_rad_per_s: 2.0 * PI / 200.0,
    }
}

/// The joint's multisine: all lines of [0.05, 10] Hz at period 20 s, RMS 0.005 rad,
/// optimised phases (crest factor measured at 100 Hz, enough for a 10 Hz band).
pub fn joint_multisine() -> MultisineSpec {
    MultisineSpec {
        period_s: 20.0,
        band_hz: [0.05, 10.0],
        selection: LineSelection::All,
        lines: None,
        phases: PhaseMethod::Optimised,
        rms: 0.005,
        amplitudes: None,
        seed: 1,
        sample_rate_hz: 100.0,
    }
}

/// The joint experiment (`[simulate]` with `system = "rrr_joint"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointExperiment {
    /// Recorded duration, s (default 200: the ramp over one turn).
    #[serde(default = "default_duration")]
    pub duration_s: f64,
    /// Controller and recording rate, Hz (default 1000).
    #[serde(default = "default_rate")]
    pub sample_rate_hz: f64,
    /// Seed of the measurement noise (default 1).
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// RK4 steps per control period (default 4).
    #[serde(default = "default_substeps")]
    pub steps_per_sample: usize,
    /// Pre-roll before `t = 0`, s (default one multisine period).
    #[serde(default)]
    pub preroll_s: Option<f64>,
    /// Plant parameters (assumptions).
    #[serde(default)]
    pub plant: JointPlant,
    /// PID gains.
    #[serde(default)]
    pub controller: DigitalPid,
    /// Slow target angle (default: ramp 0 to 2 pi in 200 s).
    #[serde(default = "default_setpoint")]
    pub setpoint: Setpoint,
    /// Multisine of the target angle (default [`joint_multisine`]).
    #[serde(default = "joint_multisine")]
    pub multisine: MultisineSpec,
    /// Noise: `output_std` on the encoder reading (seen by the controller too),
    /// `input_std` on the recorded voltage only.
    #[serde(default)]
    pub noise: Noise,
}

impl Default for JointExperiment {
    fn default() -> Self {
        Self {
            duration_s: default_duration(),
            sample_rate_hz: default_rate(),
            seed: default_seed(),
            steps_per_sample: default_substeps(),
            preroll_s: None,
            plant: JointPlant::default(),
            controller: DigitalPid::default(),
            setpoint: default_setpoint(),
            multisine: joint_multisine(),
            noise: Noise::default(),
        }
    }
}

/// The recorded samples of one loop run.
struct JointRun {
    theta: Vec<f64>,
    omega: Vec<f64>,
    u: Vec<f64>,
    y: Vec<f64>,
    r: Vec<f64>,
    saturated: usize,
    steps: usize,
}

impl JointRun {
    fn with_capacity(n: usize) -> Self {
        Self {
            theta: Vec::with_capacity(n),
            omega: Vec::with_capacity(n),
            u: Vec::with_capacity(n),
            y: Vec::with_capacity(n),
            r: Vec::with_capacity(n),
            saturated: 0,
            steps: 0,
        }
    }

    /// One sample: the state, the held voltage, the encoder reading and the reference;
    /// a voltage at `saturation_v` counts as saturated.
    fn record(&mut self, state: &Vector2<f64>, held: f64, reading: f64, r: f64, saturation_v: f64) {
        self.theta.push(state[0]);
        self.omega.push(state[1]);
        self.u.push(held);
        self.y.push(reading);
        self.r.push(r);
        if held.abs() >= saturation_v {
            self.saturated += 1;
        }
    }
}

impl JointExperiment {
    /// Check every parameter; called by [`JointExperiment::simulate`].
    pub fn validate(&self) -> Result<()> {
        check_positive("simulate.duration_s", self.duration_s)?;
        check_positive("simulate.sample_rate_hz", self.sample_rate_hz)?;
        if self.steps_per_sample == 0 {
            return Err(SimError::ZeroSteps);
        }
        if let Some(p) = self.preroll_s {
            check_non_negative("simulate.preroll_s", p)?;
        }
        let p = &self.plant;
        check_positive("simulate.plant.inertia_kg_m2", p.inertia_kg_m2)?;
        check_positive(
            "simulate.plant.torque_constant_nm_per_v",
            p.torque_constant_nm_per_v,
        )?;
        check_positive("simulate.plant.saturation_v", p.saturation_v)?;
        check_non_negative("simulate.plant.gravity_torque_nm", p.gravity_torque_nm)?;
        check_non_negative(
            "simulate.plant.viscous_friction_nm_s_per_rad",
            p.viscous_friction_nm_s_per_rad,
        )?;
        if p.viscous_friction_cos_ratio.is_nan() || p.viscous_friction_cos_ratio.abs() >= 1.0 {
            return Err(SimError::Invalid {
                what: "simulate.plant.viscous_friction_cos_ratio",
                value: p.viscous_friction_cos_ratio,
                reason: "must lie in (-1, 1) so the friction stays positive",
            });
        }
        check_non_negative("simulate.plant.coulomb_friction_nm", p.coulomb_friction_nm)?;
        check_positive(
            "simulate.plant.coulomb_velocity_rad_per_s",
            p.coulomb_velocity_rad_per_s,
        )?;
        let c = &self.controller;
        check_non_negative("simulate.controller.kp", c.kp)?;
        check_non_negative("simulate.controller.ki", c.ki)?;
        check_non_negative("simulate.controller.kd", c.kd)?;
        check_positive(
            "simulate.controller.derivative_filter_hz",
            c.derivative_filter_hz,
        )?;
        self.setpoint.validate()?;
        self.noise.validate()?;
        crate::error::check_sampling(
            self.duration_s,
            self.preroll_s,
            self.sample_rate_hz,
            self.steps_per_sample,
            &self.multisine,
        )?;
        crate::reference::grid_steps(self.multisine.period_s, 1.0 / self.sample_rate_hz)?;
        Ok(())
    }

    /// Simulate the experiment and its slow trajectory; return the record with its truth.
    pub fn simulate(&self) -> Result<Record> {
        self.validate()?;
        let multisine = self.multisine.design()?;
        let ts = 1.0 / self.sample_rate_hz;
        let n = (self.duration_s * self.sample_rate_hz).round() as usize;
        let preroll = self.preroll_s.unwrap_or(multisine.period_s());
        let pre = (preroll / ts).round() as usize;
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        // The measured loop and the slow one (the truth's trajectory) are independent: one
        // on each core, the same numbers as one after the other.
        let (full, slow) = rayon::join(
            || {
                self.run(
                    Some(&multisine),
                    n,
                    pre,
                    self.plant.encoder_counts_per_rev,
                    Some(&mut rng),
                )
            },
            || self.run(None, n, pre, 0, None),
        );
        let (full, slow) = (full?, slow?);
        let km = self.plant.torque_constant_nm_per_v;
        let coefficients = |theta: &[f64], omega: &[f64]| {
            let (damping, stiffness): (Vec<f64>, Vec<f64>) = theta
                .iter()
                .zip(omega)
                .map(|(th, om)| {
                    let (d, s) = self.plant.linearised(*th, *om);
                    (d / km, s / km)
                })
                .unzip();
            [
                stiffness,
                damping,
                vec![self.plant.inertia_kg_m2 / km; theta.len()],
            ]
        };
        let truth = Truth::from_coefficients(
            slow.theta.clone(),
            slow.u.clone(),
            coefficients(&slow.theta, &slow.omega),
            coefficients(&full.theta, &full.omega),
        );
        let max_dev = full
            .omega
            .iter()
            .zip(&slow.omega)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        // The output noise was on the encoder reading inside the loop; the input noise is
        // added to the recorded voltage only.
        let mut u = full.u;
        let input_only = Noise {
            output_std: 0.0,
            ..self.noise
        };
        input_only.apply(&mut rng, &mut u, &mut [])?;
        Ok(Record {
            ts,
            t: (0..n).map(|i| i as f64 * ts).collect(),
            r: full.r,
            u,
            y: full.y,
            truth,
            diagnostics: Diagnostics {
                saturated_fraction: full.saturated as f64 / n as f64,
                max_velocity_deviation_rad_per_s: max_dev,
                coulomb_velocity_rad_per_s: self.plant.coulomb_velocity_rad_per_s,
                steps: full.steps + slow.steps,
            },
            multisine,
        })
    }

    fn run(
        &self,
        multisine: Option<&ltvid_signals::Multisine>,
        n: usize,
        pre: usize,
        counts: u32,
        mut rng: Option<&mut ChaCha8Rng>,
    ) -> Result<JointRun> {
        let ts = 1.0 / self.sample_rate_hz;
        let h = ts / self.steps_per_sample as f64;
        let plant = self.plant;
        // r~ on the sample grid, one period (exact inverse FFT), indexed modulo the period.
        let table: Option<Vec<f64>> = multisine.map(|ms| {
            let per = (ms.period_s() * self.sample_rate_hz).round() as usize;
            ms.tabulate_period(per).0
        });
        let reference = |k: i64| {
            let t = k as f64 * ts;
            let ms = table
                .as_ref()
                .map_or(0.0, |tab| tab[k.rem_euclid(tab.len() as i64) as usize]);
            self.setpoint.value(t) + ms
        };
        let quantum = if counts > 0 {
            2.0 * PI / counts as f64
        } else {
            0.0
        };
        let noise = match (&rng, self.noise.output_std > 0.0) {
            (Some(_), true) => {
                Some(Normal::new(0.0, self.noise.output_std).expect("validated std"))
            }
            _ => None,
        };
        // Static equilibrium at the first reference angle.
        let k0 = -(pre as i64);
        let theta0 = reference(k0);
        let mut state = Vector2::new(theta0, 0.0);
        let mut law = self.law_at_rest(theta0, ts);
        let mut run = JointRun::with_capacity(n);
        for k in k0..n as i64 {
            // Measure at k Ts.
            let mut reading = quantised(state[0], quantum);
            if let (Some(normal), Some(rng)) = (noise.as_ref(), rng.as_deref_mut()) {
                reading += normal.sample(rng);
            }
            let r = reference(k);
            let held = law.step(r - reading);
            if k >= 0 {
                run.record(&state, held, reading, r, plant.saturation_v);
            }
            // Integrate the plant over [k Ts, (k+1) Ts) with the held voltage.
            let system = HeldPlant {
                plant,
                voltage: held,
            };
            // The held plant is time-invariant: integrate on the local interval [0, Ts], so
            // the step count is exactly `steps_per_sample`.
            state = hold_interval(system, state, ts, h, k as f64 * ts)?;
            run.steps += self.steps_per_sample;
        }
        Ok(run)
    }

    /// The PID law at rest at `theta0`: its integral holding the voltage that balances
    /// gravity there (saturated), one sample of computation delay.
    fn law_at_rest(&self, theta0: f64, ts: f64) -> PidLaw {
        let (plant, pid) = (self.plant, self.controller);
        let v0 = (plant.gravity_torque_nm * theta0.sin() / plant.torque_constant_nm_per_v)
            .clamp(-plant.saturation_v, plant.saturation_v);
        // One sample of computation delay: each command is held over the next interval.
        PidLaw::new(
            [pid.kp, pid.ki, pid.kd],
            pid.derivative_filter_hz,
            ts,
            1,
            PidStart {
                integral: if pid.ki > 0.0 { v0 / pid.ki } else { 0.0 },
                command: v0,
                previous_error: None,
            },
        )
        .saturating(plant.saturation_v)
    }
}

/// The encoder's reading of `theta`: rounded to the count `quantum` (none when 0).
fn quantised(theta: f64, quantum: f64) -> f64 {
    if quantum > 0.0 {
        (theta / quantum).round() * quantum
    } else {
        theta
    }
}
