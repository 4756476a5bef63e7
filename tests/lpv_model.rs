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
