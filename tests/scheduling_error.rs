//! The scheduling variable's own error in a prediction's band (`[data] scheduling_std`;
//! `docs/method.md`, "The scheduling variable's own error"): the known cell of
//! `tests/whole_output.rs` identified on one record, predicted on another whose state of
//! charge column is off by a known offset, as a count from a wrong initial state of charge
//! is.

use ltvid::pipeline::config::data::OneOrTwo;
use ltvid::pipeline::predict::predict;
use ltvid::pipeline::run_experiment;

use crate::common;
use crate::whole_output::{experiment, record_from};

/// The std declared for the state of charge column.
const SIGMA: f64 = 0.01;

/// `dir/held_out.csv` with its `soc` column moved by `offset`, as `dir/name.csv`.
fn offset_record(dir: &std::path::Path, name: &str, offset: f64) {
    offset_from(dir, ("held_out", name), offset);
}

/// `dir/from.csv` with its `soc` column moved by `offset`, as `dir/name.csv`.
fn offset_from(dir: &std::path::Path, (from, name): (&str, &str), offset: f64) {
    let text = std::fs::read_to_string(dir.join(format!("{from}.csv"))).unwrap();
    let mut lines = text.lines();
    let mut out = format!("{}\n", lines.next().unwrap());
    for line in lines {
        let mut fields: Vec<String> = line.split(',').map(String::from).collect();
        let soc: f64 = fields[3].parse().unwrap();
        fields[3] = format!("{}", soc + offset);
        out.push_str(&fields.join(","));
        out.push('\n');
    }
    std::fs::write(dir.join(format!("{name}.csv")), out).unwrap();
}

/// Measured: off by one declared std either way, 95.8 % and 100 % of the held-out voltage
/// lie inside the ±2 std band; off by three stds, 5.1 %; off by one std undeclared, 23 %.
/// The coefficients' bands widen by the maps' move over one std, in quadrature.
#[test]
fn a_state_of_charge_off_by_its_declared_std_stays_inside_the_band() {
    let dir = common::temp_dir("scheduling-error");
    record_from(&dir, "identify", (24_000, 11), 0.9);
    record_from(&dir, "held_out", (24_000, 12), 0.9);
    let model = run_experiment(
        &experiment(&dir, "identify.csv", "\"estimate\"", false),
        &mut |_| {},
    )
    .unwrap()
    .lpv_model
    .unwrap();
    let (mut coverage, mut predictions) = (Vec::new(), Vec::new());
    for (name, offset, declared) in [
        ("up", SIGMA, true),
        ("down", -SIGMA, true),
        ("far", 3.0 * SIGMA, true),
        ("undeclared", SIGMA, false),
    ] {
        offset_record(&dir, name, offset);
        let mut config = experiment(&dir, &format!("{name}.csv"), "\"estimate\"", false);
        if declared {
            config.data.as_mut().unwrap().scheduling_std = Some(OneOrTwo(vec![SIGMA]));
        }
        let prediction = predict(&model, &config, true).unwrap();
        let expected = if declared { SIGMA } else { 0.0 };
        assert_eq!(prediction.scheduling_std, [expected, 0.0]);
        let errors = &prediction.whole.as_ref().unwrap().errors[0];
        let inside = errors.coverage_2std.unwrap();
        println!(
            "soc off by {offset:+.3} (declared {declared}): RMS {:.2} mV, {:.1} % inside +-2 std",
            errors.rms * 1e3,
            100.0 * inside
        );
        coverage.push(inside);
        predictions.push(prediction);
    }
    // "up" and "undeclared" are the same record: the bands differ by the maps' move.
    let (declared, plain) = (&predictions[0], &predictions[3]);
    for (with, without) in declared.coefficients.iter().zip(&plain.coefficients) {
        for (k, p) in declared.p.iter().enumerate() {
            let moved = |at: f64| {
                let values = model.coefficients_at((at, None), true).unwrap();
                values.into_iter().find(|c| c.0 == with.0).unwrap().1
            };
            let shift = (moved(p + SIGMA) - moved(*p)).abs();
            let added = (with.2[k].powi(2) - without.2[k].powi(2)).max(0.0).sqrt();
            assert!(
                (added - shift).abs() <= 1e-6 * (shift + with.2[k]),
                "{} at {k}: {added} against {shift}",
                with.0
            );
        }
    }
    assert!(coverage[0] > 0.9 && coverage[1] > 0.9, "{coverage:?}");
    assert!(coverage[2] < 0.5 && coverage[3] < 0.5, "{coverage:?}");
}

/// The identification record's state of charge off by one declared std, the predicted
/// record's exact: `lpv.json` carries the identification's `scheduling_std`, and the
/// prediction's band takes it (with the predicted record's, in quadrature). Measured:
/// declared, the share inside ±2 std printed below; undeclared, far fewer.
#[test]
fn an_identification_records_declared_scheduling_error_widens_the_prediction() {
    let dir = common::temp_dir("scheduling-error-identification");
    record_from(&dir, "identify", (24_000, 11), 0.9);
    record_from(&dir, "held_out", (24_000, 12), 0.9);
    offset_from(&dir, ("identify", "identify_off"), SIGMA);
    let identified = |declared: bool| {
        let mut config = experiment(&dir, "identify_off.csv", "\"estimate\"", false);
        if declared {
            config.data.as_mut().unwrap().scheduling_std = Some(OneOrTwo(vec![SIGMA]));
        }
        run_experiment(&config, &mut |_| {})
            .unwrap()
            .lpv_model
            .unwrap()
    };
    let held_out = experiment(&dir, "held_out.csv", "\"estimate\"", false);
    let mut coverage = Vec::new();
    for declared in [true, false] {
        let model = identified(declared);
        let expected = declared.then_some([SIGMA, 0.0]);
        assert_eq!(model.scheduling_std, expected);
        let json: serde_json::Value = serde_json::from_str(&model.to_json()).unwrap();
        assert_eq!(json.get("scheduling_std").is_some(), declared);
        let prediction = predict(&model, &held_out, true).unwrap();
        assert_eq!(prediction.scheduling_std, expected.unwrap_or([0.0, 0.0]));
        let errors = &prediction.whole.as_ref().unwrap().errors[0];
        let inside = errors.coverage_2std.unwrap();
        println!(
            "identified with soc off by {SIGMA} (declared {declared}): RMS {:.2} mV, {:.1} % inside +-2 std",
            errors.rms * 1e3,
            100.0 * inside
        );
        coverage.push(inside);
        if declared {
            let mut both = held_out.clone();
            both.data.as_mut().unwrap().scheduling_std = Some(OneOrTwo(vec![SIGMA]));
            let prediction = predict(&model, &both, true).unwrap();
            let combined = prediction.scheduling_std[0];
            assert!((combined - SIGMA * 2f64.sqrt()).abs() < 1e-15, "{combined}");
        }
    }
    assert!(coverage[0] > 0.9 && coverage[1] < 0.5, "{coverage:?}");
}
