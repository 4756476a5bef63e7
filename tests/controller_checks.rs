//! Closed-loop measured data: the controller, given or fitted, is checked against the
//! recorded reference, input and output. A given controller that contradicts the data is
//! refused, a fitted one that explains the input poorly warns, and a reference column on
//! open-loop data is said to look open.

use std::path::{Path, PathBuf};

use crate::common::{codes, csv_experiment, example_rows, root, run_text, temp_dir, write_rows};

/// An experiment on `csv` with `[data] reference = "r"` and the `controller` line, if any.
fn closed_loop(csv: &Path, controller: Option<&str>) -> String {
    csv_experiment(csv, Path::new("unused"), |t| {
        let extra = controller.map_or(String::new(), |c| format!("controller = {c}\n"));
        t.replace("[data]\n", &format!("[data]\nreference = \"r\"\n{extra}"))
    })
}

fn example() -> PathBuf {
    root().join("configs/data/example.csv")
}

/// The shipped example's continuous PID (`configs/data/example_source.toml`: the paper's).
const TRUE_PID: &str = "{ kind = \"continuous_pid\", p = 300.0, i = 20.0, d = 10.0 }";

#[test]
fn the_true_controller_passes_with_its_residual_reported() {
    let run = run_text(&closed_loop(&example(), Some(TRUE_PID))).unwrap();
    let residual = run.noise_path.controller_fit_residual.unwrap();
    // The example's loop is this PID on the exact angle, recorded without noise: what is
    // left is the integration's discretisation (20 RK4 steps per sample).
    assert!(residual < 1e-3, "{residual}");
    let found = codes(&run);
    assert!(
        !found.contains(&"controller_mismatch") && !found.contains(&"loop_looks_open"),
        "{found:?}"
    );
}

#[test]
fn a_given_controller_that_contradicts_the_data_is_refused() {
    for (what, table) in [
        (
            "ten times too small",
            "{ kind = \"continuous_pid\", p = 30.0, i = 2.0, d = 1.0 }",
        ),
        (
            "negative",
            "{ kind = \"continuous_pid\", p = -300.0, i = -20.0, d = -10.0 }",
        ),
        (
            "zero",
            "{ kind = \"continuous_pid\", p = 0.0, i = 0.0, d = 0.0 }",
        ),
    ] {
        let err = run_text(&closed_loop(&example(), Some(table)))
            .err()
            .unwrap();
        assert!(
            err.starts_with("[data] controller contradicts the data: u - C (r - y) keeps ")
                && err.contains("% of the input's norm (above 50 %)"),
            "{what}: {err}"
        );
    }
}

#[test]
fn a_fitted_controller_that_explains_the_input_poorly_warns() {
    // The example's continuous PID is not a digital PID at 20 Hz: the best one leaves 76 %.
    let run = run_text(&closed_loop(&example(), None)).unwrap();
    let residual = run.noise_path.controller_fit_residual.unwrap();
    assert!(residual > 0.5, "{residual}");
    assert!(
        codes(&run).contains(&"controller_mismatch"),
        "{:?}",
        codes(&run)
    );
}

#[test]
fn a_reference_column_on_open_loop_data_looks_open() {
    // Open loop: the "reference" is the applied input itself, as a logger would record it.
    let dir = temp_dir("open-with-reference");
    let rows: Vec<[f64; 4]> = example_rows()
        .into_iter()
        .map(|[t, u, y, _]| [t, u, y, u])
        .collect();
    let csv = dir.join("open.csv");
    write_rows(&csv, &rows);
    let run = run_text(&closed_loop(&csv, None)).unwrap();
    assert!(
        codes(&run).contains(&"loop_looks_open"),
        "{:?}",
        codes(&run)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_digital_loop_recorded_with_its_reference_gives_no_controller_warning() {
    // The noisy shipped pendulum: a digital PID on the measured angle, 20 dB sensor noise.
    let config =
        ltvid::pipeline::ExperimentConfig::read(&root().join("configs/pendulum_noisy.toml"))
            .unwrap();
    let record = match config.simulate.unwrap().simulate().unwrap() {
        ltvid::sim::Simulated::Loop(record) => record,
        _ => unreachable!("a pendulum"),
    };
    let dir = temp_dir("digital-loop");
    let rows: Vec<[f64; 4]> = (0..record.t.len())
        .map(|i| [record.t[i], record.u[i], record.y[i], record.r[i]])
        .collect();
    let csv = dir.join("loop.csv");
    write_rows(&csv, &rows);
    let text = closed_loop(&csv, None)
        .replace("band_hz = [0.02, 4.0]", "band_hz = [0.01, 4.0]")
        .replace("length_scale_s = 40.0", "length_scale_s = 80.0");
    let run = run_text(&text).unwrap();
    let residual = run.noise_path.controller_fit_residual.unwrap();
    assert!(residual < 1e-6, "{residual}");
    let found = codes(&run);
    assert!(
        !found.contains(&"controller_mismatch") && !found.contains(&"loop_looks_open"),
        "{found:?}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// One set of controller names: `p, i, d` or `kp, ki, kd`, and `kind = "continuous"` or
/// `"continuous_pid"` (`"digital"` or `"digital_pid"`), in `[data] controller`, the
/// pendulum's and the joint's `[simulate.controller]` alike (issue 38, item 2).
#[test]
fn every_controller_takes_either_spelling_of_its_gains_and_kind() {
    use ltvid::estimator::Controller;
    use ltvid::sim::{DigitalPid, PendulumPid};
    let data = |text: &str| toml::from_str::<Controller>(text).unwrap();
    for (one, other) in [
        (
            "kind = \"continuous_pid\"\np = 300.0\ni = 20.0\nd = 10.0",
            "kind = \"continuous\"\nkp = 300.0\nki = 20.0\nkd = 10.0",
        ),
        (
            "kind = \"digital_pid\"\np = 95.0\ni = 180.0\nd = 6.6\nderivative_filter_hz = 100.0\ndelay_samples = 1",
            "kind = \"digital\"\nkp = 95.0\nki = 180.0\nkd = 6.6\nderivative_filter_hz = 100.0\ndelay_samples = 1",
        ),
    ] {
        assert_eq!(data(one), data(other), "{one} / {other}");
    }
    let pendulum = |text: &str| toml::from_str::<PendulumPid>(text).unwrap();
    assert_eq!(
        pendulum("kind = \"digital\"\np = 300.0\ni = 20.0\nd = 10.0"),
        pendulum("kind = \"digital_pid\"\nkp = 300.0\nki = 20.0\nkd = 10.0")
    );
    assert_ne!(pendulum("kp = 301.0"), pendulum("kp = 300.0"));
    let joint = |text: &str| toml::from_str::<DigitalPid>(text).unwrap();
    assert_eq!(
        joint("kp = 90.0\nki = 100.0\nkd = 5.0"),
        joint("p = 90.0\ni = 100.0\nd = 5.0")
    );
    // Both spellings of one gain at once are refused, not silently merged.
    assert!(toml::from_str::<DigitalPid>("kp = 90.0\np = 91.0").is_err());
}
