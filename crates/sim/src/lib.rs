//! # ltvid-sim
//!
//! Simulated single-experiment data for LTV identification, with the ground truth that
//! makes the identification checkable:
//!
//! - [`pendulum`]: the paper's Example 1, `m l theta'' + xi l theta' + m g sin(theta) = u`
//!   under a continuous PID following a slow ramp plus a multisine.
//! - [`ltv`]: exact LTV ODEs `a2 y'' + a1(t) y' + a0(t) y = u` in open or closed loop, for
//!   testing identification against prescribed coefficients.
//! - [`joint`]: a simulated stand-in for the paper's Example 2 (one joint of an RRR robot,
//!   whose data is not public) under a digital PID with zero-order hold, a computation
//!   delay, a filtered derivative, anti-windup and encoder quantisation. All its
//!   parameters are assumptions of this project.
//! - [`general`]: exact LTV ODEs of any orders, `sum a_n(t) y^(n) = sum b_m(t) u^(m)`, in
//!   open loop (the truth of the model-structure tests).
//! - [`battery`]: a nonlinear equivalent-circuit Li-ion cell along a discharge (current in,
//!   voltage out), with its frozen impedance from the Jacobian as the truth.
//!
//! The pendulum and the joint start in steady state (a pre-roll along the reference extended
//! backwards in time) and are integrated by the fixed-step RK4 of `ode_solvers`. Each
//! returns a [`Record`] with a [`Truth`]: the slow trajectory (the loop driven by the slow
//! reference alone), the true linearised coefficients `a0, a1, a2` (`b0 = 1`) along it and
//! on the raw signal, and the frozen poles. The battery returns a [`BatteryRecord`], whose
//! truth is its frozen impedance; [`Experiment::simulate`] gives either as a [`Simulated`].
//!
//! # Example
//! ```
//! use ltvid_sim::{Experiment, PendulumExperiment, Simulated};
//!
//! let mut experiment = PendulumExperiment::default(); // the paper's settings
//! experiment.duration_s = 20.0;                      // short, for the example
//! experiment.multisine.phases = ltvid_signals::PhaseMethod::Schroeder;
//! let Simulated::Loop(record) = Experiment::Pendulum(experiment).simulate()? else {
//!     unreachable!("the pendulum is a closed loop");
//! };
//! assert_eq!(record.y.len(), 2000);
//! // a0 = m g cos(theta_L): the pendulum starts near -3 pi / 4 (arm up-ish: a0 < 0).
//! assert!(record.truth.coefficients[0][0] < -60.0);
//! # Ok::<(), ltvid_sim::SimError>(())
//! ```
//!
//! # References
//! J. Lataire et al., identification of a nonlinear system along a slowly varying setpoint
//! as an LTV system (the method is written out in the repository's `docs/method.md`).

pub mod battery;
mod digital;
pub mod error;
pub mod general;
pub mod joint;
mod joint_plant;
pub mod ltv;
pub mod pendulum;
pub mod record;
mod reference;
pub mod setpoint;

use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

pub use battery::{BatteryCell, BatteryExperiment, BatteryRecord};
pub use digital::DigitalPid;
pub use error::{Result, SimError};
pub use general::{CoefficientFn, GeneralLtv, simulate_general_ltv};
pub use joint::JointExperiment;
pub use joint_plant::{JointPlant, joint_frozen_loop_poles};
pub use ltv::{DigitalLoop, LoopRecord, LtvOde, simulate_ltv, simulate_ltv_digital};
pub use ltvid_signals::quadratic_roots;
pub use pendulum::{PendulumExperiment, PendulumPid, PendulumPlant, PidKind};
pub use record::{Diagnostics, Record, Truth};
pub use setpoint::Setpoint;

/// Measurement noise (`[simulate.noise]`): white Gaussian, standard deviations in the
/// signals' units; default none.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Noise {
    /// Standard deviation added to the recorded output.
    pub output_std: f64,
    /// Standard deviation added to the recorded input.
    pub input_std: f64,
}

