//! `fig_prediction`: the LPV model's prediction along another record (`ltvid predict`;
//! `docs/method.md`, "The LPV model"): the measured output against the predicted model's
//! and the directly identified model's over a window of the record; each varying
//! coefficient's predicted `a_n(t)` with its ±2σ band beside the direct estimate and the
//! truth; `g_n(p)` with its band over the identified range, with the direct estimate's
//! `a_n(t)` against `p(t)` of the new record as points; and on a simulation both
//! `a_n(t)`'s errors against the truth; for a model of the whole output, the voltage (or
//! whatever the output is) over the record, the errors and their RMS per scheduling bin.

use ltvid_analysis::{Figure, Panel, Style};

use crate::pipeline::analyse::lpv_model::LpvModel;
use crate::pipeline::figures::parts::{series, two_sigma_band};
use crate::pipeline::predict::Prediction;

/// The directly identified model's `name` on the grid.
fn direct_of<'a>(prediction: &'a Prediction, name: &str) -> Option<&'a Vec<f64>> {
    let output = prediction.output.as_ref()?;
    output
        .direct_coefficients
        .iter()
        .find(|c| c.0 == name)
        .map(|c| &c.1)
}

/// Seconds of the record shown in the output panel (centred).
const OUTPUT_WINDOW_S: f64 = 20.0;

/// The output panel: a window of the record at full rate.
fn output_panel(prediction: &Prediction) -> Option<Panel> {
    let output = prediction.output.as_ref()?;
    let n = output.measured.len();
    let ts = prediction.ts;
    let half = ((0.5 * OUTPUT_WINDOW_S / ts) as usize).min(n / 2);
    let (lo, hi) = (n / 2 - half, (n / 2 + half).min(n));
    let t: Vec<f64> = (lo..hi).map(|k| k as f64 * ts).collect();
    let mut panel = Panel {
        title: format!(
            "output on the band: fit predicted {:.4}, identified directly {:.4}",
            output.fit, output.direct_fit
        ),
        x_label: "t (s)".into(),
        y_label: "y~ (band)".into(),
        ..Panel::default()
    };
    for (label, y, style, color) in [
        ("measured", &output.measured, Style::Line, 3),
        ("LPV prediction", &output.predicted, Style::Line, 0),
        ("identified directly (thin)", &output.direct, Style::Thin, 1),
    ] {
        panel
            .series
            .push(series(label, t.clone(), y[lo..hi].to_vec(), style, color));
    }
    Some(panel)
}

/// `a_n(t)` predicted with ±2σ, the direct estimate and the truth.
fn coefficient_panel(prediction: &Prediction, name: &str) -> Option<Panel> {
    let (_, values, stds) = prediction.coefficients.iter().find(|c| c.0 == name)?;
    let t = &prediction.t;
    let mut panel = Panel {
        title: format!("{name}(t) along the new record: LPV prediction ±2σ"),
        x_label: "t (s)".into(),
        y_label: name.into(),
        ..Panel::default()
    };
    panel
        .series
        .push(two_sigma_band(t.clone(), values, stds, 0));
    panel.series.push(series(
        "LPV prediction",
        t.clone(),
        values.clone(),
        Style::Line,
        0,
    ));
    if let Some(direct) = direct_of(prediction, name) {
        panel.series.push(series(
            "identified directly",
            t.clone(),
            direct.clone(),
            Style::Line,
            1,
        ));
    }
    if let Some((_, truth)) = prediction.truth.iter().find(|c| c.0 == name) {
        panel.series.push(series(
            "truth (thin)",
            t.clone(),
            truth.clone(),
            Style::Thin,
            3,
        ));
    }
    Some(panel)
}

/// `g_n(p)` with ±2σ over the identified range, the direct estimate against `p(t)`.
fn scheduling_panel(prediction: &Prediction, model: &LpvModel, name: &str) -> Option<Panel> {
    let [lo, hi] = model.range;
    let p: Vec<f64> = (0..=200)
        .map(|k| lo + (hi - lo) * k as f64 / 200.0)
        .collect();
    let mut values = Vec::new();
    let mut stds = Vec::new();
    for x in &p {
        let all = model.coefficients_at((*x, None), false).ok()?;
        let (_, v, s) = all.into_iter().find(|c| c.0 == name)?;
        values.push(v);
        stds.push(s);
    }
    let mut panel = Panel {
        title: format!("{name}(p): LPV model ±2σ on its range, direct estimate on the new record"),
        x_label: "p (scheduling variable)".into(),
        y_label: name.into(),
        ..Panel::default()
    };
    panel
        .series
        .push(two_sigma_band(p.clone(), &values, &stds, 0));
    panel.series.push(series("g(p)", p, values, Style::Line, 0));
    if let Some(direct) = direct_of(prediction, name) {
        panel.series.push(series(
            "identified directly, a(t) at p(t)",
            prediction.p.clone(),
            direct.clone(),
            Style::Points,
            1,
        ));
    }
    if let Some((_, truth)) = prediction.truth.iter().find(|c| c.0 == name) {
        panel.series.push(series(
            "truth at p(t)",
            prediction.p.clone(),
            truth.clone(),
            Style::Points,
            3,
        ));
    }
    Some(panel)
}

