//! The LPV model that predicts (`lpv.json`, `ltvid::pipeline::lpv_model`): written with a
//! run, read back to the same predictions, refused outside its range, its weights'
//! covariance that of the posterior trajectory, and `a0(p)` against `m g cos p`.

mod common;

use ltvid::pipeline::lpv_model::LpvModel;

#[test]
fn the_pendulum_lpv_model_round_trips_and_predicts_a0_against_m_g_cos_p() {
    let (config, _) = common::shipped("pendulum.toml");
    let run = ltvid::pipeline::run_experiment(&config, &mut |_| {}).unwrap();
    let model = run.lpv_model.as_ref().unwrap();
    assert_eq!(model.scheduling, "output_trend");
    assert_eq!(model.orders, [2, 0]);
    // The ramp covers about one turn (-0.73 pi to 1.26 pi).
    assert!(
        model.range[0] < -2.0 && model.range[1] > 3.9,
        "{:?}",
        model.range
    );

    // Written and read back: the same predictions, to the bit.
    let dir = common::temp_dir("lpv-model");
    ltvid::pipeline::outputs::write_outputs(&run, &dir, false).unwrap();
    let read = LpvModel::read(&dir.join("lpv.json")).unwrap();
    assert_eq!(&read, model);
    let mg = 10.0 * 9.81;
    let mut worst = 0.0f64;
    for k in 0..=50 {
        let p = model.range[0] + (model.range[1] - model.range[0]) * k as f64 / 50.0;
        let a = model.coefficients_at(p, false).unwrap();
        assert_eq!(a, read.coefficients_at(p, false).unwrap());
        let (_, a0, std) = a.iter().find(|c| c.0 == "a0").unwrap();
        assert!(*std > 0.0 && std.is_finite());
        worst = worst.max((a0 - mg * p.cos()).abs() / mg);
    }
    println!(
        "a0(p) against m g cos p: worst {:.3} % of m g",
        100.0 * worst
    );
    assert!(worst < 0.01, "{worst}");

    // Outside the range: refused, naming the range; allowed when asked.
    let beyond = model.range[1] + 0.5;
    let err = model
        .coefficients_at(beyond, false)
        .unwrap_err()
        .to_string();
    assert!(err.contains("outside the range"), "{err}");
    assert!(err.contains(&format!("{}", model.range[1])), "{err}");
    assert!(model.coefficients_at(beyond, true).is_ok());
}

#[test]
fn a_file_of_another_format_is_refused_by_name() {
    let dir = common::temp_dir("lpv-format");
    let path = dir.join("lpv.json");
    std::fs::write(&path, r#"{"format": "something-else"}"#).unwrap();
    let err = LpvModel::read(&path).unwrap_err().to_string();
    assert!(err.contains("lpv.json"), "{err}");
}

/// The shipped pendulum with the setpoint `0.3 + amplitude sin(2 pi t / 300)`, another
/// multisine realisation (seed 2) and the detrending's terms by BIC (the shipped 4 are
/// the ramp's: on the sine they leave the trend 0.02 rad from the slow trajectory, and the
/// predicted a0 1.4 % off), as experiment text.
fn pendulum_on_a_sine(amplitude: f64) -> String {
    let text = std::fs::read_to_string(common::root().join("configs/pendulum.toml")).unwrap();
    let start = text.find("[simulate.setpoint]").unwrap();
    let end = start + text[start..].find("[simulate.multisine]").unwrap();
    let setpoint = format!(
        "[simulate.setpoint]\nkind = \"sine\"\nmean_rad = 0.3\namplitude_rad = {amplitude}\nperiod_s = 300.0\n\n"
    );
    let edited = format!("{}{setpoint}{}", &text[..start], &text[end..])
        .replace("terms = 4\n", "terms = \"auto\"\n");
    let seed = edited.rfind("seed = 1").unwrap();
    format!("{}seed = 2{}", &edited[..seed], &edited[seed + 8..])
}

#[test]
fn the_pendulum_model_predicts_a0_along_another_setpoint_and_refuses_outside_its_range() {
    let (config, _) = common::shipped("pendulum.toml");
    let run = ltvid::pipeline::run_experiment(&config, &mut |_| {}).unwrap();
    let model = run.lpv_model.as_ref().unwrap();
    let other = common::parse(&pendulum_on_a_sine(1.2)).unwrap();
    let prediction = ltvid::pipeline::predict::predict(model, &other, false).unwrap();
    assert_eq!(prediction.extrapolated, 0.0);
    let a0 = prediction.errors.iter().find(|e| e.0 == "a0").unwrap().1;
    let a2 = prediction.errors.iter().find(|e| e.0 == "a2").unwrap().1;
    println!(
        "predicted along the sine: a0 RMS {:.3} % of max |truth|, a2 {a2:.2e}",
        100.0 * a0
    );
    // The issue's goal: 0.6 % of m g (measured 0.36 %; g itself is 0.28 % from m g cos
    // along the true slow trajectory, the rest is the new record's trend).
    assert!(a0 < 0.006, "{a0}");
    assert!(a2.abs() < 1e-4, "{a2}");
    // Directly identified on that record, for comparison.
    let direct = ltvid::pipeline::run_experiment(&other, &mut |_| {}).unwrap();
    let direct_a0 = direct.errors.as_ref().unwrap().coefficients[0].1;
    println!(
        "identified directly on it: a0 RMS {:.3} %",
        100.0 * direct_a0
    );
    // A wider sine leaves the ramp's range [-2.29, 3.97]: refused, naming it.
    let wide = common::parse(&pendulum_on_a_sine(2.8)).unwrap();
    let err = ltvid::pipeline::predict::predict(model, &wide, false)
        .unwrap_err()
        .to_string();
    assert!(err.contains("outside the range"), "{err}");
    let allowed = ltvid::pipeline::predict::predict(model, &wide, true).unwrap();
    assert!(allowed.extrapolated > 0.0);
}
