//! The slow part through the pipeline (`[detrend] method`): the smooth slow part follows a
//! pendulum's slow trajectory along sine setpoints whose periods do not divide the record
//! as well as the record harmonics do, and its keys are checked.

use crate::common::{self, parse};

/// The shipped pendulum on `r_L = 0.3 + 1.2 sin(2 pi t / period)` (another multisine
/// realisation), with the slow part of `method`.
fn pendulum_on(period: f64, method: &str) -> String {
    let text = std::fs::read_to_string(common::root().join("configs/pendulum_sine.toml")).unwrap();
    text.replace("period_s = 300.0", &format!("period_s = {period:.1}"))
        .replace(
            "terms = \"auto\"",
            &format!("terms = \"auto\"\nmethod = \"{method}\""),
        )
}

/// RMS over the middle 80 % of the output's slow part against the true slow trajectory.
fn scheduling_error(text: &str) -> f64 {
    let config = parse(text).unwrap();
    let run = ltvid::pipeline::run_experiment(&config, &mut |_| {}).unwrap();
    let truth = &run.truth.as_ref().unwrap().truth.y_slow;
    let trend = &run.trends.as_ref().unwrap().1;
    let n = trend.len();
    let range = n / 10..n - n / 10;
    let len = range.len() as f64;
    (range.map(|k| (trend[k] - truth[k]).powi(2)).sum::<f64>() / len).sqrt()
}

#[test]
fn the_smooth_slow_part_follows_a_sine_setpoints_trajectory() {
    let measured: Vec<(f64, f64, f64)> = [170.0, 230.0, 300.0, 530.0]
        .into_iter()
        .map(|period| {
            let harmonics = scheduling_error(&pendulum_on(period, "harmonics"));
            let smooth = scheduling_error(&pendulum_on(period, "smooth"));
            println!("sine of {period} s: slow part's RMS error smooth {smooth:.2e} rad, harmonics {harmonics:.2e} rad");
            (period, smooth, harmonics)
        })
        .collect();
    for (period, smooth, harmonics) in measured {
        // Both are off by 4-12 mrad (6-19 % of the small signal's pi/50): what the
        // output's slow part holds beyond the slow trajectory without excitation (the
        // small signal's own slow response through cos(theta), the same for any
        // separator). The smooth part stays within 10 % of the harmonics' error (measured
        // 0.87-1.06 of it over these four periods).
        assert!(smooth < 1.2e-2, "{period}: {smooth}");
        assert!(
            smooth <= 1.1 * harmonics,
            "{period}: {smooth} vs {harmonics}"
        );
    }
}

#[test]
fn a_cutoff_at_or_above_the_band_is_refused_by_name() {
    let text = pendulum_on(300.0, "smooth").replace(
        "method = \"smooth\"",
        "method = \"smooth\"\ncutoff_hz = 0.01",
    );
    let err = parse(&text).map(|_| ()).unwrap_err();
    assert!(
        err.contains("[detrend] cutoff_hz") && err.contains("(0, f_min = 0.01)"),
        "{err}"
    );
    let text = pendulum_on(300.0, "spline");
    let err = parse(&text).map(|_| ()).unwrap_err();
    assert!(
        err.contains("spline") && err.contains("harmonics") && err.contains("line"),
        "{err}"
    );
    for bad in ["-1.0", "4.0"] {
        let text = pendulum_on(300.0, "harmonics").replace(
            "terms = \"auto\"",
            &format!("terms = \"auto\"\nscheduling_cutoff_hz = {bad}"),
        );
        let err = parse(&text).map(|_| ()).unwrap_err();
        assert!(
            err.contains("[detrend] scheduling_cutoff_hz") && err.contains("line "),
            "{err}"
        );
    }
}

