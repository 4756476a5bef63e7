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

use nalgebra::Vector3;
use ode_solvers::{Rk4, System};

use ltvid_signals::Multisine;

use crate::error::{Result, SimError, check_positive};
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
