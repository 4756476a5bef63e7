//! The pendulum under a digital PID (`controller.kind = "digital"`): the sensor noise on
//! the reading is fed back, the force is held between samples.

use nalgebra::Vector2;
use ode_solvers::System;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::digital::{PidLaw, PidStart, hold_interval};
use crate::error::{Result, SimError};
use crate::reference::ReferenceTable;

use super::{PendulumExperiment, PendulumPlant, Run};

/// The pendulum alone under a held force, for one sample interval of the digital loop.
struct HeldPendulum {
    plant: PendulumPlant,
    force: f64,
}

impl System<f64, Vector2<f64>> for HeldPendulum {
    fn system(&self, _t: f64, y: &Vector2<f64>, dy: &mut Vector2<f64>) {
        dy[0] = y[1];
        dy[1] = self.plant.acceleration(y[0], y[1], self.force);
    }
}

impl PendulumExperiment {
    /// The digital loop (`controller.kind = "digital"`): reading with sensor noise at
    /// `k Ts`, PID with filtered derivative, command held after the delay, RK4 over each
    /// hold interval on `[0, Ts]`. Steady start after `pre` samples of pre-roll from the
    /// static equilibrium at the first reference angle.
    pub(super) fn run_digital(
        &self,
        table: Option<&ReferenceTable>,
        n: usize,
        pre: usize,
        mut rng: Option<&mut ChaCha8Rng>,
    ) -> Result<Run> {
        let ts = 1.0 / self.sample_rate_hz;
        let h = ts / self.steps_per_sample as f64;
        let pid = self.controller;
        let p = self.plant;
        let reference = |k: i64| {
            let t = k as f64 * ts;
            self.setpoint.value(t) + table.map_or(0.0, |tab| tab.at(t).0)
        };
        let noise =
            match (&rng, self.noise.output_std > 0.0) {
                (Some(_), true) => Some(Normal::new(0.0, self.noise.output_std).map_err(|_| {
                    SimError::Invalid {
                        what: "simulate.noise.output_std",
                        value: self.noise.output_std,
                        reason: "not a valid standard deviation",
                    }
                })?),
                _ => None,
            };
        let k0 = -(pre as i64);
        let theta0 = reference(k0);
        // Static equilibrium at the first reference angle: the integrator holds m g sin.
        let force0 = p.mass_kg * p.gravity_m_per_s2 * theta0.sin();
        let mut state = Vector2::new(theta0, 0.0);
        let mut law = PidLaw::new(
            [pid.p, pid.i, pid.d],
            pid.derivative_filter_hz,
            ts,
            pid.delay_samples,
            PidStart {
                integral: if pid.i > 0.0 { force0 / pid.i } else { 0.0 },
                command: force0,
                previous_error: None,
            },
        );
        let mut run = Run::with_capacity(n, 0);
        for k in k0..n as i64 {
            let mut reading = state[0];
            if let (Some(normal), Some(rng)) = (noise.as_ref(), rng.as_deref_mut()) {
                reading += normal.sample(rng);
            }
            let r = reference(k);
            let held = law.step(r - reading);
            if k >= 0 {
                run.theta.push(state[0]);
                run.measured.push(reading);
                run.omega.push(state[1]);
                run.u.push(held);
                run.r.push(r);
            }
            let system = HeldPendulum {
                plant: p,
                force: held,
            };
            state = hold_interval(system, state, ts, h, k as f64 * ts)?;
            run.steps += self.steps_per_sample;
        }
        Ok(run)
    }
}
