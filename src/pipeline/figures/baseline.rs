//! `fig_baseline`: the LTV estimate beside the baselines (`docs/method.md`, "Baselines"):
//! each coefficient's `a_n(t)` with its ±2σ band, the windows' values per length and the
//! truth when simulated; for the nonparametric response, its Nyquist and magnitude at the
//! first, middle and last times of `impedance.csv` against the LTV frozen response.

use ltvid_analysis::{Figure, Panel, Style};

use crate::pipeline::figures::parts::{series, two_sigma_band};
use crate::pipeline::run::RunOutput;

/// The coefficient panels (windows' values as points, one colour per length).
fn coefficient_panels(run: &RunOutput) -> Vec<Panel> {
    let Some(baseline) = &run.baseline else {
        return Vec::new();
    };
    let t: Vec<f64> = run.grid.iter().map(|i| *i as f64 * run.ts).collect();
    let mut panels = Vec::new();
    for (name, values, stds) in &run.coefficients {
        if stds.iter().all(|s| *s == 0.0) {
            continue; // the fixed coefficient
        }
        let mut panel = Panel {
            title: format!("{name}(t): LTV ±2σ against frozen LTI windows"),
            x_label: "t (s)".into(),
            y_label: name.clone(),
            ..Panel::default()
        };
        panel
            .series
            .push(two_sigma_band(t.clone(), values, stds, 0));
        panel
            .series
            .push(series("LTV", t.clone(), values.clone(), Style::Line, 0));
        let truth_series = run.truth.as_ref().and_then(|truth| {
            let order = name.strip_prefix('a')?.parse::<usize>().ok()?;
            truth.truth.coefficients.get(order)
        });
        if let Some(series_truth) = truth_series {
            panel.series.push(series(
                "truth (thin)",
                t.clone(),
                run.grid.iter().map(|i| series_truth[*i]).collect(),
                Style::Thin,
                3,
            ));
        }
        for (k, length) in baseline.lengths.iter().enumerate() {
            let (x, y): (Vec<f64>, Vec<f64>) = length
                .fits
                .iter()
                .filter_map(|f| {
                    f.coefficients
                        .iter()
                        .find(|c| &c.0 == name)
                        .map(|c| (f.t_center_s, c.1))
                })
                .unzip();
            panel.series.push(series(
                &format!("windows T/{}", length.divisor),
                x,
                y,
                Style::Points,
                [1, 2, 4, 5][k % 4],
            ));
        }
        panels.push(panel);
    }
    panels
}

/// The nonparametric panels: Nyquist and magnitude at three times.
fn nonparametric_panels(run: &RunOutput) -> Vec<Panel> {
    let Some(np) = &run.nonparametric else {
        return Vec::new();
    };
    let mut nyquist = Panel {
        title: "Nonparametric (points) against LTV (lines), Nyquist".into(),
        x_label: "Re".into(),
        y_label: "-Im".into(),
        ..Panel::default()
    };
    let mut magnitude = Panel {
        title: "Magnitude: nonparametric (points), LTV (lines)".into(),
        x_label: "log10 f (Hz)".into(),
        y_label: "|G|".into(),
        ..Panel::default()
    };
    let mut times: Vec<f64> = np.points.iter().map(|p| p.t_s).collect();
    times.dedup();
    let chosen = [0, times.len() / 2, times.len().saturating_sub(1)];
    let sign = np.sign;
    for (color, index) in chosen.iter().enumerate() {
        let Some(t) = times.get(*index) else {
            continue;
        };
        let points: Vec<_> = np.points.iter().filter(|p| p.t_s == *t).collect();
        let lines: Vec<f64> = points.iter().map(|p| p.f_hz).collect();
        let label = format!("t = {t:.0} s");
        nyquist.series.push(series(
            &label,
            points.iter().map(|p| p.value.re).collect(),
            points.iter().map(|p| -p.value.im).collect(),
            Style::Points,
            color,
        ));
        magnitude.series.push(series(
            &label,
            lines.iter().map(|f| f.log10()).collect(),
            points.iter().map(|p| p.value.norm()).collect(),
            Style::Points,
            color,
        ));
        if let Ok(ltv) = ltvid_analysis::frozen_response(&run.estimate, &[*t], &lines, sign) {
            nyquist.series.push(series(
                "",
                ltv.iter().map(|v| v.value.re).collect(),
                ltv.iter().map(|v| -v.value.im).collect(),
                Style::Line,
                color,
            ));
            magnitude.series.push(series(
                "",
                lines.iter().map(|f| f.log10()).collect(),
                ltv.iter().map(|v| v.value.norm()).collect(),
                Style::Line,
                color,
            ));
        }
    }
    vec![nyquist, magnitude]
}

/// `fig_baseline`, `None` without a baseline.
pub(crate) fn baseline_figure(run: &RunOutput) -> Option<Figure> {
    let panels: Vec<Panel> = coefficient_panels(run)
        .into_iter()
        .chain(nonparametric_panels(run))
        .collect();
    if panels.is_empty() {
        return None;
    }
    let columns = 2;
    let rows = panels.len().div_ceil(columns) as u32;
    Some(Figure {
        panels,
        columns,
        size: (1400, 420 * rows),
    })
}
