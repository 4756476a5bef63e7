//! The paper's Example 1: a pendulum under a continuous PID.
//!
//! Plant `m l theta'' + xi l theta' + m g sin(theta) = u` (theta = 0 down), loop
//! `e = r - theta`, `u = P e + I int(e) + D e'`, with `e' = r' - theta'` from the
//! reference's analytic derivative and the state. State `(theta, theta', int e)`,
//! integrated with the fixed-step RK4 of `ode_solvers`.
//!
//! **Steady start.** The record starts at `t = 0` after a pre-roll along the reference
//! extended backwards in time, from the static equilibrium at the pre-roll's first angle
//! (`theta' = 0`, `I int(e) = m g sin(theta)`): the loop's slow integrator mode and the
//! multisine's start transient die in the pre-roll.
//!
//! **Truth** (`b0 = 1`): `a2 = m l`, `a1 = xi l`, `a0(t) = m g cos(theta_L(t))` along the
//! slow trajectory `theta_L`, the same loop driven by `r_L` alone.

use std::f64::consts::PI;

use nalgebra::Vector3;
use ode_solvers::{Rk4, System};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use ltvid_signals::{LineSelection, MultisineSpec, PhaseMethod};

use crate::Noise;
use crate::error::{Result, SimError, check_non_negative, check_positive};
use crate::record::{Diagnostics, Record, Truth};
use crate::reference::ReferenceTable;
use crate::setpoint::Setpoint;

mod digital;

/// Pendulum parameters (`[simulate.plant]`); defaults are the paper's Table 1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PendulumPlant {
    /// Mass `m`, kg.
    pub mass_kg: f64,
    /// Viscous friction `xi`, N s/m.
    pub damping_n_s_per_m: f64,
    /// Length `l`, m.
    pub length_m: f64,
    /// Gravity `g`, m/s^2.
    pub gravity_m_per_s2: f64,
}

impl PendulumPlant {
    /// `theta''` from the plant equation `m l theta'' + xi l theta' + m g sin(theta) = u`.
    pub fn acceleration(&self, theta: f64, velocity: f64, force: f64) -> f64 {
        let Self {
            mass_kg: m,
            damping_n_s_per_m: xi,
            length_m: l,
            gravity_m_per_s2: g,
        } = *self;
        (force - xi * l * velocity - m * g * theta.sin()) / (m * l)
    }
}

impl Default for PendulumPlant {
    fn default() -> Self {
        Self {
            mass_kg: 10.0,
            damping_n_s_per_m: 1.0,
            length_m: 1.0,
            gravity_m_per_s2: 9.81,
        }
    }
}

/// How the pendulum's PID is implemented.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PidKind {
    /// The paper's continuous PID on the exact state (`e' = r' - theta'`); output noise is
    /// added to the recorded angle after the loop.
    #[default]
    #[serde(alias = "continuous_pid")]
    Continuous,
    /// A digital PID at the sample rate on the measured angle (sensor noise
    /// `noise.output_std` included, so it is fed back), with a filtered derivative, a
    /// computation delay and a zero-order-held force: the law of
    /// [`crate::ltv::DigitalLoop`].
    #[serde(alias = "digital_pid")]
    Digital,
}

/// The pendulum's PID (`[simulate.controller]`); defaults are the paper's gains.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PendulumPid {
    /// Proportional gain `P`, N/rad (also spelled `kp`, as the joint's).
    #[serde(alias = "kp")]
    pub p: f64,
    /// Integral gain `I`, N/(s rad) (also `ki`).
    #[serde(alias = "ki")]
    pub i: f64,
    /// Derivative gain `D`, N s/rad (also `kd`).
    #[serde(alias = "kd")]
    pub d: f64,
    /// `continuous` (default, the paper's) or `digital`.
    pub kind: PidKind,
    /// Digital only: corner of the first-order derivative filter, Hz (default 20).
    pub derivative_filter_hz: f64,
    /// Digital only: samples of computation delay (default 1).
    pub delay_samples: usize,
}

impl Default for PendulumPid {
    fn default() -> Self {
        Self {
            p: 300.0,
            i: 20.0,
            d: 10.0,
            kind: PidKind::Continuous,
            derivative_filter_hz: 20.0,
            delay_samples: 1,
        }
    }
}

fn default_duration() -> f64 {
    400.0
}
fn default_rate() -> f64 {
    100.0
}
fn default_seed() -> u64 {
    1
}
fn default_steps() -> usize {
    4
}
fn default_setpoint() -> Setpoint {
    Setpoint::Ramp {
        start_rad: -3.0 * PI / 4.0,
        rate_rad_per_s: 2.0 * PI / 400.0,
    }
}

/// The paper's pendulum multisine: 150 random lines in [0.01, 4] Hz, period 100 s,
/// RMS pi/50 rad, optimised phases.
pub fn paper_pendulum_multisine() -> MultisineSpec {
    MultisineSpec {
        period_s: 100.0,
        band_hz: [0.01, 4.0],
        selection: LineSelection::Random,
        lines: Some(150),
        phases: PhaseMethod::Optimised,
        rms: PI / 50.0,
        amplitudes: None,
        seed: 1,
        sample_rate_hz: 100.0,
    }
}

