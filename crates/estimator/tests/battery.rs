//! A wide-dynamic-range system over the whole band: the battery stand-in of `ltvid-sim`
//! (1C discharge from 90 % over 2600 s at 20 Hz, a 0.15-A multisine on all 400 lines of
//! [0.005, 2] Hz, noiseless), order 3 with `a3 = 1` and every other coefficient varying.
//! The frozen impedance `-B/A` against the truth from the cell's Jacobian at 7 states of
//! charge, with the output-error weights and, as the control, the residual (IWLS) ones.

use std::f64::consts::PI;

use ltvid_estimator::{
    BinWeighting, Coefficient, LtvEstimate, LtvEstimator, LtvEstimatorBuilder, Method,
};
use ltvid_signals::MultisineSpec;
use ltvid_sim::{BatteryExperiment, BatteryRecord};
use num_complex::Complex64;

fn impedance(e: &LtvEstimate, t: f64, f: f64) -> Complex64 {
    let s = Complex64::new(0.0, 2.0 * PI * f);
    let (na, nb) = e.orders();
    let poly = |coefficient: fn(usize) -> Coefficient, order: usize| -> Complex64 {
        (0..=order)
            .map(|n| s.powu(n as u32) * e.coefficient(coefficient(n), t).unwrap())
            .sum()
    };
    -poly(Coefficient::b, nb) / poly(Coefficient::a, na)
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

/// Order 3, `a3 = 1`, the other seven coefficients varying, the band, l = 260 s.
fn battery_model() -> LtvEstimatorBuilder {
    LtvEstimator::builder()
        .orders(3, 3)
        .fixed(Coefficient::a(3))
        .varying(Coefficient::all(3, 3).filter(|c| *c != Coefficient::a(3)))
        .band_hz(0.005, 2.0)
        .length_scale_s(260.0)
}

fn fit(record: &BatteryRecord, weighting: BinWeighting) -> LtvEstimate {
    battery_model()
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

/// RMS z-score, ±2σ coverage and spread over the seeds (the z-scores less their mean over
/// the seeds: what is left when the errors-in-variables bias is taken out) of the part of
/// each coefficient trajectory that voltage noise at 40 dB adds (noisy fit minus the
/// noiseless twin's, same multisine) against its posterior std, over 4 noise seeds, 7
/// varying coefficients and 20 times, with `method`.
fn noise_added_z(method: Method) -> (f64, f64, f64) {
    let mut spec = MultisineSpec::new(200.0, [0.005, 2.0], 0.15);
    spec.sample_rate_hz = 20.0;
    let fit = |record: &BatteryRecord| {
        battery_model()
            .method(method)
            .build()
            .unwrap()
            .fit(&record.current, &record.voltage, record.ts)
            .unwrap()
    };
    let twin = fit(&BatteryExperiment::new(spec.clone()).simulate().unwrap());
    let names = [0, 1, 2]
        .map(Coefficient::a)
        .into_iter()
        .chain([0, 1, 2, 3].map(Coefficient::b))
        .collect::<Vec<_>>();
    let times: Vec<f64> = (0..20).map(|k| 130.0 + 2340.0 * k as f64 / 19.0).collect();
    let seeds = 4;
    let mut z = vec![Vec::new(); names.len()];
    for seed in 0..seeds {
        let mut experiment = BatteryExperiment::new(spec.clone());
        experiment.voltage_noise_std = 3e-5;
        experiment.seed = 100 + seed;
        let noisy = fit(&experiment.simulate().unwrap());
        assert!(!noisy.diagnostics.gtls_skipped);
        for (c, &name) in names.iter().enumerate() {
            for t in &times {
                let added =
                    noisy.coefficient(name, *t).unwrap() - twin.coefficient(name, *t).unwrap();
                z[c].push(added / noisy.coefficient_std(name, *t).unwrap());
            }
        }
    }
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
    let all: Vec<f64> = z.concat();
    let covered = all.iter().filter(|x| x.abs() <= 2.0).count() as f64 / all.len() as f64;
    for (name, zs) in names.iter().zip(&z) {
        println!(
            "{method:?} {name}: RMS z of the noise-added part {:.2}",
            rms(zs)
        );
    }
    // z[c] is seed-major: point i of seed s at s * times + i.
    let points = times.len();
    let mut deviations = Vec::new();
    for zs in &z {
        for i in 0..points {
            let at: Vec<f64> = (0..seeds).map(|s| zs[s as usize * points + i]).collect();
            let mean = at.iter().sum::<f64>() / at.len() as f64;
            deviations.extend(at.iter().map(|v| v - mean));
        }
    }
    let spread = rms(&deviations) * (seeds as f64 / (seeds as f64 - 1.0)).sqrt();
    println!(
        "{method:?} all: RMS z {:.2}, +-2 sigma coverage {covered:.3}, spread over seeds {spread:.2}",
        rms(&all)
    );
    (rms(&all), covered, spread)
}

/// The posterior bands under the output-error weights, which are a chosen cost and not
/// inverse variances. With the bins' variance taken from the weights (`2 / w_k`) the RMS
/// z-score of the noise-added part was 2.7 under GTLS; from the sensor noise through the
/// frozen `A(t, jw)` it is 1.
#[test]
fn output_error_bands_carry_the_voltage_noise() {
    let (rms, covered, _) = noise_added_z(Method::Gtls);
    assert!((0.8..=1.25).contains(&rms), "RMS z {rms}");
    assert!((0.90..=0.99).contains(&covered), "coverage {covered}");
}

/// Least squares under the output-error weights reported `H^-1` as if the weights were
/// inverse variances: the noise-added part's spread over the seeds was 2.72 posterior std
/// (RMS z 4.57). Its sandwich now takes the residual level through the frozen `A`, which
/// holds the order-3 misfit as well as the noise, so the bands are somewhat wide: spread
/// 0.74. What least squares adds beyond the spread is its errors-in-variables bias, the
/// same at every seed (RMS z 1.92).
#[test]
fn least_squares_bands_under_output_error_weights_carry_the_noise() {
    let (rms, _, spread) = noise_added_z(Method::Ls);
    assert!((0.6..=1.25).contains(&spread), "spread {spread}");
    assert!(rms > 1.5 * spread, "RMS z {rms}: the bias should show");
}

/// At 20 dB (3e-4 V) a MacKay update of the prior inside a GTLS pass turned the corrected
/// matrix indefinite and the fit failed; the pass now keeps the last prior that solved
/// (noise std 6 % low). Without that, the pass is dropped whole and the noise std is 11 %
/// high; without either, the fit fails.
#[test]
fn gtls_at_20_db_keeps_the_last_prior_that_solved() {
    let mut spec = MultisineSpec::new(200.0, [0.005, 2.0], 0.15);
    spec.sample_rate_hz = 20.0;
    let mut experiment = BatteryExperiment::new(spec);
    experiment.voltage_noise_std = 3e-4;
    experiment.seed = 100;
    let record = experiment.simulate().unwrap();
    let estimate = battery_model()
        .build()
        .unwrap()
        .fit(&record.current, &record.voltage, record.ts)
        .unwrap();
    let sigma = estimate.diagnostics.sensor_noise_variance.unwrap().sqrt();
    println!("20 dB: sensor noise std {sigma:.3e} for 3e-4");
    assert!((sigma / 3e-4 - 1.0).abs() < 0.1, "{sigma}");
}
