//! Identify along one scheduling trajectory, predict along another: the LTV estimate, its
//! LPV fit `a0 = g(p)`, and the LTV model `g(p(t))` of a new record simulated against that
//! record's measured output (`docs/method.md`, "The LPV model").
//! Run: `cargo run --release --example lpv_predict`.

use std::f64::consts::PI;

use ltvid::analysis::{Boundary, Simulator, fit_fourier, fit_on_band};
use ltvid::estimator::{Coefficient, LtvEstimator};
use ltvid::signals::MultisineSpec;
use ltvid::sim::{GeneralLtv, simulate_general_ltv};

/// The system: `10 y'' + y' + a0(p) y = u` with `a0(p) = 50 + 30 cos p`, excited by a
/// multisine of realisation `seed`, while the scheduling variable follows `p(t)`.
fn record(
    p: &(dyn Fn(f64) -> f64 + Sync),
    seed: u64,
    (n, ts): (usize, f64),
) -> Result<(Vec<f64>, Vec<f64>), Box<dyn std::error::Error>> {
    let mut spec = MultisineSpec::new(100.0, [0.02, 4.0], 1.0);
    spec.lines = Some(150);
    spec.sample_rate_hz = 40.0;
    spec.seed = seed;
    let ode = GeneralLtv {
        a: vec![
            Box::new(|t| 50.0 + 30.0 * p(t).cos()),
            Box::new(|_| 1.0),
            Box::new(|_| 10.0),
        ],
        b: vec![Box::new(|_| 1.0)],
    };
    Ok(simulate_general_ltv(&ode, &spec.design()?, n, ts, 4)?)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (n, ts) = (8000, 0.05);
    let time = |k: usize| k as f64 * ts;
    let estimator = LtvEstimator::builder()
        .orders(2, 0)
        .varying([Coefficient::a(0)])
        .band_hz(0.02, 4.0)
        .build()?;

    // 1. Identify along a ramp over one turn, and fit a0 against p by a Fourier series.
    let ramp = |t: f64| -PI + 2.0 * PI * t / 400.0;
    let (u, y) = record(&ramp, 1, (n, ts))?;
    let estimate = estimator.fit(&u, &y, ts)?;
    let (mut p, mut a0) = (Vec::new(), Vec::new());
    for k in (0..n).step_by(20) {
        p.push(ramp(time(k)));
        a0.push(estimate.coefficient(Coefficient::a(0), time(k))?);
    }
    let g = fit_fourier(&p, &a0, 4)?;
    println!("g(p) = a0 against p: {} harmonics", g.order);

    // 2. Another record: p(t) = 1 + 0.8 sin(2 pi t / 300), another multisine.
    let sine = |t: f64| 1.0 + 0.8 * (2.0 * PI * t / 300.0).sin();
    let (u2, y2) = record(&sine, 2, (n, ts))?;

    // 3. The LTV model g(p(t)) on that record, simulated against its measured output.
    let predicted: Vec<f64> = (0..n).map(|k| g.eval(sine(time(k)))).collect();
    let (a1, a2) = (
        estimate.coefficient(Coefficient::a(1), 0.0)?,
        estimate.coefficient(Coefficient::a(2), 0.0)?,
    );
    let model = estimator.prescribed(
        (&u2, &y2, ts),
        &[
            (Coefficient::a(0), &predicted),
            (Coefficient::a(1), &[a1]),
            (Coefficient::a(2), &[a2]),
        ],
    )?;
    let simulation = Simulator::new(&model.estimate)?.simulate(&u2, Boundary::FitOn(&y2))?;
    let fit = fit_on_band(&model.estimate, &y2, &simulation)?;
    let worst = (0..n)
        .map(|k| (predicted[k] - (50.0 + 30.0 * sine(time(k)).cos())).abs())
        .fold(0.0, f64::max);
    println!("predicted a0 along the new p(t): worst error {worst:.3} (of 80)");
    println!("fit of the prediction on the new record: {fit:.4}");
    Ok(())
}
