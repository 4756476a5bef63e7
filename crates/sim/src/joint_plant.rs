//! The joint's plant (`[simulate.plant]` for `system = "rrr_joint"`): its parameters, the
//! equation of motion `J theta'' = k_m sat(u) - G sin(theta) - F_v(theta) theta' - F_c
//! tanh(theta' / v_s)` (see [`crate::joint`]), its linearisation, and the frozen poles of
//! the digital loop around it.

use std::f64::consts::PI;

use nalgebra::{Matrix2, SMatrix, Vector2};
use num_complex::Complex64;
use ode_solvers::System;
use serde::{Deserialize, Serialize};

use crate::digital::DigitalPid;

/// Joint parameters (`[simulate.plant]` for `system = "rrr_joint"`): assumptions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JointPlant {
    /// Inertia `J`, kg m^2 (default 0.5).
    pub inertia_kg_m2: f64,
    /// Motor torque constant `k_m`, N m/V (default 2).
    pub torque_constant_nm_per_v: f64,
    /// Voltage saturation, V (default 10).
    pub saturation_v: f64,
    /// Gravity torque `G`, N m (default 12).
    pub gravity_torque_nm: f64,
    /// Viscous friction `F_v0`, N m s/rad (default 1).
    pub viscous_friction_nm_s_per_rad: f64,
    /// Relative angle dependence `c` of the viscous friction (default 0.4).
    pub viscous_friction_cos_ratio: f64,
    /// Coulomb friction `F_c`, N m (default 0.1).
    pub coulomb_friction_nm: f64,
    /// Velocity scale `v_s` of the smooth Coulomb term, rad/s (default 0.5).
    pub coulomb_velocity_rad_per_s: f64,
    /// Encoder counts per revolution; 0 = no quantisation (default 16384).
    pub encoder_counts_per_rev: u32,
}

impl Default for JointPlant {
    fn default() -> Self {
        Self {
            inertia_kg_m2: 0.5,
            torque_constant_nm_per_v: 2.0,
            saturation_v: 10.0,
            gravity_torque_nm: 12.0,
            viscous_friction_nm_s_per_rad: 1.0,
            viscous_friction_cos_ratio: 0.4,
            coulomb_friction_nm: 0.1,
            coulomb_velocity_rad_per_s: 0.5,
            encoder_counts_per_rev: 16384,
        }
    }
}

impl JointPlant {
    fn viscous(&self, theta: f64) -> f64 {
        self.viscous_friction_nm_s_per_rad * (1.0 + self.viscous_friction_cos_ratio * theta.cos())
    }

    fn viscous_slope(&self, theta: f64) -> f64 {
        -self.viscous_friction_nm_s_per_rad * self.viscous_friction_cos_ratio * theta.sin()
    }

    /// Linearised damping and stiffness (N m s/rad, N m/rad) at `(theta, theta')`.
    pub fn linearised(&self, theta: f64, velocity: f64) -> (f64, f64) {
        let v = self.coulomb_velocity_rad_per_s;
        let sech = 1.0 / (velocity / v).cosh();
        let damping = self.viscous(theta) + self.coulomb_friction_nm / v * sech * sech;
        let stiffness = self.gravity_torque_nm * theta.cos() + self.viscous_slope(theta) * velocity;
        (damping, stiffness)
    }

    fn acceleration(&self, theta: f64, velocity: f64, voltage: f64) -> f64 {
        let torque = self.torque_constant_nm_per_v * voltage
            - self.gravity_torque_nm * theta.sin()
            - self.viscous(theta) * velocity
            - self.coulomb_friction_nm * (velocity / self.coulomb_velocity_rad_per_s).tanh();
        torque / self.inertia_kg_m2
    }
}

/// The plant with its voltage held over one sample interval.
#[derive(Clone, Copy)]
pub(crate) struct HeldPlant {
    pub(crate) plant: JointPlant,
    pub(crate) voltage: f64,
}

impl System<f64, Vector2<f64>> for HeldPlant {
    fn system(&self, _t: f64, y: &Vector2<f64>, dy: &mut Vector2<f64>) {
        dy[0] = y[1];
        dy[1] = self.plant.acceleration(y[0], y[1], self.voltage);
    }
}

/// Frozen closed-loop poles (z-plane, at the sample rate) of the joint's loop linearised at
/// `(theta, theta')`: the ZOH-discretised plant, the one-sample delay, the filtered
/// derivative and the integrator. The loop is stable at that operating point when all have
/// modulus below one.
pub fn joint_frozen_loop_poles(
    plant: &JointPlant,
    pid: &DigitalPid,
    sample_rate_hz: f64,
    theta: f64,
    velocity: f64,
) -> Vec<Complex64> {
    let ts = 1.0 / sample_rate_hz;
    let (damping, stiffness) = plant.linearised(theta, velocity);
    let j = plant.inertia_kg_m2;
    // Continuous plant x' = A x + B v, exact ZOH discretisation by the exponential of the
    // augmented matrix [[A, B], [0, 0]] Ts.
    let mut aug = SMatrix::<f64, 3, 3>::zeros();
    aug[(0, 1)] = 1.0;
    aug[(1, 0)] = -stiffness / j;
    aug[(1, 1)] = -damping / j;
    aug[(1, 2)] = plant.torque_constant_nm_per_v / j;
    let e = (aug * ts).exp();
    let ad = Matrix2::new(e[(0, 0)], e[(0, 1)], e[(1, 0)], e[(1, 1)]);
    let bd = Vector2::new(e[(0, 2)], e[(1, 2)]);
    let alpha = (-2.0 * PI * pid.derivative_filter_hz * ts).exp();
    // State [theta, omega, v_held, z_prev, d_prev, e_prev] at sample n.
    let mut m = SMatrix::<f64, 6, 6>::zeros();
    for r in 0..2 {
        for c in 0..2 {
            m[(r, c)] = ad[(r, c)];
        }
        m[(r, 2)] = bd[r];
    }
    // e_n = -theta_n; z_n = z_{n-1} - Ts theta_n;
    // d_n = alpha d_{n-1} + (1 - alpha)/Ts (-theta_n - e_{n-1});
    // v_{n+1} = Kp e_n + Ki z_n + Kd d_n.
    let (kp, ki, kd) = (pid.kp, pid.ki, pid.kd);
    let g = (1.0 - alpha) / ts;
    m[(3, 0)] = -ts;
    m[(3, 3)] = 1.0;
    m[(4, 0)] = -g;
    m[(4, 4)] = alpha;
    m[(4, 5)] = -g;
    m[(5, 0)] = -1.0;
    m[(2, 0)] = -kp - ki * ts - kd * g;
    m[(2, 3)] = ki;
    m[(2, 4)] = kd * alpha;
    m[(2, 5)] = -kd * g;
    m.complex_eigenvalues().iter().copied().collect()
}
