//! Estimate an LTV model from two vectors: the README's library example (a test checks
//! that the README shows this file). Run: `cargo run --release --example from_vectors`.

use ltvid::estimator::{Coefficient, LtvEstimator};
use ltvid::signals::MultisineSpec;
use ltvid::sim::{GeneralLtv, simulate_general_ltv};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // Your measured input and output, sampled every `ts` seconds. Here: 400 s at 20 Hz of
    // `10 y'' + y' + a0(t) y = u` with a0 sweeping slowly, excited by a multisine.
    let (n, ts) = (8000, 0.05);
    let a0 = |t: f64| 50.0 + 30.0 * (2.0 * std::f64::consts::PI * t / 400.0).cos();
    let mut spec = MultisineSpec::new(100.0, [0.02, 4.0], 1.0);
    spec.lines = Some(150);
    spec.sample_rate_hz = 40.0;
    let ode = GeneralLtv {
        a: vec![Box::new(a0), Box::new(|_| 1.0), Box::new(|_| 10.0)],
        b: vec![Box::new(|_| 1.0)],
    };
    let (u, y): (Vec<f64>, Vec<f64>) = simulate_general_ltv(&ode, &spec.design()?, n, ts, 4)?;

    // The model: a2 y'' + a1 y' + a0(t) y = u (b0 = 1 fixed), on the excited band.
    let estimate = LtvEstimator::builder()
        .orders(2, 0)
        .varying([Coefficient::a(0)])
        .band_hz(0.02, 4.0)
        .build()?
        .fit(&u, &y, ts)?;
    println!(
        "a2 = {:.4} +- {:.1e}",
        estimate.coefficient(Coefficient::a(2), 0.0)?,
        estimate.coefficient_std(Coefficient::a(2), 0.0)?
    );
    for t in [100.0, 200.0, 300.0] {
        let (value, std) = (
            estimate.coefficient(Coefficient::a(0), t)?,
            estimate.coefficient_std(Coefficient::a(0), t)?,
        );
        println!("a0({t} s) = {value:.3} +- {std:.3} (truth {:.3})", a0(t));
    }
    let poles = ltvid::analysis::frozen_poles(&estimate, &[200.0])?;
    for branch in &poles.branches {
        println!("frozen pole at 200 s: {:.4}", branch[0]);
    }
    Ok(())
}
