//! The README's table: this project's numbers next to the paper's, from the runs and the
//! LPV predictions of `reproduce` (the README's copy is checked by `xtask/tests/cli.rs`).

use std::fmt::Write as _;

use ltvid::pipeline::RunOutput;
use ltvid::pipeline::predict::Prediction;
use ltvid::pipeline::predict::whole::WholePrediction;

/// The first line of every results table (and of `results.md`, by which a rerun knows the
/// file is its own).
pub const HEADER: &str = "| quantity | this project | paper |\n";

/// The relative error of coefficient `name` against the truth (NaN without one).
fn error(run: &RunOutput, name: &str) -> f64 {
    run.errors
        .as_ref()
        .and_then(|e| e.coefficients.iter().find(|c| c.0 == name).map(|c| c.1))
        .unwrap_or(f64::NAN)
}

/// The first value of coefficient `name`.
fn value(run: &RunOutput, name: &str) -> f64 {
    run.coefficients
        .iter()
        .find(|c| c.0 == name)
        .map_or(f64::NAN, |c| c.1[0])
}

/// The z-score of coefficient `name` against the truth (NaN without one).
fn z_score(run: &RunOutput, name: &str) -> f64 {
    run.errors
        .as_ref()
        .and_then(|e| e.z_scores.iter().find(|z| z.0 == name).map(|z| z.1))
        .unwrap_or(f64::NAN)
}

/// `fit on estimation / fit on validation`, `-` where there is none.
fn fits(run: &RunOutput, digits: usize) -> String {
    let show = |f: Option<f64>| f.map_or("-".into(), |v| format!("{v:.digits$}"));
    format!(
        "{} / {}",
        show(run.fit_estimation),
        show(run.fit_validation)
    )
}

/// One row of the table: quantity, this project's value, the paper's.
type Row<'a> = dyn FnMut(&str, String, &str) + 'a;

/// The rows of one experiment.
type Section = fn(&mut Row, &RunOutput);

/// The README's table (Markdown) from the runs of `reproduce` and its LPV predictions
/// `(target experiment, prediction)`.
pub fn results_table(runs: &[RunOutput], predictions: &[(String, Prediction)]) -> String {
    let find = |name: &str| runs.iter().find(|r| r.name == name);
    let mut s = format!("{HEADER}|---|---|---|\n");
    let mut row = |q: &str, ours: String, paper: &str| {
        let _ = writeln!(s, "| {q} | {ours} | {paper} |");
    };
    let sections: [(&str, Section); 5] = [
        ("pendulum", pendulum_rows),
        ("rrr_arm", joint_rows),
        ("pendulum_noisy", noisy_rows),
        ("pendulum_large_signal", large_signal_rows),
        ("battery", battery_rows),
    ];
    for (name, rows) in sections {
        if let Some(run) = find(name) {
            rows(&mut row, run);
        }
    }
    for (name, prediction) in predictions {
        prediction_rows(&mut row, name, prediction);
    }
    s
}

/// A prediction's rows: the varying coefficients' errors and the fit, each against the
/// model identified directly on the same record.
fn prediction_rows(row: &mut Row, name: &str, prediction: &Prediction) {
    if let Some(whole) = &prediction.whole {
        whole_output_rows(row, name, whole);
    }
    let Some(output) = &prediction.output else {
        return;
    };
    let errors: Vec<String> = prediction
        .errors
        .iter()
        .filter(|(n, _)| n != "a2")
        .map(|(n, e)| {
            let direct = output
                .direct_errors
                .iter()
                .find(|d| &d.0 == n)
                .map_or(f64::NAN, |d| d.1);
            format!("{n} {:.2} % vs {:.2} %", 100.0 * e, 100.0 * direct)
        })
        .collect();
    row(
        &format!(
            "{name}: LPV model predicted along another setpoint vs identified directly there, RMS error / max truth"
        ),
        errors.join(", "),
        "-",
    );
    row(
        &format!("{name}: fit of the prediction vs of the model identified directly there"),
        format!("{:.3} vs {:.3}", output.fit, output.direct_fit),
        "-",
    );
}

