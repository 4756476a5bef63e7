//! Sizes bounded before the work: a record whose estimated peak memory is above the limit
//! is refused at once, naming the number and the limit.

use crate::common;

use crate::common::root;
use ltvid::estimator::Coefficient;
use ltvid::pipeline::ExperimentConfig;

#[test]
fn a_record_too_large_for_memory_is_refused_before_it_is_simulated() {
    // The pendulum for 10^5 s at 100 Hz: 10^7 samples, 4e5 bins, a basis of ~1 650
    // functions at l = 80 s: ~50 GiB of regressor columns.
    let mut config = ExperimentConfig::read(&root().join("configs/pendulum.toml")).unwrap();
    if let Some(ltvid::sim::Experiment::Pendulum(p)) = config.simulate.as_mut() {
        p.duration_s = 99_800.0;
    }
    let start = std::time::Instant::now();
    let err = ltvid::pipeline::run_experiment(&config, &mut |_| {})
        .err()
        .unwrap()
        .to_string();
    assert!(
        start.elapsed().as_secs_f64() < 5.0,
        "refused at once, not after the simulation ({:?})",
        start.elapsed()
    );
    assert!(
        err.starts_with("the record (9980000 samples, 398203 bins in the band, up to ")
            && err.contains("GiB of memory, above the limit 4 GiB"),
        "{err}"
    );
}

#[test]
fn the_problem_size_known_before_the_fit_is_the_fits_own() {
    // The independent truth: the sizes the fit itself reports in its diagnostics.
    let rows = common::example_rows();
    let u: Vec<f64> = rows.iter().map(|r| r[1]).collect();
    let y: Vec<f64> = rows.iter().map(|r| r[2]).collect();
    let ts = rows[1][0] - rows[0][0];
    for transients in [0, 4] {
        let estimator = ltvid::estimator::LtvEstimator::builder()
            .orders(2, 0)
            .varying([Coefficient::a(0)])
            .band_hz(0.02, 4.0)
            .length_scale_s(ltvid::estimator::Hyper::Fixed(40.0))
            .transient_terms(transients)
            .build()
            .unwrap();
        let size = estimator.problem_size(u.len(), ts).unwrap();
        let fitted = estimator.fit(&u, &y, ts).unwrap();
        assert_eq!(size.bins, fitted.diagnostics.bins.len());
        assert_eq!(size.unknowns, fitted.diagnostics.unknowns);
    }
}
