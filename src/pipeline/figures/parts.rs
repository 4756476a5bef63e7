//! The pieces every figure of the pipeline builds from (a leaf: the figure files use it,
//! it uses none of them).

use ltvid_analysis::{Series, Style};

/// One series of a panel.
pub(crate) fn series(label: &str, x: Vec<f64>, y: Vec<f64>, style: Style, color: usize) -> Series {
    Series {
        label: label.into(),
        x,
        y,
        style,
        color,
    }
}

/// The shaded `values ± 2 stds` band over `x`, unlabelled.
pub(crate) fn two_sigma_band(x: Vec<f64>, values: &[f64], stds: &[f64], color: usize) -> Series {
    series(
        "",
        x,
        values.iter().zip(stds).map(|(v, s)| v - 2.0 * s).collect(),
        Style::Band(values.iter().zip(stds).map(|(v, s)| v + 2.0 * s).collect()),
        color,
    )
}