/// A whole-output prediction's row: the LTV model's RMS error beside the equivalent
/// circuit's, over the record and where the scheduling variable is in the identified range.
fn whole_output_rows(row: &mut Row, name: &str, whole: &WholePrediction) {
    let [ltvid, ecm] = [&whole.errors.first(), &whole.errors.get(1)];
    let (Some(ltvid), Some(ecm)) = (ltvid, ecm) else {
        return;
    };
    row(
        &format!(
            "{name}: whole output predicted from the input and the scheduling column, RMS error over the record (inside the identified range): ltvid vs the equivalent circuit fitted on the same record"
        ),
        format!(
            "{:.1} mV ({:.1} mV) vs {:.1} mV ({:.1} mV)",
            1e3 * ltvid.rms,
            1e3 * ltvid.rms_in_range,
            1e3 * ecm.rms,
            1e3 * ecm.rms_in_range
        ),
        "-",
    );
}

/// `system`'s row of the LTV errors against the best window length's
/// (`[baseline] windows`), when the run has the baseline.
fn baseline_row(row: &mut Row, system: &str, run: &RunOutput) {
    let Some(baseline) = &run.baseline else {
        return;
    };
    let cells: Vec<String> = ["a0", "a1", "a2"]
        .iter()
        .filter_map(|name| {
            let (divisor, best) = baseline.best(name)?;
            Some(format!(
                "{name} {:.3} % / {:.3} % (T/{divisor})",
                100.0 * error(run, name).abs(),
                100.0 * best
            ))
        })
        .collect();
    if !cells.is_empty() {
        row(
            &format!(
                "{system}: LTV error / best frozen-LTI window's (docs/method.md \"Baselines\")"
            ),
            cells.join(", "),
            "-",
        );
    }
}

/// The pendulum's rows.
fn pendulum_rows(row: &mut Row, p: &RunOutput) {
    row(
        "pendulum: a2 (relative error)",
        format!("{:.5} ({:.1e})", value(p, "a2"), error(p, "a2")),
        "9.9993 (7e-5)",
    );
    row(
        "pendulum: a1 (error)",
        format!("{:.5} ({:.1e})", value(p, "a1"), error(p, "a1")),
        "1.0009 (9e-4)",
    );
    row(
        "pendulum: a0(t) RMS error / m g (middle 80 %)",
        format!("{:.2} %", 100.0 * error(p, "a0")),
        "-",
    );
    let poles = p.errors.as_ref().map_or(f64::NAN, |e| e.poles_median);
    row(
        "pendulum: frozen poles, median distance / sqrt(g/l)",
        format!("{:.2} %", 100.0 * poles),
        "agree",
    );
    baseline_row(row, "pendulum", p);
    row(
        "pendulum: fit through the PID, estimation / validation record (open-loop simulation)",
        format!(
            "{} ({:.2})",
            fits(p, 3),
            p.fit_open_loop.unwrap_or(f64::NAN)
        ),
        "-",
    );
}

/// The joint stand-in's rows.
fn joint_rows(row: &mut Row, j: &RunOutput) {
    row(
        "joint stand-in: fit through the PID, estimation / validation (open-loop simulation)",
        format!(
            "{} ({:.2})",
            fits(j, 3),
            j.fit_open_loop.unwrap_or(f64::NAN)
        ),
        "about 0.5 (real robot)",
    );
    row(
        "joint stand-in: a0(t), a1(t) RMS error / max truth",
        format!(
            "{:.2} %, {:.2} %",
            100.0 * error(j, "a0"),
            100.0 * error(j, "a1")
        ),
        "-",
    );
    let largest = j.poles.largest_real_part();
    let kind = if largest > 0.0 { " (unstable)" } else { "" };
    row(
        "joint stand-in: largest frozen pole real part (arm up)",
        format!("{largest:.2} 1/s{kind}"),
        "unstable up",
    );
    baseline_row(row, "joint stand-in", j);
}