/// Simulations: the predicted and the direct `a_n(t)` minus the truth, in % of its largest
/// magnitude.
fn error_panel(prediction: &Prediction, name: &str) -> Option<Panel> {
    let (_, truth) = prediction.truth.iter().find(|c| c.0 == name)?;
    let (_, values, _) = prediction.coefficients.iter().find(|c| c.0 == name)?;
    let scale = truth
        .iter()
        .fold(0.0_f64, |m, v| m.max(v.abs()))
        .max(1e-300);
    let percent = |v: &[f64]| -> Vec<f64> {
        v.iter()
            .zip(truth)
            .map(|(v, t)| 100.0 * (v - t) / scale)
            .collect()
    };
    let mut panel = Panel {
        title: format!("{name}(t) minus the truth, % of max |truth|"),
        x_label: "t (s)".into(),
        y_label: format!("{name} error (%)"),
        ..Panel::default()
    };
    panel.series.push(series(
        "LPV prediction",
        prediction.t.clone(),
        percent(values),
        Style::Line,
        0,
    ));
    if let Some(direct) = direct_of(prediction, name) {
        panel.series.push(series(
            "identified directly",
            prediction.t.clone(),
            percent(direct),
            Style::Line,
            1,
        ));
    }
    Some(panel)
}

/// The most points a panel draws of a whole record (every `step`-th sample).
const MAX_POINTS: usize = 4000;

/// The whole output's panels (a model with a static map or an equivalent circuit): the
/// measured output against the LTV model's whole output with its ±2σ band and the
/// circuit's over the record; both errors over time; their RMS error per bin of the
/// scheduling variable.
fn whole_output_panels(prediction: &Prediction) -> Vec<Panel> {
    let Some(whole) = &prediction.whole else {
        return Vec::new();
    };
    let ts = prediction.ts;
    let n = whole.y_measured.len();
    let step = n.div_ceil(MAX_POINTS).max(1);
    let t: Vec<f64> = (0..n).step_by(step).map(|k| k as f64 * ts).collect();
    let thin = |y: &[f64]| y.iter().step_by(step).copied().collect::<Vec<f64>>();
    let mut output = Panel {
        title: "the whole output predicted from the input and the scheduling variable".into(),
        x_label: "t (s)".into(),
        y_label: "y".into(),
        ..Panel::default()
    };
    let mut errors = Panel {
        title: "error: measured minus predicted".into(),
        x_label: "t (s)".into(),
        y_label: "y - y_hat".into(),
        ..Panel::default()
    };
    output.series.push(series(
        "measured",
        t.clone(),
        thin(&whole.y_measured),
        Style::Line,
        3,
    ));
    if let Some((y, std)) = &whole.y_full {
        output
            .series
            .push(two_sigma_band(t.clone(), &thin(y), &thin(std), 0));
        output
            .series
            .push(series("ltvid", t.clone(), thin(y), Style::Line, 0));
        let e: Vec<f64> = whole.y_measured.iter().zip(y).map(|(a, b)| a - b).collect();
        errors
            .series
            .push(series("ltvid", t.clone(), thin(&e), Style::Thin, 0));
    }
    if let Some(y) = &whole.y_ecm {
        output.series.push(series(
            "equivalent circuit (thin)",
            t.clone(),
            thin(y),
            Style::Thin,
            1,
        ));
        let e: Vec<f64> = whole.y_measured.iter().zip(y).map(|(a, b)| a - b).collect();
        errors.series.push(series(
            "equivalent circuit",
            t.clone(),
            thin(&e),
            Style::Thin,
            1,
        ));
    }
    let mut bins = Panel {
        title: "RMS error per bin of the scheduling variable".into(),
        x_label: "scheduling variable".into(),
        y_label: "RMS error".into(),
        ..Panel::default()
    };
    for (k, e) in whole.errors.iter().enumerate() {
        let centres = e
            .bins
            .iter()
            .filter(|b| b.2 > 0)
            .map(|b| 0.5 * (b.0 + b.1))
            .collect();
        let rms = e.bins.iter().filter(|b| b.2 > 0).map(|b| b.3).collect();
        bins.series
            .push(series(&e.model, centres, rms, Style::Points, k));
    }
    vec![output, errors, bins]
}

/// The figure (`None` when there is nothing to draw).
pub fn prediction_figure(prediction: &Prediction, model: &LpvModel) -> Option<Figure> {
    let mut panels: Vec<Panel> = output_panel(prediction).into_iter().collect();
    panels.extend(whole_output_panels(prediction));
    for v in &model.varying {
        panels.extend(coefficient_panel(prediction, &v.name));
        panels.extend(scheduling_panel(prediction, model, &v.name));
        panels.extend(error_panel(prediction, &v.name));
    }
    if panels.is_empty() {
        return None;
    }
    let rows = panels.len().div_ceil(2) as u32;
    Some(Figure {
        panels,
        columns: 2,
        size: (1600, 450 * rows),
    })
}
