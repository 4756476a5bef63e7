//! A nonlinear equivalent-circuit Li-ion cell, current in, terminal voltage out: the
//! stand-in for operando impedance (the impedance of a cell along a discharge).
//!
//! ```text
//! z'     = -i / (3600 Q)                                    state of charge (coulomb counting)
//! C_dl v_ct' = i - 2 i0(z) sinh(v_ct / (2 V_T))            charge transfer (Butler-Volmer, alpha = 1/2)
//! C_k v_k'   = i - v_k / R_k(z),   k = 1..4                 solid diffusion (RC ladder, tau 0.1 .. 1000 s)
//! v      = OCV(z) - R_s i - v_ct - sum_k v_k                terminal voltage
//! ```
//!
//! with the current positive on discharge, `V_T = R T / F`, an exchange current
//! `i0(z) = i0 (0.4 + 2.4 z (1 - z))` and diffusion resistances `R_k(z) = R_k (1 + 1.5 (1 - z)^2)`
//! (both larger resistances towards empty), and an open-circuit voltage of the usual shape
//! `OCV(z) = 3.43 + 0.68 z - 0.35 z^2 + 0.22 z^3 + 0.02 ln(z / (1 - z))`.
//! The local charge-transfer resistance `R_ct = 2 V_T / (2 i0 cosh(v_ct / (2 V_T)))` falls
//! with the DC current and varies with the state of charge.
//!
//! **Truth.** Along the slow trajectory (the DC-only run), the frozen small-signal impedance
//! is `Z(jw, t) = -(C (jw I - A(t))^-1 B + D)` from the Jacobian `(A, B, C, D)` of the state
//! equations (the sign makes `Z` the impedance seen by a discharge current:
//! `v~ = -Z i~`). [`BatteryRecord::frozen_impedance`] evaluates it; a test checks it
//! against a small-signal finite-difference simulation.

use std::f64::consts::PI;

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use ode_solvers::{Rk4, System};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use ltvid_signals::{Multisine, MultisineSpec};

use crate::error::{Result, SimError, check_non_negative, check_positive};
use crate::reference::ReferenceTable;

/// Thermal voltage `R T / F` at 25 degrees C, V.
pub const THERMAL_VOLTAGE: f64 = 0.025_693;

/// Number of diffusion stages.
pub const DIFFUSION_STAGES: usize = 4;

/// The cell's parameters (`[simulate.cell]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BatteryCell {
    /// Capacity, Ah.
    pub capacity_ah: f64,
    /// Series resistance `R_s`, ohm.
    pub series_resistance_ohm: f64,
    /// Exchange current scale `i0`, A.
    pub exchange_current_a: f64,
    /// Double-layer capacitance `C_dl`, F.
    pub double_layer_f: f64,
    /// Diffusion resistances `R_k` at full charge, ohm.
    pub diffusion_resistance_ohm: [f64; DIFFUSION_STAGES],
    /// Diffusion time constants `R_k C_k`, s.
    pub diffusion_time_constant_s: [f64; DIFFUSION_STAGES],
    /// A ripple on the open-circuit voltage, `A sin(2 pi z / dz)` (a graphite electrode's
    /// staging plateaus), its amplitude `A`, V (default 0: none).
    pub ocv_ripple_v: f64,
    /// The ripple's period in state of charge, `dz` (default 0.02: at 1C, 72 s, inside
    /// a band from 0.005 Hz).
    pub ocv_ripple_period_soc: f64,
}

impl Default for BatteryCell {
    fn default() -> Self {
        Self {
            capacity_ah: 5.0,
            series_resistance_ohm: 0.012,
            exchange_current_a: 6.0,
            double_layer_f: 20.0,
            diffusion_resistance_ohm: [0.002, 0.004, 0.008, 0.015],
            diffusion_time_constant_s: [0.1, 2.2, 46.0, 1000.0],
            ocv_ripple_v: 0.0,
            ocv_ripple_period_soc: 0.02,
        }
    }
}

impl BatteryCell {
    /// Open-circuit voltage and its slope at state of charge `z`.
    pub fn ocv(&self, z: f64) -> (f64, f64) {
        let value = 3.43 + 0.68 * z - 0.35 * z * z + 0.22 * z.powi(3) + 0.02 * (z / (1.0 - z)).ln();
        let slope = 0.68 - 0.7 * z + 0.66 * z * z + 0.02 / (z * (1.0 - z));
        let w = std::f64::consts::TAU / self.ocv_ripple_period_soc;
        let ripple = self.ocv_ripple_v * (w * z).sin();
        (
            value + ripple,
            slope + self.ocv_ripple_v * w * (w * z).cos(),
        )
    }

