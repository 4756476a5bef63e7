//! Warnings on doubtful results: each is triggered by a case that passed silently before the
//! warning existed (or built to
//! cross its documented threshold), and the shipped experiments give none.

use std::path::{Path, PathBuf};

use crate::common::{
    battery_rows, codes, csv_experiment, example_rows, root, run_text, temp_dir, write_rows,
};
use ltvid::pipeline::checks::{ResultView, on_result};
use ltvid::pipeline::{ExperimentConfig, RunOutput, run_experiment};
use ltvid::signals::MultisineSpec;
use num_complex::Complex64;

fn example() -> PathBuf {
    root().join("configs/data/example.csv")
}

/// Run the example edited by `edit` (on the CSV `csv`).
fn run_on(csv: &Path, edit: impl Fn(String) -> String) -> RunOutput {
    run_text(&csv_experiment(csv, &PathBuf::from("unused"), edit)).unwrap()
}

/// The example's rows transformed by `f`, written into `dir/name`.
fn variant(dir: &Path, name: &str, f: impl Fn(usize, [f64; 4]) -> [f64; 4]) -> PathBuf {
    let rows: Vec<[f64; 4]> = example_rows()
        .into_iter()
        .enumerate()
        .map(|(i, r)| f(i, r))
        .collect();
    let path = dir.join(name);
    write_rows(&path, &rows);
    path
}

/// An edit of an experiment's text.
type Edit = fn(String) -> String;

fn has(run: &RunOutput, code: &str) -> bool {
    codes(run).contains(&code)
}

/// The run's warning `code` (the test fails, listing the warnings, when there is none).
fn warning<'a>(run: &'a RunOutput, code: &str) -> &'a ltvid::pipeline::warning::Warning {
    run.warnings
        .iter()
        .find(|w| w.code == code)
        .unwrap_or_else(|| panic!("no {code}: {:?}", run.warnings))
}