impl Noise {
    /// Both standard deviations finite and non-negative.
    pub fn validate(&self) -> Result<()> {
        error::check_non_negative("simulate.noise.output_std", self.output_std)?;
        error::check_non_negative("simulate.noise.input_std", self.input_std)
    }

    /// Add the noise to recorded signals (input first, then output, sample by sample).
    pub fn apply(&self, rng: &mut impl Rng, u: &mut [f64], y: &mut [f64]) -> Result<()> {
        self.validate()?;
        if self.input_std > 0.0 {
            let normal = Normal::new(0.0, self.input_std).expect("validated std");
            u.iter_mut().for_each(|v| *v += normal.sample(rng));
        }
        if self.output_std > 0.0 {
            let normal = Normal::new(0.0, self.output_std).expect("validated std");
            y.iter_mut().for_each(|v| *v += normal.sample(rng));
        }
        Ok(())
    }
}

/// One simulated experiment (the `[simulate]` section; `system` selects the variant).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "system", rename_all = "snake_case")]
pub enum Experiment {
    /// The paper's pendulum.
    Pendulum(PendulumExperiment),
    /// The simulated robot-arm joint.
    RrrJoint(JointExperiment),
    /// The battery-cell stand-in: current in, terminal voltage out.
    Battery(BatteryExperiment),
}

/// What a simulation gives: a closed-loop record with its coefficient truth (pendulum,
/// joint), or a discharge with its impedance truth (battery).
#[derive(Debug, Clone, PartialEq)]
pub enum Simulated {
    /// The pendulum or the joint.
    Loop(Record),
    /// The battery cell.
    Battery(BatteryRecord),
}

impl Simulated {
    /// Sample time, s.
    pub fn ts(&self) -> f64 {
        match self {
            Simulated::Loop(r) => r.ts,
            Simulated::Battery(r) => r.ts,
        }
    }

    /// The input (force, voltage or current).
    pub fn input(&self) -> &[f64] {
        match self {
            Simulated::Loop(r) => &r.u,
            Simulated::Battery(r) => &r.current,
        }
    }

    /// The measured output (angle or terminal voltage).
    pub fn output(&self) -> &[f64] {
        match self {
            Simulated::Loop(r) => &r.y,
            Simulated::Battery(r) => &r.voltage,
        }
    }
}

impl Experiment {
    /// Simulate the experiment.
    pub fn simulate(&self) -> Result<Simulated> {
        Ok(match self {
            Experiment::Pendulum(e) => Simulated::Loop(e.simulate()?),
            Experiment::RrrJoint(e) => Simulated::Loop(e.simulate()?),
            Experiment::Battery(e) => Simulated::Battery(e.simulate()?),
        })
    }

    /// The record the simulation will write, known before it runs: `(samples, ts)`,
    /// `samples = round(duration_s x sample_rate_hz)`.
    pub fn record_size(&self) -> (usize, f64) {
        let (duration_s, rate) = match self {
            Experiment::Pendulum(e) => (e.duration_s, e.sample_rate_hz),
            Experiment::RrrJoint(e) => (e.duration_s, e.sample_rate_hz),
            Experiment::Battery(e) => (e.duration_s, e.sample_rate_hz),
        };
        ((duration_s * rate).round().max(0.0) as usize, 1.0 / rate)
    }

    /// The multisine spec of the experiment.
    pub fn multisine(&self) -> &ltvid_signals::MultisineSpec {
        match self {
            Experiment::Pendulum(e) => &e.multisine,
            Experiment::RrrJoint(e) => &e.multisine,
            Experiment::Battery(e) => &e.multisine,
        }
    }

    /// Mutable access to the multisine spec (e.g. to draw a validation realisation).
    pub fn multisine_mut(&mut self) -> &mut ltvid_signals::MultisineSpec {
        match self {
            Experiment::Pendulum(e) => &mut e.multisine,
            Experiment::RrrJoint(e) => &mut e.multisine,
            Experiment::Battery(e) => &mut e.multisine,
        }
    }
}
