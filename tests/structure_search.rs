//! The structure search (`[model]` lists, `input_intersample = "auto"`; `docs/method.md`,
//! "Choosing the structure") picks the truth's structure on the shipped simulations.

use crate::common;

use crate::common::{codes, run_text};
use ltvid::estimator::Coefficient;

/// The shipped experiment `file` with `edit` applied to its text, run (no files written).
fn run_edited(file: &str, edit: impl Fn(String) -> String) -> ltvid::pipeline::RunOutput {
    let text = std::fs::read_to_string(common::root().join("configs").join(file)).unwrap();
    let edited = edit(text.clone());
    assert_ne!(edited, text, "{file}: the edit changed nothing");
    run_text(&edited).unwrap()
}

#[test]
fn the_pendulum_gets_its_orders_and_varying_set_among_18_candidates() {
    let run = run_edited("pendulum.toml", |t| {
        t.replace(
            "na = 2\nnb = 0\nvarying = [\"a0\"]",
            "na = [1, 2, 3]\nnb = [0, 1]\nvarying = [[], [\"a0\"], [\"a0\", \"a1\"]]",
        )
    });
    let search = run.structure_search.as_ref().unwrap();
    assert_eq!(search.candidates.len(), 18);
    let chosen = &search.chosen().structure;
    assert_eq!(
        chosen.label(),
        "na=2 nb=0 fixed=b0 varying={a0} band_limited"
    );
    // The run goes on with the chosen structure.
    assert_eq!(
        run.estimate.coefficients(),
        [
            Coefficient::a(0),
            Coefficient::a(1),
            Coefficient::a(2),
            Coefficient::b(0)
        ]
    );
    // na = 3 explains the output as well (a3 cannot be told from 0): parsimony, no warning.
    assert!(codes(&run).is_empty(), "{:?}", codes(&run));
    let runner = search.candidates[search.runner_up.unwrap()]
        .as_ref()
        .unwrap();
    assert_eq!(runner.structure.na, 3);
    assert!(search.margin().unwrap().abs() < ltvid::pipeline::model::search::UNDECIDED_MARGIN);
}

/// The chosen candidate's fit, simulation and residual tests serve the rest of the run as
/// the search scored them; they must be what a run of that structure alone gives, to the
/// bit (closed loop, GTLS: the noisy pendulum, with its open-loop fit and validation record).
#[test]
fn the_chosen_candidate_is_the_run_of_its_structure_alone() {
    let single = run_text(
        &std::fs::read_to_string(common::root().join("configs/pendulum_noisy.toml")).unwrap(),
    )
    .unwrap();
    let searched = run_edited("pendulum_noisy.toml", |t| {
        t.replace(
            "varying = [\"a0\"]",
            "varying = [[\"a0\"], [\"a0\", \"a1\"]]",
        )
    });
    let search = searched.structure_search.as_ref().unwrap();
    assert_eq!(search.chosen().structure.varying, ["a0"]);
    let times: Vec<f64> = (0..50).map(|i| i as f64 * 7.9).collect();
    for coefficient in single.estimate.coefficients() {
        for t in &times {
            assert_eq!(
                searched.estimate.coefficient(coefficient, *t).unwrap(),
                single.estimate.coefficient(coefficient, *t).unwrap(),
                "{coefficient} at {t} s"
            );
        }
    }
    assert_eq!(searched.fit_estimation, single.fit_estimation);
    assert_eq!(searched.fit_validation, single.fit_validation);
    assert!(single.fit_open_loop.is_some());
    assert_eq!(searched.fit_open_loop, single.fit_open_loop);
    assert_eq!(searched.simulated, single.simulated);
    assert_eq!(searched.residual_tests, single.residual_tests);
    assert_eq!(
        searched.validation_residual_tests,
        single.validation_residual_tests
    );
    assert_eq!(searched.coefficients, single.coefficients);
}

