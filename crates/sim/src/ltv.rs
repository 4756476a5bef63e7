//! Exact linear time-varying ODEs, for testing identification against prescribed truths:
//!
//! ```text
//! a2 y'' + a1(t) y' + a0(t) y = u,
//! ```
//!
//! with `u` a multisine (open loop) or a PID `u = P e + I int e + D e'` on `e = r - y`
//! with the multisine as reference `r` (closed loop), from rest at `t = 0` (so the record
//! holds a transient), integrated by the fixed-step RK4 of `ode_solvers` with the
//! multisine tabulated on the half-step grid (exact there).
//!
//! [`simulate_ltv_digital`] closes the loop with a digital PID instead: the output is
//! sampled, white sensor noise is added to the sample, and the controller's command is
//! held (zero-order hold) after a computation delay, so the sensor noise is fed back into
//! the input as on a real rig.

use nalgebra::{Vector2, Vector3};
use ode_solvers::{Rk4, System};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use ltvid_signals::Multisine;

use crate::digital::DigitalPid;
use crate::digital::{PidLaw, PidStart, hold_interval};
use crate::error::{Result, SimError, check_non_negative, check_positive};
use crate::reference::ReferenceTable;

/// The coefficients of the ODE and the optional PID.
pub struct LtvOde<'a> {
    /// Constant `a2`.
    pub a2: f64,
    /// `a1(t)`.
    pub a1: &'a (dyn Fn(f64) -> f64 + Sync),
    /// `a0(t)`.
    pub a0: &'a (dyn Fn(f64) -> f64 + Sync),
    /// PID gains `[P, I, D]` for a closed loop; `None` for open loop.
    pub pid: Option<[f64; 3]>,
}

struct Loop<'a> {
    ode: &'a LtvOde<'a>,
    table: &'a ReferenceTable,
}

impl Loop<'_> {
    fn input(&self, t: f64, s: &Vector3<f64>) -> f64 {
        let (r, r_slope) = self.table.at(t);
        match self.ode.pid {
            None => r,
            Some([p, i, d]) => p * (r - s[0]) + i * s[2] + d * (r_slope - s[1]),
        }
    }
}

impl System<f64, Vector3<f64>> for Loop<'_> {
    fn system(&self, t: f64, s: &Vector3<f64>, ds: &mut Vector3<f64>) {
        let u = self.input(t, s);
        ds[0] = s[1];
        ds[1] = (u - (self.ode.a1)(t) * s[1] - (self.ode.a0)(t) * s[0]) / self.ode.a2;
        ds[2] = self.table.at(t).0 - s[0];
    }
}

/// Simulate `ode` driven by `multisine` from rest over `n` samples at `ts`, with `steps`
/// RK4 steps per sample. Returns `(u, y)` at the samples.
pub fn simulate_ltv(
    ode: &LtvOde<'_>,
    multisine: &Multisine,
    n: usize,
    ts: f64,
    steps: usize,
) -> Result<(Vec<f64>, Vec<f64>)> {
    check_positive("sample time", ts)?;
    check_positive("a2", ode.a2)?;
    if steps == 0 {
        return Err(SimError::ZeroSteps);
    }
    // The record is sampled at ts: every line below its Nyquist frequency.
    crate::reference::check_nyquist(multisine, ts)?;
    let h = ts / steps as f64;
    let table = ReferenceTable::new(multisine, h / 2.0)?;
    let system = Loop { ode, table: &table };
    let mut rk = Rk4::new(
        system,
        0.0,
        Vector3::zeros(),
        n.saturating_sub(1) as f64 * ts,
        h,
    );
    rk.integrate()
        .map_err(|_| SimError::Diverged { t_s: 0.0 })?;
    let states = rk.y_out();
    if states.len() < (n.saturating_sub(1)) * steps + 1 {
        return Err(SimError::Diverged {
            t_s: states.len() as f64 * h,
        });
    }
    let replay = Loop { ode, table: &table };
    let mut u = Vec::with_capacity(n);
    let mut y = Vec::with_capacity(n);
    for i in 0..n {
        let s = &states[i * steps];
        if !s.iter().all(|v| v.is_finite()) {
            return Err(SimError::Diverged { t_s: i as f64 * ts });
        }
        u.push(replay.input(i as f64 * ts, s));
        y.push(s[0]);
    }
    Ok((u, y))
}

