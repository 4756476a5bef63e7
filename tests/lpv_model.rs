//! The LPV model that predicts (`lpv.json`, `ltvid::pipeline::analyse::lpv_model`): written with a
//! run, read back to the same predictions, refused outside its range, its weights'
//! covariance that of the posterior trajectory, and `a0(p)` against `m g cos p`.

use crate::common;

use ltvid::pipeline::analyse::lpv_model::LpvModel;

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
        let a = model.coefficients_at((p, None), false).unwrap();
        assert_eq!(a, read.coefficients_at((p, None), false).unwrap());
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
        .coefficients_at((beyond, None), false)
        .unwrap_err()
        .to_string();
    assert!(err.contains("outside the range"), "{err}");
    assert!(err.contains(&format!("{}", model.range[1])), "{err}");
    assert!(model.coefficients_at((beyond, None), true).is_ok());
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
    let (other, _) = common::shipped("pendulum_sine.toml");
    let prediction = ltvid::pipeline::predict::predict(model, &other, false).unwrap();
    assert_eq!(prediction.extrapolated, 0.0);
    let a0 = prediction.errors.iter().find(|e| e.0 == "a0").unwrap().1;
    let a2 = prediction.errors.iter().find(|e| e.0 == "a2").unwrap().1;
    println!(
        "predicted along the sine: a0 RMS {:.3} % of max |truth|, a2 {a2:.2e}",
        100.0 * a0
    );
    // The goal: 0.6 % of m g (measured 0.36 %; g itself is 0.28 % from m g cos
    // along the true slow trajectory, the rest is the new record's trend).
    assert!(a0 < 0.006, "{a0}");
    assert!(a2.abs() < 1e-4, "{a2}");
    // The predicted model's output against the one identified directly on that record
    // (the same structure, estimated there): the goal is a fit ratio >= 0.9.
    let output = prediction.output.as_ref().unwrap();
    let direct_a0 = output.direct_errors.iter().find(|e| e.0 == "a0").unwrap().1;
    println!(
        "fit: predicted {:.4}, direct {:.4} (ratio {:.4}); direct a0 RMS {:.3} %; basis representation {:.1e}",
        output.fit,
        output.direct_fit,
        output.fit / output.direct_fit,
        100.0 * direct_a0,
        output.representation_error
    );
    assert!(
        output.fit >= 0.9 * output.direct_fit,
        "{} vs {}",
        output.fit,
        output.direct_fit
    );
    assert!(output.fit > 0.9, "{}", output.fit);
    // The direct identification is the run's own estimate of that record.
    let direct = ltvid::pipeline::run_experiment(&other, &mut |_| {}).unwrap();
    let run_a0 = direct.errors.as_ref().unwrap().coefficients[0].1;
    assert!(
        (run_a0 - direct_a0).abs() < 0.1 * run_a0,
        "{run_a0} vs {direct_a0}"
    );
    assert!(
        (direct.fit_estimation.unwrap() - output.direct_fit).abs() < 1e-9,
        "{:?} vs {}",
        direct.fit_estimation,
        output.direct_fit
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

/// An independent check of the prediction's simulation: the LPV model of the pendulum's
/// linearisation written by hand (`a0 = m g l cos p`, `a1`, `a2` the truth's), predicted
/// along the sine setpoint, simulates the record as closely as the linearisation allows:
/// its fit is above the one identified directly there, and a wrong sign of `a0` ruins it.
#[test]
fn the_linearisation_as_an_lpv_model_predicts_the_output_of_another_record() {
    use ltvid::pipeline::analyse::lpv_model::{
        ConstantCoefficient, LPV_FORMAT, VaryingCoefficient,
    };
    let (other, _) = common::shipped("pendulum_sine.toml");
    let simulated = other.simulate.as_ref().unwrap().simulate().unwrap();
    let ltvid_sim::Simulated::Loop(record) = simulated else {
        panic!("the pendulum is a loop")
    };
    let truth = record.truth;
    let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
    let model = |sign: f64| LpvModel {
        format: LPV_FORMAT.into(),
        experiment: "the linearisation".into(),
        scheduling: "output_trend".into(),
        scheduling_kind: "angle".into(),
        range: [-4.0, 4.0],
        second_scheduling: None,
        orders: [2, 0],
        fixed: "b0".into(),
        constants: vec![
            ConstantCoefficient {
                name: "a1".into(),
                value: mean(&truth.coefficients[1]),
                std: 0.0,
            },
            ConstantCoefficient {
                name: "a2".into(),
                value: mean(&truth.coefficients[2]),
                std: 0.0,
            },
            ConstantCoefficient {
                name: "b0".into(),
                value: 1.0,
                std: 0.0,
            },
        ],
        varying: vec![VaryingCoefficient {
            name: "a0".into(),
            basis: "fourier".into(),
            order: 1,
            centre: None,
            half_range: None,
            weights: vec![0.0, sign * 10.0 * 9.81 * 1.0, 0.0],
            covariance: vec![vec![0.0; 3]; 3],
            residual_rms: 0.0,
            second: None,
        }],
        delay_s: None,
        static_map: None,
        ecm: None,
        scheduling_std: None,
    };
    let right = ltvid::pipeline::predict::predict(&model(1.0), &other, false).unwrap();
    let output = right.output.as_ref().unwrap();
    let a0 = right.errors.iter().find(|e| e.0 == "a0").unwrap().1;
    println!(
        "the linearisation: a0 {:.3} %, fit {:.5} (direct {:.5})",
        100.0 * a0,
        output.fit,
        output.direct_fit
    );
    assert!(
        output.fit > output.direct_fit,
        "{} {}",
        output.fit,
        output.direct_fit
    );
    // 0.982: the small-signal linearisation's own limit on this record (the multisine
    // is not infinitesimal).
    assert!(output.fit > 0.975, "{}", output.fit);
    assert!(right.warnings.is_empty(), "{:?}", right.warnings);
    let wrong = ltvid::pipeline::predict::predict(&model(-1.0), &other, false).unwrap();
    let fit = wrong.output.as_ref().unwrap().fit;
    println!("a wrong sign of a0: fit {fit:.3}");
    assert!(fit < 0.5, "{fit}");
    // A model that does not describe the record is named (`predict --strict` exits 3).
    let codes: Vec<&str> = wrong.warnings.iter().map(|w| w.code.as_str()).collect();
    assert!(codes.contains(&"prediction_poor_fit"), "{codes:?}");
}

/// The shipped joint stand-in with its setpoint replaced (`setpoint`: the TOML lines of
/// `[simulate.setpoint]`) and the multisine's seed, as experiment text.
fn joint_with(setpoint: &str, seed: u64) -> String {
    let text = std::fs::read_to_string(common::root().join("configs/rrr_arm.toml")).unwrap();
    let start = text.find("[simulate.setpoint]").unwrap();
    let end = start + text[start..].find("[simulate.multisine]").unwrap();
    let edited = format!(
        "{}[simulate.setpoint]\n{setpoint}\n\n{}",
        &text[..start],
        &text[end..]
    );
    let multisine = edited.find("[simulate.multisine]").unwrap();
    let at = multisine + edited[multisine..].find("seed = 1").unwrap();
    format!("{}seed = {seed}{}", &edited[..at], &edited[at + 8..])
}

/// The joint stand-in identified on half a turn (`0 .. pi` in 200 s), predicted on a sine
/// inside that range with another multisine: the predicted fit against the one identified
/// directly there; a sine that leaves the range is refused, naming it.
#[test]
fn the_joint_model_of_a_partial_sweep_predicts_inside_its_range_and_refuses_outside() {
    let (identification, _) = common::shipped("rrr_arm_half.toml");
    let run = ltvid::pipeline::run_experiment(&identification, &mut |_| {}).unwrap();
    let model = run.lpv_model.as_ref().unwrap();
    println!("identified range {:?}", model.range);
    assert!(
        model.range[0] < 0.1 && model.range[1] > 3.0,
        "{:?}",
        model.range
    );
    let (inside, _) = common::shipped("rrr_arm_half_sine.toml");
    let prediction = ltvid::pipeline::predict::predict(model, &inside, false).unwrap();
    let output = prediction.output.as_ref().unwrap();
    for (name, e) in &prediction.errors {
        let direct = output
            .direct_errors
            .iter()
            .find(|d| &d.0 == name)
            .unwrap()
            .1;
        println!(
            "{name}: predicted {:.3} %, direct {:.3} %",
            100.0 * e,
            100.0 * direct
        );
    }
    println!(
        "fit: predicted {:.4}, direct {:.4} (ratio {:.4})",
        output.fit,
        output.direct_fit,
        output.fit / output.direct_fit
    );
    assert!(
        output.fit >= 0.9 * output.direct_fit,
        "{} vs {}",
        output.fit,
        output.direct_fit
    );
    let a0 = prediction.errors.iter().find(|e| e.0 == "a0").unwrap().1;
    assert!(a0 < 0.02, "{a0}");
    let outside = common::parse(&joint_with(
        "kind = \"sine\"\nmean_rad = 1.57\namplitude_rad = 2.5\nperiod_s = 200.0",
        2,
    ))
    .unwrap();
    let err = ltvid::pipeline::predict::predict(model, &outside, false)
        .unwrap_err()
        .to_string();
    assert!(err.contains("outside the range"), "{err}");
    assert!(err.contains(&format!("{}", model.range[0])), "{err}");
}

/// A polynomial `g(p)` in `x = (p - centre) / half_range` read back from JSON: the centre
/// and half range in their own roles (swapped, the values below move), the std the
/// quadratic form of the features.
#[test]
fn a_polynomial_lpv_model_reads_back_its_centre_and_half_range() {
    let json = r#"{
        "format": "ltvid-lpv-1", "experiment": "hand", "scheduling": "column soc",
        "scheduling_kind": "linear", "range": [2.5, 3.5], "orders": [1, 1], "fixed": "a1",
        "constants": [{"name": "a1", "value": 1.0, "std": 0.0}],
        "varying": [{"name": "a0", "basis": "polynomial", "order": 2, "centre": 3.0,
                     "half_range": 0.5, "weights": [1.0, 2.0, 3.0],
                     "covariance": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                     "residual_rms": 0.0}]
    }"#;
    let dir = common::temp_dir("lpv-polynomial");
    let path = dir.join("lpv.json");
    std::fs::write(&path, json).unwrap();
    let model = LpvModel::read(&path).unwrap();
    for p in [2.5, 2.9, 3.0, 3.25, 3.5] {
        let x: f64 = (p - 3.0) / 0.5;
        let a = model.coefficients_at((p, None), false).unwrap();
        let (_, value, std) = a.iter().find(|c| c.0 == "a0").unwrap();
        assert!(
            (value - (1.0 + 2.0 * x + 3.0 * x * x)).abs() < 1e-12,
            "p {p}: {value}"
        );
        let expected_std = (1.0 + x * x + x.powi(4)).sqrt();
        assert!((std - expected_std).abs() < 1e-12, "p {p}: {std}");
    }
    // The shipped battery schedules linearly: its lpv.json evaluates as the run's fits.
    let config =
        ltvid::pipeline::ExperimentConfig::read(&common::root().join("configs/battery.toml"))
            .unwrap();
    let run = ltvid::pipeline::run_experiment(&config, &mut |_| {}).unwrap();
    let model = run.lpv_model.as_ref().unwrap();
    assert_eq!(model.scheduling_kind, "linear");
    for (name, fit) in &run.lpv {
        assert!(matches!(
            fit.kind,
            ltvid::analysis::LpvKind::Polynomial { .. }
        ));
        for k in 0..=10 {
            let p = model.range[0] + (model.range[1] - model.range[0]) * k as f64 / 10.0;
            let a = model.coefficients_at((p, None), false).unwrap();
            let (_, value, _) = a.iter().find(|c| &c.0 == name).unwrap();
            assert_eq!(*value, fit.eval(p), "{name} at {p}");
        }
    }
}

