//! Data generators for the estimator's tests: exact LTV ODEs integrated by a fine RK4.
#![allow(dead_code)]

use std::f64::consts::PI;

use ltvid_signals::{LineSelection, Multisine, MultisineSpec, PhaseMethod};
use nalgebra::Vector3;
use ode_solvers::{Rk4, System};

/// A multisine tabulated on the RK4 half-step grid (exact there).
pub struct Table {
    values: Vec<f64>,
    slopes: Vec<f64>,
    spacing: f64,
}

impl Table {
    pub fn new(ms: &Multisine, spacing: f64) -> Self {
        let per = (ms.period_s() / spacing).round() as usize;
        let (values, slopes) = ms.tabulate_period(per);
        Self {
            values,
            slopes,
            spacing,
        }
    }
    pub fn at(&self, t: f64) -> (f64, f64) {
        let j = (t / self.spacing).round() as i64;
        let i = j.rem_euclid(self.values.len() as i64) as usize;
        (self.values[i], self.slopes[i])
    }
}

pub fn multisine(
    period_s: f64,
    band: [f64; 2],
    rms: f64,
    selection: LineSelection,
    count: Option<usize>,
    seed: u64,
) -> Multisine {
    let mut spec = MultisineSpec::new(period_s, band, rms);
    spec.selection = selection;
    spec.lines = count;
    spec.phases = PhaseMethod::Random;
    spec.seed = seed;
    spec.sample_rate_hz = 4.0 * band[1].max(10.0);
    spec.design().unwrap()
}

/// `a2 y'' + a1(t) y' + a0(t) y = u`, with `u` either the multisine (open loop) or a PID
/// `u = P e + I int e + D e'` on `e = r - y` with `r` the multisine (closed loop).
pub struct Ltv<'a> {
    pub a2: f64,
    pub a1: &'a (dyn Fn(f64) -> f64 + Sync),
    pub a0: &'a (dyn Fn(f64) -> f64 + Sync),
    pub pid: Option<[f64; 3]>,
    pub table: &'a Table,
}

impl Ltv<'_> {
    fn input(&self, t: f64, s: &Vector3<f64>) -> f64 {
        let (r, rd) = self.table.at(t);
        match self.pid {
            None => r,
            Some([p, i, d]) => p * (r - s[0]) + i * s[2] + d * (rd - s[1]),
        }
    }
}

impl System<f64, Vector3<f64>> for Ltv<'_> {
    fn system(&self, t: f64, s: &Vector3<f64>, ds: &mut Vector3<f64>) {
        let u = self.input(t, s);
        ds[0] = s[1];
        ds[1] = (u - (self.a1)(t) * s[1] - (self.a0)(t) * s[0]) / self.a2;
        ds[2] = self.table.at(t).0 - s[0];
    }
}

/// Simulate from rest over `n` samples at `ts` with `steps` RK4 steps per sample;
/// returns `(u, y)` at the samples.
pub fn simulate(system: Ltv<'_>, n: usize, ts: f64, steps: usize) -> (Vec<f64>, Vec<f64>) {
    let h = ts / steps as f64;
    let end = (n - 1) as f64 * ts;
    let table = system.table;
    let (a2, a1, a0, pid) = (system.a2, system.a1, system.a0, system.pid);
    let mut rk = Rk4::new(system, 0.0, Vector3::zeros(), end, h);
    rk.integrate().unwrap();
    let states = rk.y_out();
    let replay = Ltv {
        a2,
        a1,
        a0,
        pid,
        table,
    };
    let mut u = Vec::with_capacity(n);
    let mut y = Vec::with_capacity(n);
    for i in 0..n {
        let s = &states[i * steps];
        u.push(replay.input(i as f64 * ts, s));
        y.push(s[0]);
    }
    (u, y)
}

/// The paper-like exact LTV closed loop: a2 = 10, a1 = 1, a0 = 98.1 cos(2 pi t/400 - 3 pi/4),
/// PID 300/20/10, 150 random lines in [0.01, 4] Hz, period 100 s, RMS pi/50; 400 s at 100 Hz.
pub fn closed_loop_record(seed: u64) -> (Vec<f64>, Vec<f64>, f64) {
    let ms = multisine(
        100.0,
        [0.01, 4.0],
        PI / 50.0,
        LineSelection::Random,
        Some(150),
        seed,
    );
    let ts = 0.01;
    let steps = 4;
    let table = Table::new(&ms, ts / steps as f64 / 2.0);
    let a1 = |_t: f64| 1.0;
    let a0 = |t: f64| closed_loop_a0(t);
    let (u, y) = simulate(
        Ltv {
            a2: 10.0,
            a1: &a1,
            a0: &a0,
            pid: Some([300.0, 20.0, 10.0]),
            table: &table,
        },
        40_000,
        ts,
        steps,
    );
    (u, y, ts)
}

pub fn closed_loop_a0(t: f64) -> f64 {
    98.1 * (2.0 * PI * t / 400.0 - 0.75 * PI).cos()
}

/// Relative RMS error of `estimate(t)` against `truth(t)` over the middle 80 % of a record
/// of `n` samples at `ts`, relative to `scale`.
pub fn middle_rms(
    n: usize,
    ts: f64,
    scale: f64,
    estimate: impl Fn(f64) -> f64,
    truth: impl Fn(f64) -> f64,
) -> f64 {
    let (lo, hi) = (n / 10, n - n / 10);
    let se: f64 = (lo..hi)
        .step_by(10)
        .map(|i| {
            let t = i as f64 * ts;
            (estimate(t) - truth(t)).powi(2)
        })
        .sum();
    (se / (lo..hi).step_by(10).count() as f64).sqrt() / scale
}
