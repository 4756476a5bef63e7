//! The noise check cannot be fooled by a filter on the output: the noisy shipped loop,
//! its output low-passed above the band (the band untouched), keeps its errors-in-variables
//! estimate (the old floor, a median over the whole window above the band, read ~1e-10
//! and kept the biased least squares: a2 -6 posterior std).

use crate::common;

use ltvid::pipeline::run_experiment;
use ltvid::sim::Simulated;
use num_complex::Complex64;

#[test]
fn an_output_filtered_above_the_band_keeps_the_errors_in_variables_estimate() {
    let (config, controller) = common::shipped("pendulum_noisy.toml");
    let Simulated::Loop(record) = config.simulate.as_ref().unwrap().simulate().unwrap() else {
        unreachable!("a loop")
    };
    let n = record.y.len();
    let plan = ltvid::signals::RealDft::cached(n);
    let dir = common::temp_dir("filtered-output");
    // Zero-phase low-passes at 6 and 12 Hz (100 Hz sampling; the band is [0.01, 4] Hz).
    for cut_hz in [6.0, 12.0] {
        let mut spectrum = plan.forward(&record.y);
        for (k, v) in spectrum.iter_mut().enumerate() {
            if k as f64 / (n as f64 * record.ts) > cut_hz {
                *v = Complex64::new(0.0, 0.0);
            }
        }
        let y = plan.inverse(&spectrum);
        let rows: Vec<[f64; 4]> = (0..n)
            .map(|i| [record.t[i], record.u[i], y[i], record.r[i]])
            .collect();
        let csv = dir.join("filtered.csv");
        common::write_rows(&csv, &rows);
        let measured = common::measured(&config, &csv, &controller, &dir);
        let run = run_experiment(&measured, &mut |_| {}).unwrap();
        let d = &run.estimate.diagnostics;
        assert!(!d.gtls_skipped, "{cut_hz} Hz: the check kept least squares");
        // The floor is read where the filter still passes the noise: its true std.
        let floor = d.out_of_band_noise_variance.unwrap().sqrt();
        assert!(
            (floor / 0.01207 - 1.0).abs() < 0.1,
            "{cut_hz} Hz: floor {floor}"
        );
        assert!(
            d.out_of_band_floor_spread.unwrap() > 1e6,
            "the filter is seen"
        );
        for (name, truth) in [("a1", 1.0), ("a2", 10.0)] {
            let (_, values, stds) = run.coefficients.iter().find(|c| c.0 == name).unwrap();
            let z = (values[0] - truth) / stds[0];
            assert!(z.abs() < 3.0, "{cut_hz} Hz: {name} off by {z:.2} std");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