/// A hand-edited lpv.json that this version cannot evaluate is refused on reading, naming
/// the file, the coefficient and what is wrong; never a panic or a silent other model.
#[test]
fn a_hand_edited_lpv_model_is_refused_naming_what_is_wrong() {
    let good = r#""basis": "polynomial", "order": 1, "centre": 0.5, "half_range": 0.5, "weights": [1.0, 2.0], "covariance": [[1.0, 0.0], [0.0, 1.0]]"#;
    let cases = [
        (good.replace(r#""polynomial""#, r#""chebyshev""#), "neither"),
        (
            good.replace(r#"[[1.0, 0.0], [0.0, 1.0]]"#, "[[1.0]]"),
            "covariance is not 2 x 2",
        ),
        (
            good.replace(r#"[[1.0, 0.0], [0.0, 1.0]]"#, "[[1.0, 0.0], [0.0]]"),
            "covariance is not 2 x 2",
        ),
        (good.replace("[1.0, 2.0]", "[1.0]"), "1 weights"),
        (
            good.replace(r#""half_range": 0.5"#, r#""half_range": 0.0"#),
            "positive `half_range`",
        ),
        (good.replace(r#""centre": 0.5, "#, ""), "finite `centre`"),
        (
            good.replace(r#""polynomial""#, r#""fourier""#),
            "no `centre`",
        ),
    ];
    let dir = common::temp_dir("lpv-hand-edited");
    let path = dir.join("lpv.json");
    for (varying, expected) in cases {
        let json = format!(
            r#"{{"format": "ltvid-lpv-1", "experiment": "hand", "scheduling": "column soc",
            "scheduling_kind": "linear", "range": [0.0, 1.0], "orders": [1, 1], "fixed": "a1",
            "constants": [], "varying": [{{"name": "a0", {varying}, "residual_rms": 0.0}}]}}"#
        );
        std::fs::write(&path, json).unwrap();
        let err = LpvModel::read(&path).unwrap_err().to_string();
        assert!(
            err.contains("lpv.json") && err.contains("a0") && err.contains(expected),
            "{expected}: {err}"
        );
    }
    // A non-finite number written as JSON null does not read as a number.
    let json = format!(
        r#"{{"format": "ltvid-lpv-1", "experiment": "hand", "scheduling": "column soc",
        "scheduling_kind": "linear", "range": [0.0, null], "orders": [1, 1], "fixed": "a1",
        "constants": [], "varying": [{{"name": "a0", {good}, "residual_rms": 0.0}}]}}"#
    );
    std::fs::write(&path, json).unwrap();
    let err = LpvModel::read(&path).unwrap_err().to_string();
    assert!(err.contains("lpv.json") && err.contains("null"), "{err}");
}
