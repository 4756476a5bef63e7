//! Data generators for the estimator's tests: exact LTV ODEs (`ltvid_sim::ltv`).
#![allow(dead_code)]

use std::f64::consts::PI;

use ltvid_signals::{LineSelection, Multisine, MultisineSpec, PhaseMethod};
use ltvid_sim::{DigitalLoop, DigitalPid, LoopRecord, simulate_ltv_digital};
pub use ltvid_sim::{LtvOde, simulate_ltv};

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

/// Simulate from rest; `(u, y)`.
pub fn simulate(
    ode: LtvOde<'_>,
    ms: &Multisine,
    n: usize,
    ts: f64,
    steps: usize,
) -> (Vec<f64>, Vec<f64>) {
    simulate_ltv(&ode, ms, n, ts, steps).unwrap()
}

/// Sample time and length of [`open_loop_record`].
pub const OPEN_LOOP_TS: f64 = 0.02;
/// See [`OPEN_LOOP_TS`].
pub const OPEN_LOOP_N: usize = 5000;

/// The true `a0(t)` of [`open_loop_record`].
pub fn open_loop_a0(t: f64) -> f64 {
    100.0 + 30.0 * (2.0 * PI * t / 80.0).cos()
}

/// `y'' + 2 y' + a0(t) y = u` in open loop, 100 s of every line of [0.05, 10] Hz (seed 21),
/// sampled at 50 Hz for 100 s: the record of the noise tests (`noise.rs`, `iwls.rs`).
pub fn open_loop_record() -> (Vec<f64>, Vec<f64>) {
    let ms = multisine(100.0, [0.05, 10.0], 1.0, LineSelection::All, None, 21);
    let a1 = |_t: f64| 2.0;
    simulate(
        LtvOde {
            a2: 1.0,
            a1: &a1,
            a0: &open_loop_a0,
            pid: None,
        },
        &ms,
        OPEN_LOOP_N,
        OPEN_LOOP_TS,
        8,
    )
}

/// The paper-like closed loop's multisine: 150 random lines in [0.01, 4] Hz, period 100 s,
/// RMS pi/50.
pub fn closed_loop_multisine(seed: u64) -> Multisine {
    multisine(
        100.0,
        [0.01, 4.0],
        PI / 50.0,
        LineSelection::Random,
        Some(150),
        seed,
    )
}

/// The paper-like exact LTV closed loop: a2 = 10, a1 = 1, a0 = 98.1 cos(2 pi t/400 - 3 pi/4),
/// PID 300/20/10, [`closed_loop_multisine`]; 400 s at 100 Hz.
pub fn closed_loop_record(seed: u64) -> (Vec<f64>, Vec<f64>, f64) {
    let ms = closed_loop_multisine(seed);
    let ts = 0.01;
    let a1 = |_t: f64| 1.0;
    let a0 = |t: f64| closed_loop_a0(t);
    let (u, y) = simulate(
        LtvOde {
            a2: 10.0,
            a1: &a1,
            a0: &a0,
            pid: Some([300.0, 20.0, 10.0]),
        },
        &ms,
        40_000,
        ts,
        4,
    );
    (u, y, ts)
}

pub fn closed_loop_a0(t: f64) -> f64 {
    98.1 * (2.0 * PI * t / 400.0 - 0.75 * PI).cos()
}

/// The closed loop's digital PID: 300/20/10 with a 20 Hz derivative filter.
pub fn digital_pid() -> DigitalPid {
    DigitalPid {
        kp: 300.0,
        ki: 20.0,
        kd: 10.0,
        derivative_filter_hz: 20.0,
    }
}

/// The same plant under [`digital_pid`] with one sample of delay and a held force, white
/// sensor noise of std `noise_std` fed back (`ltvid_sim::simulate_ltv_digital`), multisine
/// seed 3; `n` samples at 100 Hz, 4 RK4 steps per sample.
pub fn digital_closed_loop_record(n: usize, noise_std: f64, seed: u64) -> LoopRecord {
    let a1 = |_t: f64| 1.0;
    let ode = LtvOde {
        a2: 10.0,
        a1: &a1,
        a0: &closed_loop_a0,
        pid: None,
    };
    let control = DigitalLoop {
        pid: digital_pid(),
        delay_samples: 1,
        sensor_noise_std: noise_std,
        seed,
    };
    simulate_ltv_digital(&ode, &closed_loop_multisine(3), n, 0.01, 4, &control).unwrap()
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

/// Detrend `u` and `y` of a simulated record with `terms` (co)sines below `lowest_hz`.
pub fn detrended(rec: &ltvid_sim::Record, terms: usize, lowest_hz: f64) -> (Vec<f64>, Vec<f64>) {
    let d = |x: &[f64]| {
        ltvid_signals::detrend(
            x,
            rec.ts,
            ltvid_signals::TrendTerms::Fixed(terms),
            Some(lowest_hz),
        )
        .unwrap()
        .detrended
    };
    (d(&rec.u), d(&rec.y))
}