#[test]
fn an_input_without_power_in_the_band_is_named() {
    let dir = temp_dir("not-exciting");
    // u = 5: coefficients of 1e-16 and exit 0 before; now a warning.
    let run = run_on(
        &variant(&dir, "const.csv", |_, [t, _, y, r]| [t, 5.0, y, r]),
        |t| t,
    );
    assert!(has(&run, "input_not_exciting"), "{:?}", run.warnings);
    // u = 0 failed with an unrelated message; now the error names the input first.
    let text = csv_experiment(
        &variant(&dir, "zero.csv", |_, [t, _, y, r]| [t, 0.0, y, r]),
        &dir.join("run"),
        |t| t,
    );
    let err = run_text(&text).map(|_| ()).unwrap_err();
    assert!(
        err.contains("the input has almost no power in the band"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_output_equal_to_the_input_is_named() {
    // What else such a degenerate record gives (NaN, or finite nonsense that does not
    // converge) is rounding's accident; the non-finite rule is tested on its conditions in
    // `the_result_rules_fire_on_their_conditions`.
    let dir = temp_dir("equal");
    let run = run_on(
        &variant(&dir, "equal.csv", |_, [t, _, y, r]| [t, y, y, r]),
        |t| t,
    );
    assert!(has(&run, "input_equals_output"), "{:?}", run.warnings);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_poor_fit_is_named() {
    let dir = temp_dir("poor-fit");
    // Uniform pseudo-noise of std 0.3 rad on y (about 0 dB against the detrended output).
    let noise = |i: usize| ((i as f64 * 12.9898).sin() * 43758.5453).fract() * 0.3 * 3f64.sqrt();
    let run = run_on(
        &variant(&dir, "noisy.csv", |i, [t, u, y, r]| [t, u, y + noise(i), r]),
        |t| t,
    );
    let fit = run.fit_estimation.unwrap();
    assert!(fit < 0.3, "fit {fit}");
    assert!(has(&run, "poor_fit"), "{:?}", run.warnings);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_exponentially_growing_record_is_named() {
    // An open-loop unstable system (a0 < 0: a pole at +0.092 1/s) grows 1e7-fold in 200 s.
    let mut spec = MultisineSpec::new(100.0, [0.02, 4.0], 1.0);
    spec.sample_rate_hz = 20.0;
    let multisine = spec.design().unwrap();
    let ode = ltvid::sim::LtvOde {
        a2: 1.0,
        a1: &|_| 1.0,
        a0: &|_| -0.1,
        pid: None,
    };
    let (u, y) = ltvid::sim::simulate_ltv(&ode, &multisine, 4000, 0.05, 4).unwrap();
    let dir = temp_dir("unstable");
    let rows: Vec<[f64; 4]> = (0..4000)
        .map(|i| [i as f64 * 0.05, u[i], y[i], 0.0])
        .collect();
    write_rows(&dir.join("unstable.csv"), &rows);
    // Least squares returned coefficients of ~1e-7 and exit 0: now with a warning.
    let run = run_on(&dir.join("unstable.csv"), |t| {
        t.replace(
            "length_scale_s = 40.0",
            "length_scale_s = 40.0\nmethod = \"ls\"",
        )
    });
    assert!(has(&run, "unstable_growth"), "{:?}", run.warnings);
    // With the default GTLS, the noise check sees no sensor noise above the band (the
    // record is noiseless) and keeps least squares: the same warning.
    let run = run_on(&dir.join("unstable.csv"), |t| t);
    assert!(run.estimate.diagnostics.gtls_skipped);
    assert!(has(&run, "unstable_growth"), "{:?}", run.warnings);
    // GTLS trusted as it is: its later passes turn the matrix indefinite, so it keeps the
    // last pass that solved and says that it did not converge, next to the same warning.
    let text = csv_experiment(&dir.join("unstable.csv"), &dir.join("run"), |t| {
        t.replace(
            "length_scale_s = 40.0",
            "length_scale_s = 40.0\nnoise_check = \"off\"",
        )
    });
    let run = run_text(&text).unwrap();
    assert!(!run.estimate.diagnostics.gtls_converged);
    for code in ["unstable_growth", "gtls_not_converged"] {
        assert!(has(&run, code), "{code}: {:?}", run.warnings);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn settings_near_their_limits_are_named() {
    let cases: [(&str, Edit); 6] = [
        // l f_min = 12 x 0.02 = 0.24 < 0.5.
        ("length_scale_short", |t| {
            t.replace("length_scale_s = 40.0", "length_scale_s = 12.0")
        }),
        // A 3-bin band with constant coefficients and no extra terms: 6 equations, 3 unknowns.
        ("few_equations", |t| {
            t.replace(
                "band_hz = [0.02, 4.0]",
                "band_hz = [0.02, 0.03]\ntransient_terms = 0\nsmooth_term = false",
            )
            .replace("varying = [\"a0\"]", "varying = []")
        }),
        ("iwls_not_converged", |t| {
            t.replace(
                "length_scale_s = 40.0",
                "length_scale_s = 40.0\niwls_iterations = 1",
            )
        }),
        ("detrend_at_limit", |t| {
            t.replace(
                "[model]",
                "[detrend]\nterms = \"auto\"\nmax_terms = 1\n[model]",
            )
        }),
        // 18 transient terms: condition 1.5e13.
        ("ill_conditioned", |t| {
            t.replace(
                "length_scale_s = 40.0",
                "length_scale_s = 40.0\ntransient_terms = 18",
            )
        }),
        ("output_points_clamped", |t| {
            t.replace(
                "figures = false",
                "figures = false\noutput_points = 1000000",
            )
        }),
    ];
    for (code, edit) in cases {
        let run = run_on(&example(), edit);
        assert!(has(&run, code), "{code}: {:?}", run.warnings);
    }
}

#[test]
fn a_cancelling_pole_zero_pair_is_named() {
    // The example is second order without zeros: order 3/1 adds a pair that cancels.
    let run = run_on(&example(), |t| t.replace("na = 2", "na = 3\nnb = 1"));
    assert!(has(&run, "pole_zero_cancellation"), "{:?}", run.warnings);
}

#[test]
fn the_result_rules_fire_on_their_conditions() {
    // The rules of `on_result` on a clean run with one condition changed at a time.
    let config = ExperimentConfig::read(&root().join("configs/example_csv.toml")).unwrap();
    let run = run_experiment(&config, &mut |_| {}).unwrap();
    let view = |run: &RunOutput, poles: &ltvid::analysis::PoleTracks| {
        on_result(&ResultView {
            config: &config,
            estimate: &run.estimate,
            poles,
            zeros: &[],
            fits: [run.fit_estimation, run.fit_validation],
            detrend_terms: run.detrend_terms,
            residual_tests: run.residual_tests.as_ref(),
            open_loop: true,
        })
    };
    assert!(view(&run, &run.poles).is_empty());
    let mut stalled = run_experiment(&config, &mut |_| {}).unwrap();
    stalled.estimate.diagnostics.gtls_converged = false;
    stalled.estimate.diagnostics.gtls_passes = 20;
    let codes: Vec<_> = view(&stalled, &stalled.poles)
        .iter()
        .map(|w| w.code)
        .collect();
    assert_eq!(codes, ["gtls_not_converged"]);
    // An undamped frozen pole pair: real part 1e-4 +- 1e-2, imaginary part 2 +- 1e-2.
    let mut undamped = run.poles.clone();
    for b in 0..2 {
        let sign = if b == 0 { 1.0 } else { -1.0 };
        undamped.branches[b][5] = Complex64::new(1e-4, sign * 2.0);
        undamped.std_re[b][5] = 1e-2;
        undamped.std_im[b][5] = 1e-2;
    }
    let codes: Vec<_> = view(&run, &undamped).iter().map(|w| w.code).collect();
    assert_eq!(codes, ["imaginary_axis"]);
    // Non-finite results: a pole, the fit, the evidence, each named.
    let mut nan_pole = run.poles.clone();
    nan_pole.branches[0][3] = Complex64::new(f64::NAN, 0.0);
    let found = view(&run, &nan_pole);
    assert_eq!(found.len(), 1, "{found:?}");
    assert_eq!(found[0].code, "non_finite_result");
    assert!(found[0].message.contains("frozen poles"), "{found:?}");
    let mut nan_fit = run_experiment(&config, &mut |_| {}).unwrap();
    nan_fit.fit_estimation = Some(f64::NAN);
    nan_fit.estimate.diagnostics.log_evidence = f64::INFINITY;
    let found = view(&nan_fit, &nan_fit.poles);
    let codes: Vec<_> = found.iter().map(|w| w.code).collect();
    assert_eq!(
        codes,
        ["non_finite_result", "non_finite_result"],
        "{found:?}"
    );
    assert!(
        found[0].message.contains("estimation record is NaN"),
        "{found:?}"
    );
    assert!(found[1].message.contains("log evidence = inf"), "{found:?}");
    // IWLS stopped with the coefficients still moving by less than a tenth of their
    // posterior std: no warning (more passes would change nothing that can be told).
    let mut unconverged = run_experiment(&config, &mut |_| {}).unwrap();
    unconverged.estimate.diagnostics.converged = false;
    unconverged.estimate.diagnostics.last_relative_change = 1e-12;
    assert!(view(&unconverged, &unconverged.poles).is_empty());
    // Moving by half their size: the advice follows the residual tests.
    unconverged.estimate.diagnostics.last_relative_change = 0.5;
    let advice = |run: &RunOutput| -> Vec<(&'static str, String)> {
        view(run, &run.poles)
            .into_iter()
            .map(|w| (w.code.as_str(), w.message))
            .collect()
    };
    let found = advice(&unconverged);
    assert_eq!(found.len(), 1);
    assert!(found[0].1.ends_with(": raise iwls_iterations"), "{found:?}");
    let tests = unconverged.residual_tests.as_mut().unwrap();
    tests.input_correlation = 2.0 * tests.input_correlation_bound;
    tests.input_correlation_lag = 3;
    let found = advice(&unconverged);
    let codes: Vec<_> = found.iter().map(|f| f.0).collect();
    assert_eq!(
        codes,
        ["residual_correlates_with_input", "iwls_not_converged"]
    );
    assert!(
        found[0]
            .1
            .starts_with("the residual correlates with the input 3 samples"),
        "{found:?}"
    );
    assert!(
        found[1].1.contains("more iterations will not fix it"),
        "{found:?}"
    );
    assert!(found[0].1.contains("a time skew"), "{found:?}");
    // The peak beyond a logger's skew but inside the search: dynamics at that time scale.
    let tests = unconverged.residual_tests.as_mut().unwrap();
    tests.input_correlation_lag = 40;
    let found = advice(&unconverged);
    assert!(!found[0].1.contains("a time skew between"), "{found:?}");
    assert!(
        found[0]
            .1
            .contains("40 samples back, beyond a logger's skew"),
        "{found:?}"
    );
    // The peak at the last lag searched: no skew suggested, slow dynamics instead.
    let tests = unconverged.residual_tests.as_mut().unwrap();
    tests.input_correlation_lag = tests.lags;
    let found = advice(&unconverged);
    assert!(!found[0].1.contains("a time skew between"), "{found:?}");
    assert!(
        found[0]
            .1
            .contains("the peak sits at the last lag searched"),
        "{found:?}"
    );
    // An outlier.
    let tests = unconverged.residual_tests.as_mut().unwrap();
    tests.input_correlation = 0.0;
    tests.peak_factor = 45.0;
    let codes: Vec<_> = advice(&unconverged).iter().map(|f| f.0).collect();
    assert_eq!(codes, ["residual_outlier", "iwls_not_converged"]);
}

#[test]
fn the_shipped_experiments_give_no_warning() {
    for file in [
        "example_csv.toml",
        "pendulum.toml",
        "pendulum_noisy.toml",
        "rrr_arm.toml",
        "battery.toml",
    ] {
        let config = ExperimentConfig::read(&root().join("configs").join(file)).unwrap();
        let run = run_experiment(&config, &mut |_| {}).unwrap();
        assert!(run.warnings.is_empty(), "{file}: {:?}", run.warnings);
    }
}

#[test]
fn fixing_a_small_term_is_named_when_the_residual_fails() {
    // The pendulum with a1 = 1 fixed (its true value): the linearisation error shrinks
    // a2 and b0 together by 22 % (a2 / b0 stays 10), and the residual test says so.
    let mut config = ExperimentConfig::read(&root().join("configs/pendulum.toml")).unwrap();
    config.analysis.figures = false;
    config.analysis.validation = false;
    config.model.fixed = Some("a1".into());
    let run = run_experiment(&config, &mut |_| {}).unwrap();
    let warning = warning(&run, "residual_correlates_with_input");
    assert!(
        warning
            .message
            .contains("the normalisation (fixed = \"a1\""),
        "{}",
        warning.message
    );
}

/// A closed loop longer than the dense simulation's limit (the pendulum for 1000 s: 3991
/// bins, above 2048), whose frozen plant is unstable on part of the turn. The open-loop
/// comparison's GMRES stalls with the 8-bin preconditioner and converges with the wider
/// one (it was left out before: `ltvid_analysis::simulate::WIDE_BANDWIDTH`): an open-loop
/// simulation of an unstable plant fits 0.087, and the fit through the loop stands. The
/// same record as a CSV without its controller is simulated in open loop: `poor_fit`
/// then says that the model is unstable and how to close the loop.
#[test]
fn a_long_closed_loop_keeps_its_fit_beside_its_open_loop_comparison() {
    let mut config = ExperimentConfig::read(&root().join("configs/pendulum.toml")).unwrap();
    config.analysis.figures = false;
    config.analysis.validation = false;
    config.baseline.windows = false;
    match config.simulate.as_mut() {
        Some(ltvid::sim::Experiment::Pendulum(e)) => e.duration_s = 1000.0,
        _ => unreachable!("the shipped pendulum is simulated"),
    }
    let run = run_experiment(&config, &mut |_| {}).unwrap();
    assert!(run.estimate.diagnostics.bins.len() > ltvid::analysis::MAX_DENSE_BINS);
    let fit = run
        .fit_estimation
        .unwrap_or_else(|| panic!("no fit: {:?}", run.warnings));
    assert!(fit > 0.95, "closed-loop fit {fit}");
    let open_loop = run.fit_open_loop.expect("the open loop is simulated");
    assert!((0.0..0.3).contains(&open_loop), "{open_loop}");
    assert!(!has(&run, "fit_not_computed"), "{:?}", run.warnings);
    assert!(!has(&run, "poor_fit"), "{:?}", run.warnings);

    let dir = temp_dir("long-open-loop");
    let rows: Vec<[f64; 4]> = (0..run.t.len())
        .map(|i| [run.t[i], run.u[i], run.y[i], 0.0])
        .collect();
    let csv = dir.join("record.csv");
    write_rows(&csv, &rows);
    let open = run_on(&csv, |text| {
        text.replace("band_hz = [0.02, 4.0]", "band_hz = [0.01, 4.0]")
            .replace("length_scale_s = 40.0", "length_scale_s = 80.0")
    });
    let warning = warning(&open, "poor_fit");
    assert!(
        warning.message.contains("unstable on part of the record")
            && warning.message.contains("[data] reference"),
        "{}",
        warning.message
    );
}

/// `docs/experiment.md` "Warnings" lists exactly the codes of `WarningCode`, in its order:
/// a code added to the enum without its row, or a row naming a code the program cannot
/// raise, fails here.
#[test]
fn the_docs_table_lists_every_warning_code() {
    let docs = std::fs::read_to_string(root().join("docs/experiment.md")).unwrap();
    let section = docs.split("## Warnings").nth(1).unwrap();
    let table: Vec<&str> = section
        .lines()
        .filter_map(|l| l.strip_prefix("| `"))
        .filter_map(|l| l.split('`').next())
        .collect();
    let codes: Vec<&str> = ltvid::pipeline::warning::WarningCode::ALL
        .iter()
        .map(|c| c.as_str())
        .collect();
    assert_eq!(table, codes);
    // The names are what summary.json writes.
    for code in ltvid::pipeline::warning::WarningCode::ALL {
        assert_eq!(serde_json::to_value(code).unwrap(), code.as_str());
    }
}

/// The input's sign flipped makes the pendulum's inertia negative (`a2 = -10`): with
/// `[model] expect = { a2 = "positive" }` the run says so; the record as logged passes.
#[test]
fn a_coefficient_of_the_unexpected_sign_is_named() {
    let dir = temp_dir("warn-sign");
    let flipped = variant(&dir, "flipped.csv", |_, [t, u, y, r]| [t, -u, y, r]);
    let expect = |t: String| {
        t.replace(
            "varying = [\"a0\"]",
            "varying = [\"a0\"]\nexpect = { a2 = \"positive\", a1 = \"positive\" }",
        )
    };
    let run = run_on(&flipped, expect);
    let messages: Vec<&str> = run
        .warnings
        .iter()
        .filter(|w| w.code == "unexpected_sign")
        .map(|w| w.message.as_str())
        .collect();
    assert_eq!(messages.len(), 2, "{messages:?}");
    assert!(
        messages[0].starts_with("a1 is expected positive"),
        "{messages:?}"
    );
    assert!(
        messages[1].starts_with("a2 is expected positive"),
        "{messages:?}"
    );
    assert!(!has(&run_on(&example(), expect), "unexpected_sign"));
    // Without the expectation nothing is known about the sign.
    assert!(!has(&run_on(&flipped, |t| t), "unexpected_sign"));
    // A name that is no coefficient is refused when the file is read.
    let text = csv_experiment(&example(), &dir.join("run"), |t| {
        t.replace(
            "varying = [\"a0\"]",
            "varying = [\"a0\"]\nexpect = { mass = \"positive\" }",
        )
    });
    let err = run_text(&text).map(|_| ()).unwrap_err();
    assert!(err.contains("expect") && err.contains("mass"), "{err}");
}

/// The battery stand-in through a CSV with the current's sign flipped (charge positive):
/// the frozen impedance's real part is negative everywhere, which no cell gives; with the
/// voltage averaged over 8 samples (a logger's filter: 0.175 s of lag, past -90 degrees at
/// the band's top), it is negative at the top frequencies only; as logged, nowhere.
#[test]
fn an_impedance_with_a_negative_real_part_is_named() {
    let dir = temp_dir("warn-passive");
    let mut spec = MultisineSpec::new(200.0, [0.005, 2.0], 0.15);
    spec.sample_rate_hz = 20.0;
    let record = ltvid::sim::BatteryExperiment::new(spec).simulate().unwrap();
    let run_with = |rows: Vec<[f64; 4]>, name: &str| {
        let csv = dir.join(name);
        write_rows(&csv, &rows);
        run_on(&csv, |t| {
            t.replace(
                "[model]\nna = 2\nvarying = [\"a0\"]",
                "[model]\nna = 2\nnb = 2\nfixed = \"a2\"\nvarying = [\"a0\", \"b0\"]",
            )
            .replace("csv = ", "scheduling = \"r\"\ncsv = ")
            .replace("band_hz = [0.02, 4.0]", "band_hz = [0.005, 2.0]")
            .replace(
                "length_scale_s = 40.0",
                "length_scale_s = 260.0\nweighting = \"output_error\"",
            )
            .replace(
                "figures = false",
                "figures = false\nimpedance = \"minus_b_over_a\"",
            )
        })
    };
    let flipped = run_with(battery_rows(&record, -1.0), "flipped.csv");
    let found = warning(&flipped, "impedance_not_passive");
    assert!(
        found.message.contains("100 % of its points"),
        "{}",
        found.message
    );
    let logged = battery_rows(&record, 1.0);
    let width = 8;
    let averaged: Vec<[f64; 4]> = (0..logged.len())
        .map(|i| {
            let window = &logged[i.saturating_sub(width - 1)..=i];
            let mean = window.iter().map(|row| row[2]).sum::<f64>() / window.len() as f64;
            [logged[i][0], logged[i][1], mean, logged[i][3]]
        })
        .collect();
    let averaged = run_with(averaged, "averaged.csv");
    let found = warning(&averaged, "impedance_not_passive");
    assert!(
        found.message.contains("of its frequencies") && found.message.contains("filter"),
        "{}",
        found.message
    );
    assert!(!has(
        &run_with(logged, "logged.csv"),
        "impedance_not_passive"
    ));
}

/// The joint stand-in with a coefficient that truly varies declared constant (nothing
/// varying, or only `a0`: `a1` runs 0.40-0.76), or with a length scale far longer than the
/// record: the fit through the loop and the residual test pass, but the quarters fitted
/// alone contradict the estimate (`local_fit_disagrees`, naming the coefficient).
#[test]
fn a_coefficient_that_cannot_follow_the_record_is_named() {
    let text = std::fs::read_to_string(root().join("configs/rrr_arm.toml")).unwrap();
    let cases = [
        (
            "varying = [\"a0\", \"a1\"]",
            "varying = []",
            "a0 is",
            "declared constant",
        ),
        (
            "varying = [\"a0\", \"a1\"]",
            "varying = [\"a0\"]",
            "a1 is",
            "declared constant",
        ),
        (
            "length_scale_s = 44.0",
            "length_scale_s = 1e6",
            "a0 is",
            "cannot follow the record",
        ),
    ];
    for (from, to, coefficient, reason) in cases {
        assert!(text.contains(from));
        let edited = text
            .replace(from, to)
            .replace("windows = true", "windows = false");
        let config =
            ExperimentConfig::from_toml(&edited, "joint.toml", &root().join("configs")).unwrap();
        let run = run_experiment(&config, &mut |_| {}).unwrap();
        let found: Vec<&str> = run
            .warnings
            .iter()
            .filter(|w| w.code == "local_fit_disagrees")
            .map(|w| w.message.as_str())
            .collect();
        assert!(
            found
                .iter()
                .any(|m| m.starts_with(coefficient) && m.contains(reason)),
            "{to}: {found:?}"
        );
    }
}
