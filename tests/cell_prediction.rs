//! The measured cell's whole voltage (`tests/data/pan18650pf_25C/`, Kollmeyer 2018, CC BY
//! 4.0): `configs/cell_identify.toml` identifies on US06, and the model (its estimated
//! open-circuit voltage and the LTV dynamics along the state of charge) predicts HWFET,
//! a record it has not seen, from its current and state of charge alone, beside the
//! equivalent circuit `R0 + n RC` fitted on the same US06 record.

use ltvid::pipeline::predict::predict;
use ltvid::pipeline::{ExperimentConfig, run_experiment};

use crate::common;

/// RMS of `measured - predicted` over the samples whose state of charge lies in `[lo, hi]`.
fn rms_between(measured: &[f64], predicted: &[f64], soc: &[f64], (lo, hi): (f64, f64)) -> f64 {
    let inside: Vec<f64> = (0..soc.len())
        .filter(|k| (lo..=hi).contains(&soc[*k]))
        .map(|k| measured[k] - predicted[k])
        .collect();
    (inside.iter().map(|e| e * e).sum::<f64>() / inside.len() as f64).sqrt()
}

/// Measured: HWFET's terminal voltage predicted with 22.9 mV RMS over the whole record and
/// 8.6 mV over SOC 0.9-0.2, the equivalent circuit 24.8 and 5.8 mV (2 stages chosen by
/// BIC among the fits that are circuits). ltvid is at parity over the record and behind the circuit over SOC 0.9-0.2; the
/// issue's goal (half the circuit's) is not met. The record's end, below the identified
/// range (SOC 0.07 against US06's 0.11) where the open-circuit voltage falls steeply,
/// holds most of the whole record's error for both.
#[test]
fn us06_predicts_hwfets_voltage_beside_the_equivalent_circuit() {
    let configs = common::root().join("configs");
    let text = std::fs::read_to_string(configs.join("cell_identify.toml")).unwrap();
    let config = ExperimentConfig::from_toml(&text, "cell_identify.toml", &configs).unwrap();
    let run = run_experiment(&config, &mut |_| {}).unwrap();
    // The local check left out US06's last quarter, whose own errors-in-variables passes
    // fall into a 2-cycle (docs/method.md "Passes"), and the report says so.
    let last_quarter = (3 * (run.u.len() / 4)) as f64 * run.ts;
    assert_eq!(run.local_check_left_out_s, [last_quarter]);
    let report = ltvid::pipeline::outputs::report::report(&run, &[]);
    assert!(
        report.contains(&format!(
            "the quarter(s) from t = {last_quarter:.1} s left out"
        )),
        "{report}"
    );
    let model = run.lpv_model.clone().unwrap();
    assert!(model.static_map.is_some() && model.ecm.is_some());
    let delay = model.delay_s.unwrap() / run.ts;
    // About one sample, as the README's cross-correlation says (1.6 in this structure).
    assert!((0.8..2.0).contains(&delay), "delay {delay} samples");

    let held_out = text.replace("us06.csv", "hwfet.csv");
    let held_out = ExperimentConfig::from_toml(&held_out, "hwfet.toml", &configs).unwrap();
    let whole = predict(&model, &held_out, true).unwrap().whole.unwrap();
    let soc = ltvid::pipeline::data::read_csv(held_out.data.as_ref().unwrap(), &configs)
        .unwrap()
        .scheduling;
    let (ltvid, _) = whole.y_full.as_ref().unwrap();
    let ecm = whole.y_ecm.as_ref().unwrap();
    let y = &whole.y_measured;
    let middle = (
        rms_between(y, ltvid, &soc, (0.2, 0.9)),
        rms_between(y, ecm, &soc, (0.2, 0.9)),
    );
    let (all_ltvid, all_ecm) = (whole.errors[0].rms, whole.errors[1].rms);
    println!(
        "HWFET: ltvid {:.2} mV (SOC 0.9-0.2: {:.2}), ECM {:.2} mV ({:.2}); ECM stages {}",
        all_ltvid * 1e3,
        middle.0 * 1e3,
        all_ecm * 1e3,
        middle.1 * 1e3,
        model.ecm.as_ref().unwrap().resistances.len()
    );
    assert!(all_ltvid < 1.05 * all_ecm, "{all_ltvid} vs {all_ecm}");
    assert!(middle.1 < 0.010, "{middle:?}");
    assert!(
        middle.0 < 0.010 && all_ltvid < 0.030,
        "{middle:?} {all_ltvid}"
    );
    impedance_against_the_eis(&model);
}

