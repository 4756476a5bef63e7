//! Multi-panel figures as plain data: panels of series (lines, points, shaded bands),
//! marker circles and colour maps; the caller composes the paper's figures from its
//! numbers. [`write_figure`] draws them (plotters, SVG and PNG) with the `figures` feature,
//! on by default: a user of the poles or the simulation who turns default features off
//! does not compile plotters or its font.

#[cfg(feature = "figures")]
mod draw;

#[cfg(feature = "figures")]
pub use draw::write_figure;

/// How a series is drawn.
#[derive(Debug, Clone, PartialEq)]
pub enum Style {
    /// A line.
    Line,
    /// A dashed-looking thin line (drawn thinner and lighter).
    Thin,
    /// Small dots.
    Points,
    /// A shaded band between `y` (lower) and this upper curve.
    Band(Vec<f64>),
}

/// One series of a panel.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend entry.
    pub label: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates (the lower curve of a band).
    pub y: Vec<f64>,
    /// Drawing style.
    pub style: Style,
    /// Palette index (0 = blue, 1 = red, 2 = green, 3 = grey, 4 = orange, 5 = purple).
    pub color: usize,
}

/// One panel.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Panel {
    /// Title above the panel.
    pub title: String,
    /// Horizontal axis label, with units.
    pub x_label: String,
    /// Vertical axis label, with units.
    pub y_label: String,
    /// The series.
    pub series: Vec<Series>,
    /// Points marked with black circles.
    pub markers: Vec<(f64, f64)>,
    /// A colour map drawn under the series.
    pub heatmap: Option<Heatmap>,
}

/// A colour map over a grid of cells (viridis, from the smallest finite value to the
/// largest; the caller states the range, e.g. in the title).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Heatmap {
    /// Cell edges along the horizontal axis (columns + 1 values, increasing).
    pub x_edges: Vec<f64>,
    /// Cell edges along the vertical axis (rows + 1 values, increasing).
    pub y_edges: Vec<f64>,
    /// `values[column][row]`.
    pub values: Vec<Vec<f64>>,
}

impl Heatmap {
    /// Smallest and largest finite value.
    pub fn value_range(&self) -> (f64, f64) {
        self.values
            .iter()
            .flatten()
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(*v), b.max(*v))
            })
    }
}

/// A figure: panels laid out in `columns` columns.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// The panels, row by row.
    pub panels: Vec<Panel>,
    /// Number of columns.
    pub columns: usize,
    /// Size in pixels.
    pub size: (u32, u32),
}
