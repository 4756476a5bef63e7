//! Narrowband output between the excitation's lines (`[estimator] tones_hz`): the battery
//! stand-in with an OCV ripple swept through in time (`[simulate.cell] ocv_ripple_v`, 0.02
//! SOC per period: 72 s at 1C, 0.0139 Hz, between the lines at 0.010 and 0.015 Hz). The
//! slow-part issue's goal for the shipped search: median <= 2 % at every SOC and max <= 8 %
//! frozen-impedance error.

use crate::common;

use ltvid::pipeline::RunOutput;

/// `configs/battery.toml` with an OCV ripple of `ripple_v` and `extra` added to
/// `[estimator]`.
fn battery_with_ripple(ripple_v: f64, extra: &str) -> RunOutput {
    let text = std::fs::read_to_string(common::root().join("configs/battery.toml"))
        .unwrap()
        .replace(
            "diffusion_time_constant_s = [0.1, 2.2, 46.0, 1000.0]\n",
            &format!(
                "diffusion_time_constant_s = [0.1, 2.2, 46.0, 1000.0]\nocv_ripple_v = {ripple_v:e}\n"
            ),
        )
        .replace("[estimator]\n", &format!("[estimator]\n{extra}\n"))
        .replace("[analysis]\n", "[analysis]\nfigures = false\n");
    assert!(text.contains("ocv_ripple_v"));
    common::run_text(&text).unwrap()
}

/// The worst SOC's median and the largest frozen-impedance error.
fn worst_errors(run: &RunOutput) -> (f64, f64) {
    let errors = run.impedance_errors.as_ref().unwrap();
    let worst_median = errors.per_time.iter().map(|e| e.median).fold(0.0, f64::max);
    (worst_median, errors.max)
}

#[test]
fn an_ocv_ripple_between_the_lines_is_found_and_the_search_meets_the_goal() {
    let ripple_hz = 1.0 / 72.0;
    for ripple_v in [50e-6, 200e-6] {
        let run = battery_with_ripple(ripple_v, "");
        assert_eq!(run.tones.len(), 1, "{:?}", run.tones);
        let tone = run.tones[0];
        assert!((tone.hz - ripple_hz).abs() < 1e-5, "{tone:?}");
        let amplitude = tone.amplitude.unwrap();
        assert!((amplitude / ripple_v - 1.0).abs() < 0.02, "{tone:?}");
        let (median, max) = worst_errors(&run);
        println!("ripple {ripple_v:e} V: worst median {median:.4}, max {max:.4}, {tone:?}");
        assert!(
            median <= 0.02 && max <= 0.08,
            "{ripple_v}: {median} / {max}"
        );
    }
}

/// Without the tone fitted (`tones_hz = []`), the same search misses the goal: the model
/// bends to the ripple (the eleventh session's measurement, 2.9 % / 20 %).
#[test]
fn left_unmodelled_the_ripple_breaks_the_goal() {
    let run = battery_with_ripple(50e-6, "tones_hz = []");
    assert!(run.tones.is_empty());
    let (median, max) = worst_errors(&run);
    println!("ripple 5e-5 V, no tone: worst median {median:.4}, max {max:.4}");
    assert!(max > 0.08, "{median} / {max}");
}

#[test]
fn a_given_tone_outside_the_band_is_refused_by_name() {
    let text = std::fs::read_to_string(common::root().join("configs/battery.toml"))
        .unwrap()
        .replace("[estimator]\n", "[estimator]\ntones_hz = [0.0139, 3.0]\n");
    let error = common::parse(&text).unwrap_err();
    assert!(
        error.contains("tones_hz") && error.contains("3 must lie inside the band"),
        "{error}"
    );
}
