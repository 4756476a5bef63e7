//! The equivalent-circuit baseline against a circuit of known parameters: a drive-cycle-like
//! current (random steps held for 1-20 s, a discharge mean) through `R0 + 2 RC` whose
//! resistances and time constants vary with the state of charge, with 0.5 mV of sensor
//! noise.

use ltvid_analysis::full_output::ecm::{
    Ecm, EcmSecond, EcmSettings, fit_ecm, fit_ecm_by_bic, fit_ecm_by_bic_on_records,
    fit_ecm_on_records,
};
use ltvid_analysis::full_output::static_map::StaticMap;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

const TS: f64 = 0.1;

fn ocv(p: f64) -> f64 {
    3.3 + 0.8 * p + 0.04 * (12.0 * (p - 0.5)).tanh()
}

/// The true circuit as an [`Ecm`] (its polynomials in `q = (p - 0.5) / 0.4`).
fn truth() -> Ecm {
    let knots: Vec<f64> = (0..200).map(|j| 0.1 + 0.8 * j as f64 / 199.0).collect();
    let values = knots.iter().map(|p| ocv(*p)).collect();
    Ecm {
        centre: 0.5,
        half_range: 0.4,
        r0: vec![0.020, -0.004, 0.003],
        resistances: vec![vec![0.010, -0.003, 0.002], vec![0.015, -0.006, 0.004]],
        log_time_constants: vec![
            vec![(3.0f64).ln(), 0.1, 0.0],
            vec![(80.0f64).ln(), -0.2, 0.0],
        ],
        ocv: StaticMap::new(knots, values, vec![0.0; 200]).unwrap(),
        lambda: 0.0,
        residual_rms: 0.0,
        bic: 0.0,
        evaluations: 0,
        second: None,
    }
}

/// A current of 3 A mean with random steps of +-4 A, and the state of charge it drives
/// from 0.9 in a 2.9 Ah cell.
fn drive(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
    drive_from(n, seed, 0.9)
}

/// [`drive`] from the state of charge `start`.
fn drive_from(n: usize, seed: u64, start: f64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut i = Vec::with_capacity(n);
    while i.len() < n {
        let level = 3.0 + rng.random_range(-4.0..4.0);
        let hold = rng.random_range(10..200);
        i.extend(std::iter::repeat_n(level, hold));
    }
    i.truncate(n);
    let mut soc = start;
    let p = i
        .iter()
        .map(|current| {
            let now = soc;
            soc -= current * TS / 3600.0 / 2.9;
            now
        })
        .collect();
    (i, p)
}

#[test]
fn a_known_circuit_is_recovered_and_its_stage_count_chosen() {
    let n = 24_000;
    let (i, p) = drive(n, 3);
    let truth = truth();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    let noise = Normal::new(0.0, 0.0005).unwrap();
    let v: Vec<f64> = truth
        .simulate(&i, (&p, None), TS)
        .unwrap()
        .iter()
        .map(|v| v + noise.sample(&mut rng))
        .collect();
    let choice = fit_ecm_by_bic(&i, &v, &p, TS, (3, 2, 30)).unwrap();
    // Every stage count tried is either fitted or refused with its reason.
    assert_eq!(
        choice.criteria.len() + choice.refused.len(),
        3,
        "{choice:?}"
    );
    assert!(choice.refused.iter().all(|(_, reason)| !reason.is_empty()));
    let (ecm, criteria) = (choice.ecm, choice.criteria);
    println!(
        "criteria {criteria:?}, residual {:.3e} V, {} evaluations",
        ecm.residual_rms, ecm.evaluations
    );
    assert_eq!(ecm.resistances.len(), 2, "{criteria:?}");
    assert!(
        (ecm.residual_rms - 0.0005).abs() < 0.00005,
        "{}",
        ecm.residual_rms
    );
    let (lo, hi) = (p[n - 1], p[0]);
    for share in [0.1, 0.5, 0.9] {
        let at = lo + share * (hi - lo);
        let relative = |a: f64, b: f64| (a - b).abs() / b.abs();
        assert!(
            relative(ecm.r0_at(at, None), truth.r0_at(at, None)) < 0.01,
            "R0 at {at}"
        );
        for stage in 0..2 {
            let r = relative(
                ecm.resistance_at(stage, at, None),
                truth.resistance_at(stage, at, None),
            );
            let tau = relative(
                ecm.time_constant_at(stage, at, None),
                truth.time_constant_at(stage, at, None),
            );
            assert!(
                r < 0.05 && tau < 0.05,
                "stage {stage} at {at}: R {r}, tau {tau}"
            );
        }
        assert!((ecm.ocv.eval(at) - ocv(at)).abs() < 0.002, "OCV at {at}");
    }
    // Held out: another current through the same cell.
    let (i2, p2) = drive(n, 5);
    let (v2, fit2) = (
        truth.simulate(&i2, (&p2, None), TS).unwrap(),
        ecm.simulate(&i2, (&p2, None), TS).unwrap(),
    );
    let rms = (v2
        .iter()
        .zip(&fit2)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        / n as f64)
        .sqrt();
    assert!(rms < 0.002, "held-out RMS {rms}");
}

