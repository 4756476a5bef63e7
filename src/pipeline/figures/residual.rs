//! The figure of the residual tests: the cross-correlation of the whitened residual with
//! past inputs against its 99 % bound, and the residual's envelope in time against the
//! outlier bound (`ltvid_analysis::residual`).

use ltvid_analysis::residual::OUTLIER_PEAK_FACTOR;
use ltvid_analysis::{Figure, Panel, ResidualTests, Series, Style};

fn line(label: &str, x: Vec<f64>, y: Vec<f64>, style: Style, color: usize) -> Series {
    Series {
        label: label.into(),
        x,
        y,
        style,
        color,
    }
}

/// `fig_residual_tests` of a run sampled at `ts` seconds.
pub(crate) fn residual_figure(tests: &ResidualTests, ts: f64) -> Figure {
    let lags: Vec<f64> = (1..=tests.correlation.len())
        .map(|k| k as f64 * ts)
        .collect();
    let flat = |value: f64, x: &[f64]| vec![value; x.len()];
    let verdict = |bad: bool| if bad { "fails" } else { "passes" };
    let correlation = Panel {
        title: format!(
            "Residual against past inputs: max {:.2} at {:.3} s, 99 % bound {:.2} ({})",
            tests.input_correlation,
            tests.input_correlation_lag as f64 * ts,
            tests.input_correlation_bound,
            verdict(tests.correlates_with_input())
        ),
        x_label: "lag of the input (s)".into(),
        y_label: "|rho|".into(),
        series: vec![
            line(
                "|rho(lag)|",
                lags.clone(),
                tests.correlation.clone(),
                Style::Line,
                0,
            ),
            line(
                "99 % bound",
                lags.clone(),
                flat(tests.input_correlation_bound, &lags),
                Style::Thin,
                1,
            ),
        ],
        ..Panel::default()
    };
    let (t, peaks): (Vec<f64>, Vec<f64>) = tests.envelope.iter().copied().unzip();
    let outliers = Panel {
        title: format!(
            "Whitened residual, peak per block / RMS: max {:.1} at {:.2} s, bound {OUTLIER_PEAK_FACTOR} ({})",
            tests.peak_factor,
            tests.peak_time_s,
            verdict(tests.has_outlier())
        ),
        x_label: "time (s)".into(),
        y_label: "|z(t)| / rms".into(),
        series: vec![
            line("envelope", t.clone(), peaks, Style::Line, 0),
            line(
                "outlier bound",
                t.clone(),
                flat(OUTLIER_PEAK_FACTOR, &t),
                Style::Thin,
                1,
            ),
        ],
        ..Panel::default()
    };
    Figure {
        panels: vec![correlation, outliers],
        columns: 1,
        size: (1100, 800),
    }
}