/// A run's `slow_part_not_separated` warnings, its output remainder's share of the
/// scheduling range and its a0 LPV fit's residual RMS.
fn separation(text: &str) -> (bool, f64, f64) {
    let config = parse(text).unwrap();
    let run = ltvid::pipeline::run_experiment(&config, &mut |_| {}).unwrap();
    let warned = run
        .warnings
        .iter()
        .any(|w| w.code == "slow_part_not_separated");
    let share = run.slow_part.unwrap().scheduling_share.unwrap();
    let lpv = run.lpv.iter().find(|(name, _)| name == "a0").unwrap();
    (warned, share, lpv.1.residual_rms)
}

#[test]
fn a_slow_part_left_in_the_small_signal_is_warned_where_it_bends_the_lpv_map() {
    // The sine setpoint of period 170 s does not divide the record. The smooth slow part
    // leaves nothing; the line plus (co)sines by BIC leaves 0.37 % of the scheduling range
    // (harmless: the LPV map's residual as the smooth part's); four fixed terms leave
    // 16 %, and the map of a0 against the scheduling variable triples its residual.
    let smooth = separation(&pendulum_on(170.0, "smooth"));
    let by_bic = separation(&pendulum_on(170.0, "harmonics"));
    let four =
        separation(&pendulum_on(170.0, "harmonics").replace("terms = \"auto\"", "terms = 4"));
    println!("smooth {smooth:?}, harmonics by BIC {by_bic:?}, four terms {four:?}");
    assert!(!smooth.0 && smooth.1 < 1e-6, "{smooth:?}");
    assert!(!by_bic.0 && by_bic.1 < 0.01, "{by_bic:?}");
    assert!(by_bic.2 < 1.1 * smooth.2, "{by_bic:?} vs {smooth:?}");
    assert!(four.0 && four.1 > 0.05, "{four:?}");
    assert!(four.2 > 2.0 * smooth.2, "{four:?} vs {smooth:?}");
}

/// The shipped pendulum's LPV model predicted along sine setpoints faster than the
/// identification's: the setpoint's harmonics reach the band (a 130 s sine's second is at
/// 0.015 Hz, the band starts at 0.01), the trend misses them, and `a0` read at the trend is
/// off by up to 1.3 % of `m g`. Read with the output's remainder between the excitation's
/// lines (`[detrend] scheduling_cutoff_hz`, default 3 `f_min`), it is within the slow-part
/// issue's goals: 0.6 % of `m g` and 1.2 times the error of the model identified directly
/// on the record. Measured (printed): 130 s 1.30 % -> 0.46 %, 170 s 0.98 % -> 0.41 %
/// (identified directly there: 17.7 % and 8.1 %).
#[test]
fn a_prediction_along_a_faster_setpoint_reads_its_harmonics_between_the_lines() {
    let (config, _) = common::shipped("pendulum.toml");
    let run = ltvid::pipeline::run_experiment(&config, &mut |_| {}).unwrap();
    let model = run.lpv_model.as_ref().unwrap();
    for period in [130.0, 170.0] {
        let other = parse(&pendulum_on(period, "harmonics")).unwrap();
        between_the_lines_meets_the_goals(model, other, &format!("sine of {period} s"));
    }
}

/// `model`'s `a0` predicted along `other` read between the lines (3 `f_min`) and on the
/// trend alone: the first within the slow-part issue's goals (0.6 % of the scale, 1.2 times
/// the direct identification's error), the second not (above 0.8 %).
fn between_the_lines_meets_the_goals(
    model: &ltvid::pipeline::analyse::lpv_model::LpvModel,
    other: ltvid::pipeline::ExperimentConfig,
    label: &str,
) {
    let a0_error = |cutoff: f64| {
        let mut other = other.clone();
        other.detrend.scheduling_cutoff_hz = Some(cutoff * other.estimator.band_hz[0]);
        let prediction = ltvid::pipeline::predict::predict(model, &other, true).unwrap();
        let read = prediction.scheduling_between_lines_hz;
        assert_eq!(
            read,
            other.detrend.scheduling_cutoff_hz.filter(|c| *c > 0.0)
        );
        let error = |errors: &[(String, f64)]| errors.iter().find(|e| e.0 == "a0").unwrap().1;
        let direct = prediction.output.as_ref().map(|o| error(&o.direct_errors));
        (error(&prediction.errors), direct.unwrap())
    };
    let (between, direct) = a0_error(3.0);
    let (trend, _) = a0_error(0.0);
    println!(
        "{label}: a0 predicted {:.3} % between the lines, {:.3} % on the trend alone, {:.3} % identified directly",
        100.0 * between,
        100.0 * trend,
        100.0 * direct
    );
    assert!(
        between < 0.006 && between < 1.2 * direct,
        "{between} {direct}"
    );
    assert!(trend > 0.008, "the trend alone: {trend}");
}