    /// `i0(z)` and its slope.
    fn exchange(&self, z: f64) -> (f64, f64) {
        let i0 = self.exchange_current_a;
        (i0 * (0.4 + 2.4 * z * (1.0 - z)), i0 * 2.4 * (1.0 - 2.0 * z))
    }

    /// `R_k(z)` and its slope.
    fn diffusion(&self, k: usize, z: f64) -> (f64, f64) {
        let r = self.diffusion_resistance_ohm[k];
        (r * (1.0 + 1.5 * (1.0 - z).powi(2)), -r * 3.0 * (1.0 - z))
    }

    /// `C_k = tau_k / R_k(1)`: the capacitances are fixed, the resistances vary.
    fn capacitance(&self, k: usize) -> f64 {
        self.diffusion_time_constant_s[k] / self.diffusion_resistance_ohm[k]
    }

    /// The state derivative at state `x = [z, v_ct, v_1..v_4]` and current `i`.
    fn derivative(&self, x: &DVector<f64>, i: f64, dx: &mut DVector<f64>) {
        let z = x[0];
        dx[0] = -i / (3600.0 * self.capacity_ah);
        let (i0, _) = self.exchange(z);
        let half = 2.0 * THERMAL_VOLTAGE;
        dx[1] = (i - 2.0 * i0 * (x[1] / half).sinh()) / self.double_layer_f;
        for k in 0..DIFFUSION_STAGES {
            let (r, _) = self.diffusion(k, z);
            dx[2 + k] = (i - x[2 + k] / r) / self.capacitance(k);
        }
    }

    /// Terminal voltage at state `x` and current `i`.
    pub fn voltage(&self, x: &DVector<f64>, i: f64) -> f64 {
        let (ocv, _) = self.ocv(x[0]);
        ocv - self.series_resistance_ohm * i - x.iter().skip(1).sum::<f64>()
    }

    /// The Jacobian `(A, B, C, D)` of the state equations and the voltage at `(x, i)`.
    fn jacobian(&self, x: &DVector<f64>) -> (DMatrix<f64>, DVector<f64>, DVector<f64>, f64) {
        let n = 2 + DIFFUSION_STAGES;
        let z = x[0];
        let mut a = DMatrix::zeros(n, n);
        let mut b = DVector::zeros(n);
        b[0] = -1.0 / (3600.0 * self.capacity_ah);
        let half = 2.0 * THERMAL_VOLTAGE;
        let (i0, di0) = self.exchange(z);
        let arg = x[1] / half;
        a[(1, 0)] = -2.0 * di0 * arg.sinh() / self.double_layer_f;
        a[(1, 1)] = -2.0 * i0 * arg.cosh() / (half * self.double_layer_f);
        b[1] = 1.0 / self.double_layer_f;
        for k in 0..DIFFUSION_STAGES {
            let (r, dr) = self.diffusion(k, z);
            let c = self.capacitance(k);
            a[(2 + k, 0)] = x[2 + k] * dr / (r * r * c);
            a[(2 + k, 2 + k)] = -1.0 / (r * c);
            b[2 + k] = 1.0 / c;
        }
        let mut c = DVector::from_element(n, -1.0);
        c[0] = self.ocv(z).1;
        (a, b, c, -self.series_resistance_ohm)
    }

    /// The equilibrium state at state of charge `z` under the DC current `i` (all branches
    /// settled).
    pub fn settled_state(&self, z: f64, i: f64) -> DVector<f64> {
        let mut x = DVector::zeros(2 + DIFFUSION_STAGES);
        x[0] = z;
        let (i0, _) = self.exchange(z);
        x[1] = 2.0 * THERMAL_VOLTAGE * (i / (2.0 * i0)).asinh();
        for k in 0..DIFFUSION_STAGES {
            x[2 + k] = i * self.diffusion(k, z).0;
        }
        x
    }

    /// Check every parameter is positive and finite.
    pub fn validate(&self) -> Result<()> {
        check_positive("simulate.cell.capacity_ah", self.capacity_ah)?;
        check_non_negative(
            "simulate.cell.series_resistance_ohm",
            self.series_resistance_ohm,
        )?;
        check_positive("simulate.cell.exchange_current_a", self.exchange_current_a)?;
        check_positive("simulate.cell.double_layer_f", self.double_layer_f)?;
        check_non_negative("simulate.cell.ocv_ripple_v", self.ocv_ripple_v)?;
        check_positive(
            "simulate.cell.ocv_ripple_period_soc",
            self.ocv_ripple_period_soc,
        )?;
        for k in 0..DIFFUSION_STAGES {
            check_positive(
                "simulate.cell.diffusion_resistance_ohm",
                self.diffusion_resistance_ohm[k],
            )?;
            check_positive(
                "simulate.cell.diffusion_time_constant_s",
                self.diffusion_time_constant_s[k],
            )?;
        }
        Ok(())
    }
}

