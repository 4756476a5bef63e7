//! The figures of a frozen response (`[analysis] impedance`): the Nyquist plot with the
//! magnitude and its ±2σ bands, and the Bode-magnitude map over time and frequency.

use ltvid_analysis::{Figure, Panel, Style};

use crate::pipeline::analyse::impedance::{BodeMap, by_time};
use crate::pipeline::figures::parts::series;
use crate::pipeline::run::RunOutput;

/// The Nyquist figure of the frozen response (`-Im Z` against `Re Z`, one curve per time
/// of `impedance.csv`) and its Bode magnitude with ±2σ bands of noise and misfit; the truth
/// (thin) when simulated.
pub(crate) fn nyquist(run: &RunOutput) -> Figure {
    let mut nyquist = Panel {
        title: "Frozen response over time (Nyquist)".into(),
        x_label: "Re Z".into(),
        y_label: "-Im Z".into(),
        ..Panel::default()
    };
    let mut bode = Panel {
        title: "Magnitude with ±2σ bands (noise and misfit)".into(),
        x_label: "log10 f (Hz)".into(),
        y_label: "|Z|".into(),
        ..Panel::default()
    };
    let truth = by_time(&run.impedance_truth, |p| p.0);
    // Each point with its misfit std (the two lists are point for point).
    let points: Vec<(&ltvid_analysis::FrozenValue, f64)> = run
        .impedance
        .iter()
        .zip(run.impedance_misfit_std.iter().copied())
        .collect();
    for (k, (t, with_misfit)) in by_time(&points, |p| p.0.t_s).into_iter().enumerate() {
        let curve: Vec<&ltvid_analysis::FrozenValue> = with_misfit.iter().map(|p| p.0).collect();
        let label = match &run.impedance_errors {
            Some(errors) => format!("t = {t:.0} s, SOC {:.2}", errors.per_time[k].soc),
            None => format!("t = {t:.0} s"),
        };
        nyquist.series.push(series(
            &label,
            curve.iter().map(|v| v.value.re).collect(),
            curve.iter().map(|v| -v.value.im).collect(),
            Style::Line,
            k,
        ));
        let log_f: Vec<f64> = curve.iter().map(|v| v.f_hz.log10()).collect();
        let magnitude: Vec<f64> = curve.iter().map(|v| v.value.norm()).collect();
        // Linearised std of |Z| from those of Re and Im (their correlation neglected), with
        // the misfit's (the same std on both parts: `misfit_std` in |Z|).
        let spread: Vec<f64> = with_misfit
            .iter()
            .map(|(v, m)| {
                let noise = ((v.value.re * v.std_re).powi(2) + (v.value.im * v.std_im).powi(2))
                    .sqrt()
                    / v.value.norm();
                2.0 * noise.hypot(*m)
            })
            .collect();
        bode.series.push(series(
            "",
            log_f.clone(),
            magnitude.iter().zip(&spread).map(|(m, s)| m - s).collect(),
            Style::Band(magnitude.iter().zip(&spread).map(|(m, s)| m + s).collect()),
            k,
        ));
        bode.series
            .push(series(&label, log_f, magnitude, Style::Line, k));
        if let Some((_, points)) = truth.get(k) {
            let first = k == 0;
            nyquist.series.push(series(
                if first { "truth (thin)" } else { "" },
                points.iter().map(|p| p.2.re).collect(),
                points.iter().map(|p| -p.2.im).collect(),
                Style::Thin,
                k,
            ));
            bode.series.push(series(
                "",
                points.iter().map(|p| p.1.log10()).collect(),
                points.iter().map(|p| p.2.norm()).collect(),
                Style::Thin,
                k,
            ));
        }
    }
    Figure {
        panels: vec![nyquist, bode],
        columns: 2,
        size: (1600, 700),
    }
}

/// The Bode-magnitude map: `20 log10 |Z|` over time and log-frequency, from the estimate on
/// a 60 x 40 grid; the relative error against the truth beside it when simulated.
pub(crate) fn bode_map(map: &BodeMap) -> Figure {
    let (lo, hi) = map.magnitude_db.value_range();
    let mut panels = vec![Panel {
        title: format!("20 log10 |Z| over time and frequency (dB, viridis {lo:.1} to {hi:.1})"),
        x_label: "time (s)".into(),
        y_label: "log10 f (Hz)".into(),
        heatmap: Some(map.magnitude_db.clone()),
        ..Panel::default()
    }];
    if let Some(errors) = &map.error_percent {
        let (lo, hi) = errors.value_range();
        panels.push(Panel {
            title: format!("|Z^ - Z| / |Z| (%, viridis {lo:.2} to {hi:.2})"),
            x_label: "time (s)".into(),
            y_label: "log10 f (Hz)".into(),
            heatmap: Some(errors.clone()),
            ..Panel::default()
        });
    }
    Figure {
        columns: panels.len(),
        size: (800 * panels.len() as u32, 650),
        panels,
    }
}