/// The joint stand-in's model of its half sweep (`configs/rrr_arm_half.toml`) predicted
/// along a sine twice as fast as `configs/rrr_arm_half_sine.toml`'s (100 s): read between
/// the lines, `a0` is within the goals; on the trend alone it is not. Measured (printed):
/// 1.24 % -> 0.30 % (identified directly there: 3.18 %).
#[test]
fn the_joint_along_a_faster_sine_reads_its_harmonics_between_the_lines() {
    let (config, _) = common::shipped("rrr_arm_half.toml");
    let run = ltvid::pipeline::run_experiment(&config, &mut |_| {}).unwrap();
    let model = run.lpv_model.as_ref().unwrap();
    let text = std::fs::read_to_string(common::root().join("configs/rrr_arm_half_sine.toml"))
        .unwrap()
        .replace("period_s = 200.0", "period_s = 100.0");
    assert!(text.contains("period_s = 100.0\n\n[simulate.multisine]"));
    let other = parse(&text).unwrap();
    between_the_lines_meets_the_goals(model, other, "joint along a 100 s sine");
}

/// The shipped pendulum's model along smooth random paths (`kind = "smooth_random"`: six
/// sines of periods 130-520 s, RMS 0.6 rad about 0.3, three seeds), none of the record's
/// periods: `a0` and `a1` within the slow-part issue's goals at every seed (0.6 % of `m g`
/// for `a0`, and 1.2 times the error of the model identified directly on the record).
/// Measured (printed): `a0` 0.37, 0.44, 0.36 % (trend alone 0.46, 0.59, 0.37; direct 0.68,
/// 4.05, 0.64).
#[test]
fn predictions_along_smooth_random_paths_meet_the_goals() {
    let (config, _) = common::shipped("pendulum.toml");
    let run = ltvid::pipeline::run_experiment(&config, &mut |_| {}).unwrap();
    let model = run.lpv_model.as_ref().unwrap();
    let text = std::fs::read_to_string(common::root().join("configs/pendulum_sine.toml")).unwrap();
    let (start, end) = (
        text.find("[simulate.setpoint]").unwrap(),
        text.find("[simulate.multisine]").unwrap(),
    );
    for seed in 1..=3 {
        let path = format!(
            "[simulate.setpoint]\nkind = \"smooth_random\"\nmean_rad = 0.3\namplitude_rad = 0.6\nshortest_period_s = 130.0\nseed = {seed}\n\n"
        );
        let other = parse(&format!("{}{path}{}", &text[..start], &text[end..])).unwrap();
        let prediction = ltvid::pipeline::predict::predict(model, &other, true).unwrap();
        let direct = &prediction.output.as_ref().unwrap().direct_errors;
        for name in ["a0", "a1"] {
            let error = |errors: &[(String, f64)]| errors.iter().find(|e| e.0 == name).unwrap().1;
            let (predicted, direct) = (error(&prediction.errors), error(direct));
            println!(
                "smooth random path {seed}: {name} predicted {:.3} %, identified directly {:.3} %",
                100.0 * predicted,
                100.0 * direct
            );
            assert!(predicted < 1.2 * direct, "{name}: {predicted} {direct}");
            assert!(name != "a0" || predicted < 0.006, "{predicted}");
        }
    }
}
