//! Exact LTV ODEs of any orders, in open loop, for testing every model structure the
//! estimator accepts against a prescribed truth:
//!
//! ```text
//! sum_{n=0}^{na} a_n(t) y^(n)(t) = sum_{m=0}^{nb} b_m(t) u^(m)(t),
//! ```
//!
//! with `u` a multisine whose derivatives are evaluated in closed form
//! (`u^(m) = sum_l A_l w_l^m cos(w_l t + phi_l + m pi/2)`), so the right-hand side is exact
//! whatever `nb`. The state `(y, y', ..., y^(na-1))` starts at rest at `t = 0` (the record
//! holds a transient) and is integrated by the fixed-step RK4 of `ode_solvers`.

use nalgebra::DVector;
use ode_solvers::{Rk4, System};

use ltvid_signals::Multisine;

use crate::error::{Result, SimError, check_positive};

/// A time-varying coefficient `t -> c(t)`.
pub type CoefficientFn<'a> = Box<dyn Fn(f64) -> f64 + Sync + 'a>;

/// The coefficients `a_0..=a_na` and `b_0..=b_nb` (ascending orders) of the ODE.
pub struct GeneralLtv<'a> {
    /// Output coefficients, `a[n]` multiplies `y^(n)`; `a[na]` must not vanish.
    pub a: Vec<CoefficientFn<'a>>,
    /// Input coefficients, `b[m]` multiplies `u^(m)`.
    pub b: Vec<CoefficientFn<'a>>,
}

struct Right<'a> {
    ode: &'a GeneralLtv<'a>,
    multisine: &'a Multisine,
}

impl Right<'_> {
    /// `sum_m b_m(t) u^(m)(t)`.
    fn forcing(&self, t: f64) -> f64 {
        self.ode
            .b
            .iter()
            .enumerate()
            .map(|(m, b)| b(t) * self.multisine.derivative_of_order(m, t))
            .sum()
    }
}

impl System<f64, DVector<f64>> for Right<'_> {
    fn system(&self, t: f64, s: &DVector<f64>, ds: &mut DVector<f64>) {
        let na = self.ode.a.len() - 1;
        for n in 0..na - 1 {
            ds[n] = s[n + 1];
        }
        let lower: f64 = (0..na).map(|n| (self.ode.a[n])(t) * s[n]).sum();
        ds[na - 1] = (self.forcing(t) - lower) / (self.ode.a[na])(t);
    }
}

/// Simulate `ode` driven by `multisine` from rest over `n` samples at `ts`, with `steps`
/// RK4 steps per sample. Returns `(u, y)` at the samples.
pub fn simulate_general_ltv(
    ode: &GeneralLtv<'_>,
    multisine: &Multisine,
    n: usize,
    ts: f64,
    steps: usize,
) -> Result<(Vec<f64>, Vec<f64>)> {
    check_positive("sample time", ts)?;
    if ode.a.len() < 2 {
        return Err(SimError::Invalid {
            what: "general LTV output order",
            value: ode.a.len() as f64 - 1.0,
            reason: "the output order must be at least 1",
        });
    }
    if steps == 0 {
        return Err(SimError::ZeroSteps);
    }
    crate::error::check_size("the record (samples)", n as f64, crate::error::MAX_SAMPLES)?;
    crate::reference::check_nyquist(multisine, ts)?;
    let leading = (ode.a[ode.a.len() - 1])(0.0);
    if !(leading.is_finite() && leading != 0.0) {
        return Err(SimError::Invalid {
            what: "leading output coefficient a_na(0)",
            value: leading,
            reason: "must be finite and non-zero",
        });
    }
    let na = ode.a.len() - 1;
    let h = ts / steps as f64;
    let mut rk = Rk4::new(
        Right { ode, multisine },
        0.0,
        DVector::zeros(na),
        n.saturating_sub(1) as f64 * ts,
        h,
    );
    rk.integrate()
        .map_err(|_| SimError::Diverged { t_s: 0.0 })?;
    let states = rk.y_out();
    if states.len() < n.saturating_sub(1) * steps + 1 {
        return Err(SimError::Diverged {
            t_s: states.len() as f64 * h,
        });
    }
    let mut u = Vec::with_capacity(n);
    let mut y = Vec::with_capacity(n);
    for i in 0..n {
        let s = &states[i * steps];
        if !s.iter().all(|v| v.is_finite()) {
            return Err(SimError::Diverged { t_s: i as f64 * ts });
        }
        u.push(multisine.value(i as f64 * ts));
        y.push(s[0]);
    }
    Ok((u, y))
}
