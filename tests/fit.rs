//! The fit is stable: a tiny change of the band or of the record does not move it by more
//! than its printed digit. Through the loop's controller the simulation is well-conditioned
//! where the open-loop one is not (a0 crossing zero: a frozen integrator).

use crate::common;

use crate::common::root;
use ltvid::pipeline::{ExperimentConfig, RunOutput, run_experiment};

fn pendulum(edit: impl Fn(&mut ExperimentConfig)) -> RunOutput {
    let mut config = ExperimentConfig::read(&root().join("configs/pendulum.toml")).unwrap();
    config.analysis.figures = false;
    config.analysis.validation = false;
    edit(&mut config);
    run_experiment(&config, &mut |_| {}).unwrap()
}

#[test]
fn a_tiny_change_of_the_band_or_the_record_leaves_the_fit_to_its_printed_digit() {
    let base = pendulum(|_| {});
    // The shipped pendulum's gaps between lines hold its modulation only, up to 95 times the
    // same place in the neighbouring gaps, under the tones' threshold of 1000.
    assert!(base.tones.is_empty(), "{:?}", base.tones);
    let band = pendulum(|c| c.estimator.band_hz[0] = 0.0101);
    let shorter = pendulum(|c| {
        if let Some(ltvid::sim::Experiment::Pendulum(p)) = c.simulate.as_mut() {
            p.duration_s = 399.0;
        }
    });
    let fit = |run: &RunOutput| run.fit_estimation.unwrap();
    println!(
        "fit {:.5}, band edge 0.0101 Hz {:.5}, 399 s {:.5}; open loop {:.3} / {:.3} / {:.3}",
        fit(&base),
        fit(&band),
        fit(&shorter),
        base.fit_open_loop.unwrap(),
        band.fit_open_loop.unwrap(),
        shorter.fit_open_loop.unwrap()
    );
    // The report prints 4 digits: the change stays within half a unit of the last.
    for other in [&band, &shorter] {
        assert!(
            (fit(other) - fit(&base)).abs() < 5e-4,
            "{} vs {}",
            fit(other),
            fit(&base)
        );
    }
    // The coefficients' error is 0.3 %: the fit says the model is good.
    assert!(fit(&base) > 0.95, "{}", fit(&base));
    assert!(!common::codes(&base).contains(&"poor_fit"));
    // The open-loop simulation of the same estimate moves by 0.43 (the
    // reason for the closed loop: where a0 = 0 the open-loop output is 1 / A times the
    // equation error).
    assert!((band.fit_open_loop.unwrap() - base.fit_open_loop.unwrap()).abs() > 0.2);
}