/// The pendulum experiment (`[simulate]` with `system = "pendulum"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PendulumExperiment {
    /// Recorded duration, s (default 400).
    #[serde(default = "default_duration")]
    pub duration_s: f64,
    /// Recorded sample rate, Hz (default 100).
    #[serde(default = "default_rate")]
    pub sample_rate_hz: f64,
    /// Seed of the measurement noise (default 1).
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// RK4 steps per recorded sample (default 4).
    #[serde(default = "default_steps")]
    pub steps_per_sample: usize,
    /// Pre-roll before `t = 0`, s (default: one multisine period).
    #[serde(default)]
    pub preroll_s: Option<f64>,
    /// Plant parameters.
    #[serde(default)]
    pub plant: PendulumPlant,
    /// PID gains.
    #[serde(default)]
    pub controller: PendulumPid,
    /// The slow reference (default: the paper's ramp `2 pi t / 400 - 3 pi / 4`).
    #[serde(default = "default_setpoint")]
    pub setpoint: Setpoint,
    /// The multisine added to the reference (default: the paper's).
    #[serde(default = "paper_pendulum_multisine")]
    pub multisine: MultisineSpec,
    /// Measurement noise added to the recorded signals (default none).
    #[serde(default)]
    pub noise: Noise,
}

impl Default for PendulumExperiment {
    fn default() -> Self {
        Self {
            duration_s: default_duration(),
            sample_rate_hz: default_rate(),
            seed: default_seed(),
            steps_per_sample: default_steps(),
            preroll_s: None,
            plant: PendulumPlant::default(),
            controller: PendulumPid::default(),
            setpoint: default_setpoint(),
            multisine: paper_pendulum_multisine(),
            noise: Noise::default(),
        }
    }
}

#[derive(Clone, Copy)]
struct PendulumLoop<'a> {
    plant: PendulumPlant,
    pid: PendulumPid,
    setpoint: Setpoint,
    table: Option<&'a ReferenceTable>,
}

impl PendulumLoop<'_> {
    fn reference(&self, t: f64) -> (f64, f64) {
        let (ms, ms_slope) = self.table.map_or((0.0, 0.0), |tab| tab.at(t));
        (
            self.setpoint.value(t) + ms,
            self.setpoint.derivative(t) + ms_slope,
        )
    }

    fn input(&self, t: f64, state: &Vector3<f64>) -> f64 {
        let (r, r_slope) = self.reference(t);
        self.pid.p * (r - state[0]) + self.pid.i * state[2] + self.pid.d * (r_slope - state[1])
    }
}

impl System<f64, Vector3<f64>> for PendulumLoop<'_> {
    fn system(&self, t: f64, y: &Vector3<f64>, dy: &mut Vector3<f64>) {
        let (r, _) = self.reference(t);
        let u = self.input(t, y);
        dy[0] = y[1];
        dy[1] = self.plant.acceleration(y[0], y[1], u);
        dy[2] = r - y[0];
    }

    fn solout(&mut self, _t: f64, y: &Vector3<f64>, _dy: &Vector3<f64>) -> bool {
        !(y.iter().all(|v| v.is_finite()) && y[0].abs() < 1e6)
    }
}

/// One run of the loop: states at the recorded samples and the input there.
struct Run {
    theta: Vec<f64>,
    /// The recorded angle: `theta`, plus the sensor noise in the digital loop.
    measured: Vec<f64>,
    omega: Vec<f64>,
    u: Vec<f64>,
    r: Vec<f64>,
    steps: usize,
}

impl Run {
    /// An empty run with room for `n` samples, `steps` RK4 steps counted.
    fn with_capacity(n: usize, steps: usize) -> Self {
        Self {
            theta: Vec::with_capacity(n),
            measured: Vec::with_capacity(n),
            omega: Vec::with_capacity(n),
            u: Vec::with_capacity(n),
            r: Vec::with_capacity(n),
            steps,
        }
    }
}

impl PendulumExperiment {
    /// Check every parameter; called by [`PendulumExperiment::simulate`].
    pub fn validate(&self) -> Result<()> {
        check_positive("simulate.duration_s", self.duration_s)?;
        check_positive("simulate.sample_rate_hz", self.sample_rate_hz)?;
        if self.steps_per_sample == 0 {
            return Err(SimError::ZeroSteps);
        }
        if let Some(p) = self.preroll_s {
            check_non_negative("simulate.preroll_s", p)?;
        }
        check_positive("simulate.plant.mass_kg", self.plant.mass_kg)?;
        check_non_negative(
            "simulate.plant.damping_n_s_per_m",
            self.plant.damping_n_s_per_m,
        )?;
        check_positive("simulate.plant.length_m", self.plant.length_m)?;
        check_non_negative(
            "simulate.plant.gravity_m_per_s2",
            self.plant.gravity_m_per_s2,
        )?;
        for (what, v) in [
            ("simulate.controller.p", self.controller.p),
            ("simulate.controller.i", self.controller.i),
            ("simulate.controller.d", self.controller.d),
        ] {
            check_non_negative(what, v)?;
        }
        self.setpoint.validate()?;
        self.noise.validate()?;
        crate::error::check_sampling(
            self.duration_s,
            self.preroll_s,
            self.sample_rate_hz,
            self.steps_per_sample,
            &self.multisine,
        )?;
        Ok(())
    }