/// A discharge of the cell: a DC current plus a small multisine (`[simulate]` of a battery).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatteryExperiment {
    /// Record length, s (default 2600: 1C from 90 % to 20 %).
    #[serde(default = "default_duration")]
    pub duration_s: f64,
    /// Sample rate, Hz (default 20).
    #[serde(default = "default_rate")]
    pub sample_rate_hz: f64,
    /// RK4 steps per sample (default 4).
    #[serde(default = "default_steps")]
    pub steps_per_sample: usize,
    /// State of charge at the start (default 0.9).
    #[serde(default = "default_soc")]
    pub initial_soc: f64,
    /// DC current in C-rates (default 1: the capacity in A).
    #[serde(default = "default_c_rate")]
    pub c_rate: f64,
    /// The cell.
    #[serde(default)]
    pub cell: BatteryCell,
    /// The multisine added to the current (A).
    pub multisine: MultisineSpec,
    /// White noise on the measured voltage, V (default 0).
    #[serde(default)]
    pub voltage_noise_std: f64,
    /// Seed of the voltage noise (the multisine has its own `multisine.seed`).
    #[serde(default = "default_seed")]
    pub seed: u64,
}

fn default_duration() -> f64 {
    2600.0
}
fn default_rate() -> f64 {
    20.0
}
fn default_steps() -> usize {
    4
}
fn default_soc() -> f64 {
    0.9
}
fn default_c_rate() -> f64 {
    1.0
}
fn default_seed() -> u64 {
    1
}

/// A simulated discharge.
#[derive(Debug, Clone, PartialEq)]
pub struct BatteryRecord {
    /// Sample time, s.
    pub ts: f64,
    /// Sample times.
    pub t: Vec<f64>,
    /// Current (discharge positive), A.
    pub current: Vec<f64>,
    /// Measured terminal voltage, V.
    pub voltage: Vec<f64>,
    /// State of charge of the slow (DC-only) trajectory.
    pub soc_slow: Vec<f64>,
    /// The slow trajectory's states, for the truth.
    slow_states: Vec<DVector<f64>>,
    /// The DC current.
    dc_current: f64,
    /// The cell.
    cell: BatteryCell,
}

struct Cell<'a> {
    cell: &'a BatteryCell,
    dc: f64,
    /// The multisine tabulated on the half-step grid (exact there).
    table: Option<&'a ReferenceTable>,
}

impl Cell<'_> {
    fn current(&self, t: f64) -> f64 {
        self.dc + self.table.map_or(0.0, |table| table.at(t).0)
    }
}

impl System<f64, DVector<f64>> for Cell<'_> {
    fn system(&self, t: f64, x: &DVector<f64>, dx: &mut DVector<f64>) {
        self.cell.derivative(x, self.current(t), dx);
    }
}

impl BatteryExperiment {
    /// A 1C discharge from 90 % over 2600 s at 20 Hz with the given multisine.
    pub fn new(multisine: MultisineSpec) -> Self {
        Self {
            duration_s: default_duration(),
            sample_rate_hz: default_rate(),
            steps_per_sample: default_steps(),
            initial_soc: default_soc(),
            c_rate: default_c_rate(),
            cell: BatteryCell::default(),
            multisine,
            voltage_noise_std: 0.0,
            seed: default_seed(),
        }
    }

    /// Check the settings, including that the cell stays within (0, 1) state of charge.
    pub fn validate(&self) -> Result<()> {
        self.cell.validate()?;
        check_positive("simulate.duration_s", self.duration_s)?;
        check_non_negative("simulate.c_rate", self.c_rate)?;
        check_non_negative("simulate.voltage_noise_std", self.voltage_noise_std)?;
        if !(self.initial_soc > 0.05 && self.initial_soc < 0.99) {
            return Err(SimError::Invalid {
                what: "simulate.initial_soc",
                value: self.initial_soc,
                reason: "must lie in (0.05, 0.99)",
            });
        }
        let end = self.initial_soc - self.c_rate * self.duration_s / 3600.0;
        if end <= 0.05 {
            return Err(SimError::Invalid {
                what: "simulate.duration_s",
                value: self.duration_s,
                reason: "the discharge would take the state of charge below 5 %",
            });
        }
        crate::error::check_sampling(
            self.duration_s,
            Some(0.0),
            self.sample_rate_hz,
            self.steps_per_sample,
            &self.multisine,
        )
    }