#[test]
fn auto_intersample_follows_the_controller() {
    // The continuous PID's force is band-limited; the digital PID's is held.
    for (file, expected) in [
        ("pendulum.toml", "band_limited"),
        ("pendulum_noisy.toml", "zoh"),
    ] {
        let run = run_edited(file, |t| {
            let start = t.find("input_intersample = ").unwrap();
            let end = start + t[start..].find('\n').unwrap();
            format!("{}input_intersample = \"auto\"{}", &t[..start], &t[end..])
        });
        let search = run.structure_search.as_ref().unwrap();
        let label = search.chosen().structure.label();
        assert!(label.ends_with(expected), "{file}: {label}");
        assert!(codes(&run).is_empty(), "{file}: {:?}", codes(&run));
    }
}

#[test]
fn equivalent_normalisations_are_not_called_undecided() {
    // With nb = 0 and both constant, a2 = 1 and b0 = 1 give the same transfer functions:
    // the search picks one and says nothing.
    let run = run_edited("pendulum.toml", |t| {
        t.replace("fixed = \"b0\"", "fixed = [\"b0\", \"a<na>\"]")
    });
    let search = run.structure_search.as_ref().unwrap();
    assert_eq!(search.candidates.len(), 2);
    assert!(search.runner_up_difference().unwrap() < 0.01);
    assert!(codes(&run).is_empty(), "{:?}", codes(&run));
}

#[test]
fn a_search_in_large_signal_mode_is_refused_by_name() {
    let text = std::fs::read_to_string(common::root().join("configs/pendulum.toml")).unwrap();
    let text = text
        .replace("na = 2\n", "na = [2, 3]\n")
        .replace("mode = \"small_signal\"", "mode = \"large_signal\"");
    let err = run_text(&text).err().unwrap();
    assert!(
        err.contains("set [detrend] mode = \"small_signal\""),
        "{err}"
    );
}