    /// Simulate the experiment and its slow trajectory; return the record with its truth.
    pub fn simulate(&self) -> Result<Record> {
        self.validate()?;
        let multisine = self.multisine.design()?;
        let ts = 1.0 / self.sample_rate_hz;
        let h = ts / self.steps_per_sample as f64;
        let table = ReferenceTable::new(&multisine, h / 2.0)?;
        let n = (self.duration_s * self.sample_rate_hz).round() as usize;
        let preroll = self.preroll_s.unwrap_or(multisine.period_s());
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let digital = self.controller.kind == PidKind::Digital;
        let (full, slow) = if digital {
            let table = ReferenceTable::new(&multisine, ts)?;
            let pre = (preroll / ts).round() as usize;
            // The measured loop and the slow one are independent: one on each core.
            let (full, slow) = rayon::join(
                || self.run_digital(Some(&table), n, pre, Some(&mut rng)),
                || self.run_digital(None, n, pre, None),
            );
            (full?, slow?)
        } else {
            let (full, slow) = rayon::join(
                || self.run(Some(&table), n, h, preroll),
                || self.run(None, n, h, preroll),
            );
            (full?, slow?)
        };

        let PendulumPlant {
            mass_kg: m,
            damping_n_s_per_m: xi,
            length_m: l,
            gravity_m_per_s2: g,
        } = self.plant;
        let coefficients = |theta: &[f64]| {
            [
                theta.iter().map(|th| m * g * th.cos()).collect(),
                vec![xi * l; theta.len()],
                vec![m * l; theta.len()],
            ]
        };
        let truth = Truth::from_coefficients(
            slow.theta.clone(),
            slow.u.clone(),
            coefficients(&slow.theta),
            coefficients(&full.theta),
        );
        let max_dev = full
            .omega
            .iter()
            .zip(&slow.omega)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let (mut y, mut u) = (full.measured, full.u);
        // Digital: the output noise was on the reading inside the loop; only the input
        // noise is added to the record.
        let recorded = if digital {
            Noise {
                output_std: 0.0,
                ..self.noise
            }
        } else {
            self.noise
        };
        recorded.apply(&mut rng, &mut u, &mut y)?;
        Ok(Record {
            ts,
            t: (0..n).map(|i| i as f64 * ts).collect(),
            r: full.r,
            u,
            y,
            truth,
            diagnostics: Diagnostics {
                saturated_fraction: 0.0,
                max_velocity_deviation_rad_per_s: max_dev,
                coulomb_velocity_rad_per_s: 0.0,
                steps: full.steps + slow.steps,
            },
            multisine,
        })
    }

    fn run(&self, table: Option<&ReferenceTable>, n: usize, h: f64, preroll: f64) -> Result<Run> {
        let system = PendulumLoop {
            plant: self.plant,
            pid: self.controller,
            setpoint: self.setpoint,
            table,
        };
        let pre_steps = (preroll / h).round() as usize;
        let t0 = -(pre_steps as f64) * h;
        let (r0, _) = system.reference(t0);
        let p = self.plant;
        let integral0 = if self.controller.i > 0.0 {
            p.mass_kg * p.gravity_m_per_s2 * r0.sin() / self.controller.i
        } else {
            0.0
        };
        let start = Vector3::new(r0, 0.0, integral0);
        let steps = pre_steps + (n - 1) * self.steps_per_sample;
        let t_end = t0 + steps as f64 * h;
        let mut stepper = Rk4::new(system, t0, start, t_end, h); // a copy; `system` replays below
        stepper
            .integrate()
            .map_err(|_| SimError::Diverged { t_s: t0 })?;
        let (times, states) = stepper.results().get();
        if let Some(bad) = states
            .iter()
            .position(|s| !(s.iter().all(|v| v.is_finite()) && s[0].abs() < 1e6))
        {
            return Err(SimError::Diverged { t_s: times[bad] });
        }
        if states.len() < steps + 1 {
            return Err(SimError::Diverged {
                t_s: *times.last().unwrap_or(&t0),
            });
        }
        let mut run = Run::with_capacity(n, steps);
        for i in 0..n {
            let idx = pre_steps + i * self.steps_per_sample;
            // Exact sample time, not the solver's accumulated one.
            let t = i as f64 * h * self.steps_per_sample as f64;
            let s = &states[idx];
            run.theta.push(s[0]);
            run.measured.push(s[0]);
            run.omega.push(s[1]);
            run.u.push(system.input(t, s));
            run.r.push(system.reference(t).0);
        }
        Ok(run)
    }
}
