//! A wide-dynamic-range system over the whole band: the battery stand-in of `ltvid-sim`
//! (1C discharge from 90 % over 2600 s at 20 Hz, a 0.15-A multisine on all 400 lines of
//! [0.005, 2] Hz, noiseless), order 3 with `a3 = 1` and every other coefficient varying.
//! The frozen impedance `-B/A` against the truth from the cell's Jacobian at 7 states of
//! charge, with the output-error weights and, as the control, the residual (IWLS) ones.

use std::f64::consts::PI;

use ltvid_estimator::{BinWeighting, LtvEstimate, LtvEstimator, Method};
use ltvid_signals::MultisineSpec;
use ltvid_sim::{BatteryExperiment, BatteryRecord};
use num_complex::Complex64;

fn impedance(e: &LtvEstimate, t: f64, f: f64) -> Complex64 {
    let s = Complex64::new(0.0, 2.0 * PI * f);
    let (na, nb) = e.orders();
    let poly = |side: char, order: usize| -> Complex64 {
        (0..=order)
            .map(|n| s.powu(n as u32) * e.coefficient(&format!("{side}{n}"), t).unwrap())
            .sum()
    };
    -poly('b', nb) / poly('a', na)
}

/// (median, max) relative impedance error over 40 log-spaced frequencies at each SOC.
fn errors(record: &BatteryRecord, estimate: &LtvEstimate) -> Vec<(f64, f64)> {
    let freqs: Vec<f64> = (0..40)
        .map(|k| 0.005 * 400f64.powf(k as f64 / 39.0))
        .collect();
    [0.85, 0.75, 0.65, 0.55, 0.45, 0.35, 0.25]
        .iter()
        .map(|soc| {
            let index = record.soc_slow.iter().position(|z| z <= soc).unwrap();
            let truth = record.frozen_impedance(index, &freqs).unwrap();
            let mut e: Vec<f64> = freqs
                .iter()
                .zip(&truth)
                .map(|(f, z)| (impedance(estimate, record.t[index], *f) - z).norm() / z.norm())
                .collect();
            e.sort_by(f64::total_cmp);
            (e[e.len() / 2], e[e.len() - 1])
        })
        .collect()
}

fn fit(record: &BatteryRecord, weighting: BinWeighting) -> LtvEstimate {
    LtvEstimator::builder()
        .orders(3, 3)
        .fixed("a3")
        .varying(["a0", "a1", "a2", "b0", "b1", "b2", "b3"])
        .band_hz(0.005, 2.0)
        .length_scale_s(260.0)
        .weighting(weighting)
        .method(Method::Ls)
        .build()
        .unwrap()
        .fit(&record.current, &record.voltage, record.ts)
        .unwrap()
}

#[test]
fn output_error_weights_fit_the_impedance_over_the_whole_band() {
    let mut spec = MultisineSpec::new(200.0, [0.005, 2.0], 0.15);
    spec.sample_rate_hz = 20.0;
    let record = BatteryExperiment::new(spec).simulate().unwrap();
    let output_error = errors(&record, &fit(&record, BinWeighting::OutputError));
    let residual = errors(&record, &fit(&record, BinWeighting::Residual));
    for (k, ((m, x), (rm, rx))) in output_error.iter().zip(&residual).enumerate() {
        println!(
            "SOC {:.2}: output error median {:.2} %, max {:.2} %; residual median {:.2} %, max {:.2} %",
            0.85 - 0.1 * k as f64,
            100.0 * m,
            100.0 * x,
            100.0 * rm,
            100.0 * rx
        );
        // The goals: 1 % median and 5 % max at every SOC (measured 0.25 %, 1.35 %).
        assert!(*m < 0.01 && *x < 0.05, "SOC index {k}: median {m}, max {x}");
        // The control: residual weights miss the lowest line (measured 20-21 %).
        assert!(*rx > 0.1, "the residual weights reached {rx}");
    }
}