/// The noisy pendulum's rows.
fn noisy_rows(row: &mut Row, n: &RunOutput) {
    let q = "pendulum, 20 dB sensor noise fed back";
    row(
        &format!("{q}: a2, a1 errors in posterior std"),
        format!("{:+.2}, {:+.2}", z_score(n, "a2"), z_score(n, "a1")),
        "-",
    );
    row(
        &format!("{q}: a0(t) RMS error / m g"),
        format!("{:.2} %", 100.0 * error(n, "a0")),
        "-",
    );
    row(
        &format!("{q}: sensor noise std, estimated / true"),
        format!(
            "{:.2e} / {:.2e}",
            n.estimate
                .diagnostics
                .sensor_noise_variance
                .map_or(f64::NAN, f64::sqrt),
            n.noise_path.true_sensor_std.unwrap_or(f64::NAN)
        ),
        "-",
    );
}

/// The rows of the pendulum without detrending.
fn large_signal_rows(row: &mut Row, l: &RunOutput) {
    row(
        "pendulum, no detrending: a2, a1 errors",
        format!("{:.1e}, {:.1e}", error(l, "a2"), error(l, "a1")),
        "-",
    );
}

/// The battery stand-in's rows (not in the paper).
fn battery_rows(row: &mut Row, b: &RunOutput) {
    let Some(errors) = &b.impedance_errors else {
        return;
    };
    let (best, worst) = errors
        .per_time
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), e| {
            (lo.min(e.max), hi.max(e.max))
        });
    if let Some(search) = &b.structure_search {
        row(
            "battery stand-in: structure chosen from the data (candidates)",
            format!(
                "{} ({})",
                search.chosen().structure.label(),
                search.candidates.len()
            ),
            "-",
        );
    }
    row(
        "battery stand-in: frozen impedance error, median / max over 7 SOCs and the band",
        format!(
            "{:.2} % / {:.1} %",
            100.0 * errors.median,
            100.0 * errors.max
        ),
        "- (not in the paper)",
    );
    row(
        "battery stand-in: worst frequency's error per SOC, smallest / largest",
        format!("{:.1} % / {:.1} %", 100.0 * best, 100.0 * worst),
        "-",
    );
    row(
        "battery stand-in (noiseless): ±2σ coverage of the truth, noise bands / noise and misfit bands",
        format!(
            "{:.1} % / {:.1} %",
            100.0 * errors.coverage,
            100.0 * errors.coverage_with_misfit
        ),
        "-",
    );
    battery_baseline_rows(row, b);
}

/// The battery stand-in's rows against the baselines (`docs/method.md`, "Baselines").
fn battery_baseline_rows(row: &mut Row, b: &RunOutput) {
    let best_window = b.baseline.as_ref().and_then(|w| {
        w.lengths
            .iter()
            .filter_map(|l| l.impedance_errors.map(|e| (l.divisor, e)))
            .min_by(|a, b| a.1[0].total_cmp(&b.1[0]))
    });
    if let (Some((divisor, [median, max])), Some(ltv)) = (best_window, &b.impedance_errors) {
        row(
            "battery stand-in: frozen impedance error, median / max: LTV vs the best frozen-LTI window length (docs/method.md \"Baselines\")",
            format!(
                "{:.2} % / {:.1} % vs {:.2} % / {:.1} % (T/{divisor})",
                100.0 * ltv.median,
                100.0 * ltv.max,
                100.0 * median,
                100.0 * max
            ),
            "-",
        );
    }
    if let Some(np) = b.nonparametric.as_ref().filter(|np| !np.errors.is_empty()) {
        let mean =
            |f: &dyn Fn(&ltvid::pipeline::baselines::nonparametric::NonparametricErrors) -> f64| {
                np.errors.iter().map(f).sum::<f64>() / np.errors.len() as f64
            };
        let worst =
            |f: &dyn Fn(&ltvid::pipeline::baselines::nonparametric::NonparametricErrors) -> f64| {
                np.errors.iter().map(f).fold(0.0f64, f64::max)
            };
        row(
            "battery stand-in: frozen response at the 400 lines, mean of the 7 SOCs' medians / worst max: LTV vs nonparametric (docs/method.md \"Baselines\")",
            format!(
                "{:.2} % / {:.1} % vs {:.2} % / {:.1} %",
                100.0 * mean(&|e| e.ltv[0]),
                100.0 * worst(&|e| e.ltv[1]),
                100.0 * mean(&|e| e.nonparametric[0]),
                100.0 * worst(&|e| e.nonparametric[1])
            ),
            "-",
        );
    }
}