/// The model's frozen impedance `Z = -B/A` against the at-rest EIS (`eis.csv`, measured
/// five weeks later: a reference to about 10 %) over the band at five states of charge.
/// Measured: the median of `| |Z| - |Z_eis| | / |Z_eis|` per state of charge 0.07-0.18 (the
/// README's Welch estimate of the records sits 7-10 % below the EIS).
fn impedance_against_the_eis(model: &ltvid::pipeline::analyse::lpv_model::LpvModel) {
    let path = common::root().join("tests/data/pan18650pf_25C/eis.csv");
    let mut reader = csv::Reader::from_path(path).unwrap();
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    let at = |name: &str| header.iter().position(|h| h == name).unwrap();
    let columns = [at("soc"), at("f_hz"), at("z_re_ohm"), at("z_im_ohm")];
    let rows: Vec<[f64; 4]> = reader
        .records()
        .map(|r| {
            let r = r.unwrap();
            columns.map(|k| r[k].parse().unwrap())
        })
        .collect();
    for soc in [0.2, 0.3, 0.5, 0.7, 0.9] {
        let coefficients = model.coefficients_at((soc, None), false).unwrap();
        let value = |name: &str| coefficients.iter().find(|c| c.0 == name).unwrap().1;
        let mut errors: Vec<f64> = rows
            .iter()
            .filter(|r| (r[0] - soc).abs() < 1e-9 && (0.005..=0.5).contains(&r[1]))
            .map(|r| {
                let s = num_complex::Complex64::new(0.0, 2.0 * std::f64::consts::PI * r[1]);
                let z = -(value("b0") + value("b1") * s) / (value("a0") + value("a1") * s);
                (z.norm() - r[2].hypot(r[3])).abs() / r[2].hypot(r[3])
            })
            .collect();
        errors.sort_by(f64::total_cmp);
        let median = errors[errors.len() / 2];
        println!("SOC {soc}: |Z| against the EIS, median relative difference {median:.3}");
        assert!(errors.len() > 10 && median < 0.25, "SOC {soc}: {median}");
    }
}

/// The promise for a user's next record: `configs/cell_identify.toml` with only
/// `csv` changed. On HWFET every quadratic circuit has a negative resistance somewhere in
/// its range (SOC 0.07-1.0); the run fitted none and failed before the circuit fell back
/// to lower degrees. Measured, predicting US06 from HWFET: ltvid 40.6 mV RMS over the
/// record (31.5 over SOC 0.9-0.2), the circuit of constant parameters 83.1 (80.6).
#[test]
fn a_users_next_record_works_by_changing_only_csv() {
    let configs = common::root().join("configs");
    let text = std::fs::read_to_string(configs.join("cell_identify.toml"))
        .unwrap()
        .replace("us06.csv", "hwfet.csv");
    let config = ExperimentConfig::from_toml(&text, "hwfet.toml", &configs).unwrap();
    let run = run_experiment(&config, &mut |_| {}).unwrap();
    let model = run.lpv_model.clone().unwrap();
    let circuit = model.ecm.as_ref().expect("a circuit of a lower degree");
    assert!(circuit.r0.len() < 3, "{:?}", circuit.r0);
    // The quadratic's refusal is kept, with its reason, and the report's sentence names it.
    let quadratic = circuit
        .refused
        .iter()
        .find(|r| r.degree == 2)
        .expect("the quadratic's refusal");
    assert!(
        quadratic.stages.is_none() && quadratic.reason.contains("negative resistance"),
        "{quadratic:?}"
    );
    let sentence = circuit.describe(&model.scheduling, None);
    assert!(
        sentence.contains("Refused: every stage count, quadratic (stage"),
        "{sentence}"
    );
    let held_out = text.replace("hwfet.csv", "us06.csv");
    let held_out = ExperimentConfig::from_toml(&held_out, "us06.toml", &configs).unwrap();
    let whole = predict(&model, &held_out, true).unwrap().whole.unwrap();
    let (ltvid, ecm) = (whole.errors[0].rms, whole.errors[1].rms);
    println!(
        "US06 from HWFET: ltvid {:.2} mV, circuit {:.2} mV",
        ltvid * 1e3,
        ecm * 1e3
    );
    assert!(ltvid < 0.05 && ltvid < ecm, "{ltvid} against {ecm}");
}