#[test]
fn one_circuit_is_fitted_on_two_records_each_from_rest() {
    // Two records of the same cell over SOC 0.9-0.56 and 0.5-0.16, each from rest: jointly
    // they give one circuit over 0.16-0.9. Joined as one record, the slow stage would
    // carry the first record's end (tens of mV) into the second's start (measured: 0.71 mV
    // RMS residual against 0.50 mV).
    let n = 12_000;
    let truth = truth();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
    let noise = Normal::new(0.0, 0.0005).unwrap();
    let records: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> = [(6, 0.9), (7, 0.5)]
        .into_iter()
        .map(|(seed, start)| {
            let (i, p) = drive_from(n, seed, start);
            let v = truth.simulate(&i, (&p, None), TS).unwrap();
            let v = v.iter().map(|v| v + noise.sample(&mut rng)).collect();
            (i, v, p)
        })
        .collect();
    let borrowed: Vec<_> = records
        .iter()
        .map(|(i, v, p)| (&i[..], &v[..], &p[..], None))
        .collect();
    let settings = EcmSettings {
        stages: 2,
        degree: 2,
        knots: 30,
    };
    let joint = fit_ecm_on_records(&borrowed, TS, settings).unwrap();
    let joined = |k: usize| -> Vec<f64> {
        records
            .iter()
            .flat_map(|r| [&r.0, &r.1, &r.2][k].clone())
            .collect()
    };
    let as_one = fit_ecm(&joined(0), &joined(1), &joined(2), TS, settings).unwrap();
    println!(
        "residual: two records {:.3e} V, joined as one {:.3e} V",
        joint.residual_rms, as_one.residual_rms
    );
    assert!(
        (joint.residual_rms - 0.0005).abs() < 0.00005,
        "{}",
        joint.residual_rms
    );
    assert!(
        as_one.residual_rms > 1.25 * joint.residual_rms,
        "{}",
        as_one.residual_rms
    );
    for at in [0.2, 0.5, 0.85] {
        let relative = |a: f64, b: f64| (a - b).abs() / b.abs();
        assert!(
            relative(joint.r0_at(at, None), truth.r0_at(at, None)) < 0.02,
            "R0 at {at}"
        );
        for stage in 0..2 {
            let r = relative(
                joint.resistance_at(stage, at, None),
                truth.resistance_at(stage, at, None),
            );
            let tau = relative(
                joint.time_constant_at(stage, at, None),
                truth.time_constant_at(stage, at, None),
            );
            assert!(
                r < 0.05 && tau < 0.05,
                "stage {stage} at {at}: R {r}, tau {tau}"
            );
        }
    }
    assert!(fit_ecm_on_records(&[], TS, settings).is_err());
}

#[test]
fn a_circuit_of_two_scheduling_variables_is_recovered_from_a_cool_and_a_warm_record() {
    // The circuit's resistances fall with the temperature T (their last weights, per unit
    // of z = (T - 26) / 4), its time constants do not; a cool and a warm record over the
    // same state of charge, each with a slow swing of 1.5 K.
    let truth = Ecm {
        r0: vec![0.020, -0.004, 0.003, -0.003],
        resistances: vec![
            vec![0.010, -0.003, 0.002, -0.002],
            vec![0.015, -0.006, 0.004, -0.0025],
        ],
        second: Some(EcmSecond {
            centre: 26.0,
            half_range: 4.0,
        }),
        ..truth()
    };
    let n = 12_000;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let noise = Normal::new(0.0, 0.0005).unwrap();
    let records: Vec<[Vec<f64>; 4]> = [(10, 22.0), (11, 30.0)]
        .into_iter()
        .map(|(seed, mean)| {
            let (i, p) = drive(n, seed);
            let t: Vec<f64> = (0..n)
                .map(|k| mean + 1.5 * (k as f64 * TS / 700.0 * std::f64::consts::TAU).sin())
                .collect();
            let v = truth.simulate(&i, (&p, Some(&t)), TS).unwrap();
            let v = v.iter().map(|v| v + noise.sample(&mut rng)).collect();
            [i, v, p, t]
        })
        .collect();
    let borrowed: Vec<_> = records
        .iter()
        .map(|[i, v, p, t]| (&i[..], &v[..], &p[..], Some(&t[..])))
        .collect();
    let settings = EcmSettings {
        stages: 2,
        degree: 2,
        knots: 30,
    };
    let fit = fit_ecm_on_records(&borrowed, TS, settings).unwrap();
    println!("residual {:.3e} V, {:?}", fit.residual_rms, fit.second);
    assert!(
        (fit.residual_rms - 0.0005).abs() < 0.00005,
        "{}",
        fit.residual_rms
    );
    let relative = |a: f64, b: f64| (a - b).abs() / b.abs();
    for (at, t) in [(0.5, 22.0), (0.7, 26.0), (0.85, 30.0)] {
        let r0 = relative(fit.r0_at(at, Some(t)), truth.r0_at(at, Some(t)));
        assert!(r0 < 0.02, "R0 at ({at}, {t}): {r0}");
    }
    // Without the temperature no circuit of 1-3 stages follows the same records to their
    // noise (a fit that makes a resistance negative is refused).
    let alone: Vec<_> = borrowed
        .iter()
        .map(|(i, v, p, _)| (*i, *v, *p, None))
        .collect();
    let soc_only = fit_ecm_by_bic_on_records(&alone, TS, (3, 2, 30));
    println!(
        "the state of charge alone: {:?}",
        soc_only.as_ref().map(|f| f.ecm.residual_rms)
    );
    assert!(
        !soc_only.is_ok_and(|f| f.ecm.residual_rms < 2.0 * fit.residual_rms),
        "a circuit of the state of charge alone follows both records"
    );
    // Some records with the second variable and some without: refused.
    let mixed = [borrowed[0], alone[1]];
    assert!(fit_ecm_on_records(&mixed, TS, settings).is_err());
}