/// A digital loop around the LTV plant: at `t = k Ts` the controller reads
/// `y_meas[k] = y(k Ts) + n[k]` (white Gaussian sensor noise), computes
///
/// ```text
/// e[k] = r[k] - y_meas[k],   I[k] = I[k-1] + Ts e[k],
/// D[k] = alpha D[k-1] + (1 - alpha) (e[k] - e[k-1]) / Ts,   alpha = exp(-2 pi f_d Ts),
/// c[k] = Kp e[k] + Ki I[k] + Kd D[k],
/// ```
///
/// and holds `u = c[k - delay]` over `[k Ts, (k+1) Ts)` (`ltvid_estimator::Controller::DigitalPid`
/// is the same law in the frequency domain).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DigitalLoop {
    /// Gains and derivative filter.
    pub pid: DigitalPid,
    /// Samples of computation delay.
    pub delay_samples: usize,
    /// Standard deviation of the sensor noise on the measured output.
    pub sensor_noise_std: f64,
    /// Seed of the noise.
    pub seed: u64,
}

/// A record of [`simulate_ltv_digital`].
#[derive(Debug, Clone, PartialEq)]
pub struct LoopRecord {
    /// The reference `r[k]` (the multisine).
    pub r: Vec<f64>,
    /// The held input `u[k]` over `[k Ts, (k+1) Ts)`.
    pub u: Vec<f64>,
    /// The measured output `y(k Ts) + n[k]`.
    pub y: Vec<f64>,
    /// The plant's output `y(k Ts)` without the sensor noise.
    pub y_clean: Vec<f64>,
}

/// The plant over one hold interval, with the interval's start time as offset (so the
/// RK4 grid is exactly `steps` steps of `[0, Ts]`).
struct HeldLtv<'a> {
    ode: &'a LtvOde<'a>,
    start_s: f64,
    input: f64,
}

impl System<f64, Vector2<f64>> for HeldLtv<'_> {
    fn system(&self, t: f64, s: &Vector2<f64>, ds: &mut Vector2<f64>) {
        let t = self.start_s + t;
        ds[0] = s[1];
        ds[1] = (self.input - (self.ode.a1)(t) * s[1] - (self.ode.a0)(t) * s[0]) / self.ode.a2;
    }
}

/// Simulate `a2 y'' + a1(t) y' + a0(t) y = u` from rest under the digital loop `control`
/// with the multisine as reference, `n` samples at `ts`, `steps` RK4 steps per sample
/// (`ode.pid` is not used). The multisine's period must be a whole number of samples.
pub fn simulate_ltv_digital(
    ode: &LtvOde<'_>,
    multisine: &Multisine,
    n: usize,
    ts: f64,
    steps: usize,
    control: &DigitalLoop,
) -> Result<LoopRecord> {
    check_positive("sample time", ts)?;
    check_positive("a2", ode.a2)?;
    check_positive(
        "controller.derivative_filter_hz",
        control.pid.derivative_filter_hz,
    )?;
    check_non_negative("sensor_noise_std", control.sensor_noise_std)?;
    if steps == 0 {
        return Err(SimError::ZeroSteps);
    }
    let table = ReferenceTable::new(multisine, ts)?;
    let noise = Normal::new(0.0, control.sensor_noise_std).map_err(|_| SimError::Invalid {
        what: "sensor_noise_std",
        value: control.sensor_noise_std,
        reason: "not a valid standard deviation",
    })?;
    let mut rng = ChaCha8Rng::seed_from_u64(control.seed);
    let pid = control.pid;
    let mut law = PidLaw::new(
        [pid.kp, pid.ki, pid.kd],
        pid.derivative_filter_hz,
        ts,
        control.delay_samples,
        PidStart {
            integral: 0.0,
            command: 0.0,
            previous_error: Some(0.0),
        },
    );
    let mut state = Vector2::zeros();
    let mut record = LoopRecord {
        r: Vec::with_capacity(n),
        u: Vec::with_capacity(n),
        y: Vec::with_capacity(n),
        y_clean: Vec::with_capacity(n),
    };
    for k in 0..n {
        let t = k as f64 * ts;
        let measured = state[0] + noise.sample(&mut rng);
        let r = table.at(t).0;
        let held = law.step(r - measured);
        record.r.push(r);
        record.u.push(held);
        record.y.push(measured);
        record.y_clean.push(state[0]);
        let plant = HeldLtv {
            ode,
            start_s: t,
            input: held,
        };
        state = hold_interval(plant, state, ts, ts / steps as f64, t)?;
    }
    Ok(record)
}