/// Exact open-loop data of `ode` (8000 samples at 20 Hz, a 100-s multisine on all lines of
/// [0.02, 4] Hz, white output noise 60 dB below the output), searched with `model` as the
/// `[model]` table.
fn search_exact(
    ode: &ltvid::sim::GeneralLtv<'_>,
    name: &str,
    model: &str,
) -> ltvid::pipeline::model::search::StructureSearch {
    use rand::SeedableRng;
    use rand_distr::Distribution;
    let (n, ts) = (8000, 0.05);
    let mut spec = ltvid::signals::MultisineSpec::new(100.0, [0.02, 4.0], 1.0);
    spec.sample_rate_hz = 20.0;
    let (u, y) = ltvid::sim::simulate_general_ltv(ode, &spec.design().unwrap(), n, ts, 4).unwrap();
    let rms = (y.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    let normal = rand_distr::Normal::new(0.0, 1e-3 * rms).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(19);
    let dir = common::temp_dir(&format!("exact-{name}"));
    let csv = dir.join("record.csv");
    let rows: Vec<[f64; 4]> = (0..n)
        .map(|i| [i as f64 * ts, u[i], y[i] + normal.sample(&mut rng), 0.0])
        .collect();
    common::write_rows(&csv, &rows);
    let text = format!(
        r#"name = "{name}"
[data]
csv = "{}"
[detrend]
mode = "small_signal"
[model]
{model}
[estimator]
band_hz = [0.02, 4.0]
length_scale_s = 100.0
[analysis]
figures = false
"#,
        csv.display()
    );
    let run = run_text(&text).unwrap();
    run.structure_search.unwrap()
}

#[test]
fn exact_ltv_data_of_three_structures_get_their_orders_and_varying_sets() {
    use std::f64::consts::PI;
    let slow = |t: f64| (2.0 * PI * t / 400.0).cos();
    let cases: Vec<(&str, ltvid::sim::GeneralLtv<'_>, &str)> = vec![
        (
            "a0",
            ltvid::sim::GeneralLtv {
                a: vec![
                    Box::new(move |t| 4.0 + 2.0 * slow(t)),
                    Box::new(|_| 0.6),
                    Box::new(|_| 1.0),
                ],
                b: vec![Box::new(|_| 1.0)],
            },
            "na=2 nb=0 fixed=b0 varying={a0} band_limited",
        ),
        (
            "a0a1",
            ltvid::sim::GeneralLtv {
                a: vec![
                    Box::new(move |t| 4.0 + 2.0 * slow(t)),
                    Box::new(move |t| 0.6 + 0.3 * (2.0 * PI * t / 400.0).sin()),
                    Box::new(|_| 1.0),
                ],
                b: vec![Box::new(|_| 1.0)],
            },
            "na=2 nb=0 fixed=b0 varying={a0,a1} band_limited",
        ),
        (
            "a0b0",
            ltvid::sim::GeneralLtv {
                a: vec![Box::new(move |t| 2.0 + 0.5 * slow(t)), Box::new(|_| 1.0)],
                b: vec![
                    Box::new(move |t| 1.5 + 0.4 * (2.0 * PI * t / 400.0).sin()),
                    Box::new(|_| 0.5),
                ],
            },
            "na=1 nb=1 fixed=a1 varying={a0,b0} band_limited",
        ),
    ];
    for (name, ode, truth) in &cases {
        let search = search_exact(ode, name, "na = [1, 2]\nnb = [0, 1]\nvarying = \"search\"");
        assert_eq!(search.candidates.len(), 36, "{name}");
        let chosen = &search.chosen().structure;
        println!(
            "{name}: chosen {} among {}",
            chosen.label(),
            search.candidates.len()
        );
        for row in search.candidates.iter().flatten() {
            println!(
                "  {}: C {:.1}, fit {:.5}, rho {:.2}, p {}",
                row.structure.label(),
                row.criterion(),
                row.fit_estimation,
                row.input_correlation.0,
                row.unknowns
            );
        }
        assert_eq!(chosen.label(), *truth, "{name}");
    }
}

#[test]
fn the_joint_gets_its_varying_set_among_all_subsets() {
    // 60 s of the joint's 200 s ramp, as `reproduce --quick`: a0 and a1 vary (gravity and
    // friction along the angle), a2 (the inertia) does not.
    let run = run_edited("rrr_arm.toml", |t| {
        t.replace("duration_s = 200.0", "duration_s = 60.0")
            .replace("varying = [\"a0\", \"a1\"]", "varying = \"search\"")
    });
    let search = run.structure_search.as_ref().unwrap();
    assert_eq!(search.candidates.len(), 8);
    assert_eq!(
        search.chosen().structure.label(),
        "na=2 nb=0 fixed=b0 varying={a0,a1} zoh"
    );
}

#[test]
fn beyond_64_subsets_the_search_goes_stepwise_and_still_finds_the_truth() {
    // Orders 1-3 x input orders 0-1: 2^2 + 2^3 + 2^3 + 2^4 + 2^4 + 2^5 = 84 subsets, so
    // the varying set is searched stepwise from each of the 6 orders.
    use std::f64::consts::PI;
    let ode = ltvid::sim::GeneralLtv {
        a: vec![
            Box::new(|t| 2.0 + 0.5 * (2.0 * PI * t / 400.0).cos()),
            Box::new(|_| 1.0),
        ],
        b: vec![
            Box::new(|t| 1.5 + 0.4 * (2.0 * PI * t / 400.0).sin()),
            Box::new(|_| 0.5),
        ],
    };
    let search = search_exact(
        &ode,
        "stepwise",
        "na = [1, 2, 3]\nnb = [0, 1]\nvarying = \"search\"",
    );
    assert!(search.candidates.len() < 84, "{}", search.candidates.len());
    assert_eq!(
        search.chosen().structure.label(),
        "na=1 nb=1 fixed=a1 varying={a0,b0} band_limited"
    );
}
