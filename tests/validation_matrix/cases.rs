//! The corruptions of the validation matrix: what a logger, a sensor, a wiring mistake or a
//! wrong setting does to a closed-loop record, each at a strength chosen by [`Level`].

use ltvid::estimator::{Controller, Intersample};
use ltvid::pipeline::ExperimentConfig;
use ltvid::pipeline::config::{AutoOr, ControllerConfig, IntersampleSetting};
use rand::SeedableRng;
use rand_distr::Distribution;

/// Which strength of each corruption: the CI test's, or the full matrix's two
/// (docs/benchmarks.md), none of them the CI test's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Level {
    Test,
    Weak,
    Strong,
}

impl Level {
    fn pick(self, [test, weak, strong]: [f64; 3]) -> f64 {
        match self {
            Level::Test => test,
            Level::Weak => weak,
            Level::Strong => strong,
        }
    }
}

/// A setting changed on the experiment (a wrong setting, not wrong data).
pub(crate) type Edit = Box<dyn Fn(&mut ExperimentConfig) + Send + Sync>;

/// One record of the matrix: `u`, `y`, `r`, the time step of the CSV's time column (a
/// wrong one for a wrong sample time) and a setting changed, if any.
pub(crate) struct Case {
    pub(crate) name: String,
    pub(crate) u: Vec<f64>,
    pub(crate) y: Vec<f64>,
    pub(crate) r: Vec<f64>,
    pub(crate) ts: f64,
    pub(crate) edit: Option<Edit>,
}

/// `y` through a second-order sensor of natural frequency `f_hz` and damping `zeta`, unit
/// gain at DC (semi-implicit Euler on 20 sub-steps per sample).
fn sensor(y: &[f64], ts: f64, f_hz: f64, zeta: f64) -> Vec<f64> {
    let w = 2.0 * std::f64::consts::PI * f_hz;
    let (mut x, mut v, h) = (y[0], 0.0, ts / 20.0);
    y.iter()
        .map(|target| {
            for _ in 0..20 {
                v += h * (w * w * (target - x) - 2.0 * zeta * w * v);
                x += h * v;
            }
            x
        })
        .collect()
}

/// The RMS of a signal's small signal: its sample-to-sample differences' RMS over the
/// band's top, a scale for spikes and noise.
fn small_signal_rms(x: &[f64], ts: f64, f_max: f64) -> f64 {
    let d = (x.windows(2).map(|w| (w[1] - w[0]).powi(2)).sum::<f64>() / x.len() as f64).sqrt();
    d / (2.0 * std::f64::consts::PI * f_max * ts)
}

/// `x` delayed by `s` samples (fractional: linear between samples), held at the ends.
fn shift(x: &[f64], s: f64) -> Vec<f64> {
    let n = x.len() as i64;
    let at = |i: i64| x[i.clamp(0, n - 1) as usize];
    let (whole, part) = (s.floor() as i64, s - s.floor());
    (0..n)
        .map(|i| (1.0 - part) * at(i - whole) + part * at(i - whole - 1))
        .collect()
}

fn hold(x: &[f64], m: usize) -> Vec<f64> {
    (0..x.len()).map(|i| x[i - i % m]).collect()
}