    fn run(&self, multisine: Option<&Multisine>, n: usize) -> Result<Vec<DVector<f64>>> {
        let ts = 1.0 / self.sample_rate_hz;
        let h = ts / self.steps_per_sample as f64;
        let table = multisine
            .map(|m| ReferenceTable::new(m, h / 2.0))
            .transpose()?;
        let dc = self.c_rate * self.cell.capacity_ah;
        let start = self.cell.settled_state(self.initial_soc, dc);
        let mut rk = Rk4::new(
            Cell {
                cell: &self.cell,
                dc,
                table: table.as_ref(),
            },
            0.0,
            start,
            n.saturating_sub(1) as f64 * ts,
            h,
        );
        rk.integrate()
            .map_err(|_| SimError::Diverged { t_s: 0.0 })?;
        let states = rk.y_out();
        let out: Vec<DVector<f64>> = (0..n)
            .map(|i| states.get(i * self.steps_per_sample).cloned())
            .collect::<Option<_>>()
            .ok_or(SimError::Diverged { t_s: 0.0 })?;
        if let Some(i) = out.iter().position(|x| !x.iter().all(|v| v.is_finite())) {
            return Err(SimError::Diverged { t_s: i as f64 * ts });
        }
        Ok(out)
    }

    /// Simulate the discharge and its slow (DC-only) trajectory.
    pub fn simulate(&self) -> Result<BatteryRecord> {
        self.validate()?;
        let multisine = self.multisine.design()?;
        let ts = 1.0 / self.sample_rate_hz;
        let n = (self.duration_s * self.sample_rate_hz).round() as usize;
        let full = self.run(Some(&multisine), n)?;
        let slow = self.run(None, n)?;
        let dc = self.c_rate * self.cell.capacity_ah;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * ts).collect();
        let current: Vec<f64> = multisine
            .sample(self.sample_rate_hz, n)
            .into_iter()
            .map(|v| dc + v)
            .collect();
        let mut voltage: Vec<f64> = full
            .iter()
            .zip(&current)
            .map(|(x, i)| self.cell.voltage(x, *i))
            .collect();
        if self.voltage_noise_std > 0.0 {
            let mut rng = ChaCha8Rng::seed_from_u64(self.seed.wrapping_add(7));
            let normal = Normal::new(0.0, self.voltage_noise_std).expect("validated std");
            voltage
                .iter_mut()
                .for_each(|v| *v += normal.sample(&mut rng));
        }
        Ok(BatteryRecord {
            ts,
            soc_slow: slow.iter().map(|x| x[0]).collect(),
            t,
            current,
            voltage,
            slow_states: slow,
            dc_current: dc,
            cell: self.cell,
        })
    }
}

impl BatteryRecord {
    /// The frozen impedance `Z(j 2 pi f)` at sample `index` of the slow trajectory, ohm, for
    /// each frequency (Hz, positive: at 0 Hz the coulomb counter makes it infinite).
    pub fn frozen_impedance(&self, index: usize, frequencies_hz: &[f64]) -> Result<Vec<Complex64>> {
        let state = self.slow_states.get(index).ok_or(SimError::Invalid {
            what: "frozen impedance sample index",
            value: index as f64,
            reason: "beyond the record",
        })?;
        if let Some(f) = frequencies_hz
            .iter()
            .find(|f| !(f.is_finite() && **f > 0.0))
        {
            return Err(SimError::NotPositive {
                what: "frozen impedance frequency",
                value: *f,
            });
        }
        let (a, b, c, d) = self.cell.jacobian(state);
        let n = a.nrows();
        Ok(frequencies_hz
            .iter()
            .map(|f| {
                let s = Complex64::new(0.0, 2.0 * PI * f);
                let m = DMatrix::from_fn(n, n, |r, k| {
                    let diagonal = if r == k { s } else { Complex64::new(0.0, 0.0) };
                    diagonal - Complex64::new(a[(r, k)], 0.0)
                });
                let rhs = DVector::from_fn(n, |r, _| Complex64::new(b[r], 0.0));
                // A's eigenvalues are 0 (the coulomb counter) and negative reals: s I - A
                // is regular for every s = j w with w > 0.
                let x = m.lu().solve(&rhs).unwrap_or_else(|| DVector::zeros(n));
                let g: Complex64 = (0..n).map(|r| x[r] * c[r]).sum::<Complex64>() + d;
                -g
            })
            .collect())
    }
}