/// The corrupted versions of a record `(u, y, r, ts)` at `level` (the clean one first; `r`
/// is the reference of a loop, or the scheduling column of an open-loop record); `seed`
/// draws the noise.
pub(crate) fn corruptions(
    (u, y, r, ts): (&Vec<f64>, &Vec<f64>, &Vec<f64>, f64),
    f_max: f64,
    level: Level,
    seed: u64,
) -> Vec<Case> {
    let n = y.len();
    let scale = small_signal_rms(y, ts, f_max);
    let u_scale = small_signal_rms(u, ts, f_max);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(18 + seed);
    let mut gaussian = |x: &[f64], sd: f64| -> Vec<f64> {
        let normal = rand_distr::Normal::new(0.0, sd).unwrap();
        x.iter().map(|v| v + normal.sample(&mut rng)).collect()
    };
    let db = |snr: f64| 10f64.powf(-snr / 20.0);
    let mut cases = Vec::new();
    let mut data = |name: String, u: Vec<f64>, y: Vec<f64>, r: Vec<f64>| {
        cases.push(Case {
            name,
            u,
            y,
            r,
            ts,
            edit: None,
        });
    };
    data("clean".into(), u.clone(), y.clone(), r.clone());
    let k = level.pick([1.0, 0.5, 2.0]);
    data(
        format!("y {k} samples behind"),
        u.clone(),
        shift(y, k),
        r.clone(),
    );
    let k = level.pick([2.0, 1.0, 5.0]);
    data(
        format!("y {k} samples ahead"),
        u.clone(),
        shift(y, -k),
        r.clone(),
    );
    let m = level.pick([2.0, 3.0, 4.0]) as usize;
    data(
        format!("u held over {m} samples"),
        hold(u, m),
        y.clone(),
        r.clone(),
    );
    let snr = level.pick([20.0, 30.0, 15.0]);
    let noisy = gaussian(y, scale * db(snr));
    data(
        format!("u held over 2, {snr} dB output noise"),
        hold(u, 2),
        noisy,
        r.clone(),
    );
    let ratio = level.pick([0.2, 0.5, 0.3]);
    let resonant = sensor(y, ts, ratio * f_max, 0.05);
    data(
        format!("sensor resonance at {ratio} f_max"),
        u.clone(),
        resonant,
        r.clone(),
    );
    let ratio = level.pick([1.0, 2.0, 0.7]);
    let low_pass = sensor(y, ts, ratio * f_max, 0.7);
    data(
        format!("sensor low-pass at {ratio} f_max"),
        u.clone(),
        low_pass,
        r.clone(),
    );
    let count = level.pick([1.0, 2.0, 5.0]) as usize;
    let mut spiky = y.clone();
    (0..count).for_each(|j| spiky[n * (j + 1) / (count + 1)] += 30.0 * scale);
    data(
        format!("{count} spike(s) in y"),
        u.clone(),
        spiky,
        r.clone(),
    );
    let mut spiky = u.clone();
    (0..count).for_each(|j| spiky[n * (j + 1) / (count + 2)] += 30.0 * u_scale);
    data(
        format!("{count} spike(s) in u"),
        spiky,
        y.clone(),
        r.clone(),
    );
    let every = level.pick([100.0, 1000.0, 50.0]) as usize;
    let keep: Vec<usize> = (0..n).filter(|i| i % every != every / 2).collect();
    let pick = |x: &[f64]| -> Vec<f64> { keep.iter().map(|i| x[*i]).collect() };
    data(
        format!("1 in {every} samples dropped"),
        pick(u),
        pick(y),
        pick(r),
    );
    let snr = level.pick([10.0, 20.0, 0.0]);
    data(
        format!("{snr} dB output noise"),
        u.clone(),
        gaussian(y, scale * db(snr)),
        r.clone(),
    );
    let snr = level.pick([10.0, 20.0, 0.0]);
    data(
        format!("{snr} dB input noise"),
        gaussian(u, u_scale * db(snr)),
        y.clone(),
        r.clone(),
    );
    let snr = level.pick([10.0, 20.0, 0.0]);
    let steps = gaussian(&vec![0.0; n], scale * db(snr) / (n as f64).sqrt() * 10.0);
    let walk: Vec<f64> = steps
        .iter()
        .scan(0.0, |s, v| {
            *s += v;
            Some(*s)
        })
        .collect();
    let wandering = y.iter().zip(&walk).map(|(a, b)| a + b).collect();
    data(
        format!("random walk on y, {snr} dB"),
        u.clone(),
        wandering,
        r.clone(),
    );
    let size = level.pick([3.0, 1.0, 10.0]);
    let mut step = y.clone();
    step.iter_mut().skip(n / 2).for_each(|v| *v += size * scale);
    data(format!("a step of {size} in y"), u.clone(), step, r.clone());
    let size = level.pick([3.0, 1.0, 10.0]);
    let drift = (0..n)
        .map(|i| y[i] + size * scale * i as f64 / n as f64)
        .collect();
    data(
        format!("a drift of {size} in y"),
        u.clone(),
        drift,
        r.clone(),
    );
    let offset = level.pick([10.0, 3.0, 100.0]);
    let raised = y.iter().map(|v| v + offset * scale).collect();
    data(
        format!("y offset by {offset}"),
        u.clone(),
        raised,
        r.clone(),
    );
    data(
        "u's sign flipped".into(),
        u.iter().map(|v| -v).collect(),
        y.clone(),
        r.clone(),
    );
    let gain = level.pick([2.0, 1.2, 0.5]);
    data(
        format!("u times {gain}"),
        u.iter().map(|v| v * gain).collect(),
        y.clone(),
        r.clone(),
    );
    let gain = level.pick([2.0, 1.2, 0.5]);
    data(
        format!("y times {gain}"),
        u.clone(),
        y.iter().map(|v| v * gain).collect(),
        r.clone(),
    );
    let step = level.pick([0.5, 0.2, 1.0]) * scale;
    let quantised = y.iter().map(|v| (v / step).round() * step).collect();
    data(
        format!("y quantised to {:.2} of its small signal", step / scale),
        u.clone(),
        quantised,
        r.clone(),
    );
    let share = level.pick([0.5, 0.8, 0.3]);
    let mean = u.iter().sum::<f64>() / n as f64;
    let reach = u.iter().map(|v| (v - mean).abs()).fold(0.0, f64::max) * share;
    let clipped = u
        .iter()
        .map(|v| v.clamp(mean - reach, mean + reach))
        .collect();
    data(
        format!("u clipped at {share} of its reach"),
        clipped,
        y.clone(),
        r.clone(),
    );
    let k = level.pick([2.0, 1.0, 5.0]);
    data(
        format!("r {k} samples behind"),
        u.clone(),
        y.clone(),
        shift(r, k),
    );
    data("u and y swapped".into(), y.clone(), u.clone(), r.clone());
    let flat = vec![r.iter().sum::<f64>() / n as f64; n];
    data(
        "r flat (the reference's column lost)".into(),
        u.clone(),
        y.clone(),
        flat,
    );
    let seconds = level.pick([2.0, 0.5, 5.0]);
    let (from, len) = (n / 3, ((seconds / ts) as usize).max(1));
    let mut frozen = y.clone();
    (from..(from + len).min(n)).for_each(|i| frozen[i] = y[from]);
    data(
        format!("y frozen for {seconds} s"),
        u.clone(),
        frozen,
        r.clone(),
    );
    let width = level.pick([3.0, 2.0, 8.0]) as usize;
    let averaged = (0..n)
        .map(|i| {
            y[i.saturating_sub(width - 1)..=i].iter().sum::<f64>() / (i.min(width - 1) + 1) as f64
        })
        .collect();
    data(
        format!("y averaged over {width} samples"),
        u.clone(),
        averaged,
        r.clone(),
    );
    let count = level.pick([3.0, 1.0, 10.0]) as usize;
    let mut zeroed = y.clone();
    (0..count).for_each(|j| zeroed[n * (2 * j + 1) / (2 * count + 1)] = 0.0);
    data(
        format!("{count} sample(s) of y read as 0"),
        u.clone(),
        zeroed,
        r.clone(),
    );
    let factor = level.pick([2.0, 1.1, 0.5]);
    cases.push(Case {
        name: format!("the time column {factor} times too long"),
        u: u.clone(),
        y: y.clone(),
        r: r.clone(),
        ts: ts * factor,
        edit: None,
    });
    settings(&mut cases, (u, y, r, ts), level);
    cases
}

/// The wrong settings, each on the clean record.
fn settings(cases: &mut Vec<Case>, (u, y, r, ts): (&[f64], &[f64], &[f64], f64), level: Level) {
    let mut setting = |name: String, edit: Edit| {
        cases.push(Case {
            name,
            u: u.to_vec(),
            y: y.to_vec(),
            r: r.to_vec(),
            ts,
            edit: Some(edit),
        });
    };
    setting(
        "every coefficient declared constant".into(),
        Box::new(|c| c.model.varying.clear()),
    );
    let factor = level.pick([1e4, 100.0, 1e6]);
    setting(
        format!("length scale {factor} times the shipped"),
        Box::new(move |c| {
            if let AutoOr::Value(l) = &mut c.estimator.length_scale_s {
                *l *= factor;
            }
        }),
    );
    let factor = level.pick([1.5, 1.2, 2.0]);
    setting(
        format!("the controller's p given {factor} times too large"),
        Box::new(move |c| {
            if let Some(ControllerConfig::Given(
                Controller::ContinuousPid { p, .. } | Controller::DigitalPid { p, .. },
            )) = c.data.as_mut().and_then(|d| d.controller.as_mut())
            {
                *p *= factor;
            }
        }),
    );
    setting(
        "the other input intersample declared".into(),
        Box::new(|c| {
            let other = match c.estimator.input_intersample {
                IntersampleSetting::Given(Intersample::Zoh) => Intersample::BandLimited,
                _ => Intersample::Zoh,
            };
            c.estimator.input_intersample = IntersampleSetting::Given(other);
        }),
    );
}
