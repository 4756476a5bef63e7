//! Drawing a [`Figure`] with plotters, as SVG and PNG with an embedded font (DejaVu Sans,
//! see `assets/DejaVuSans-LICENSE.txt`), so no system font is needed. Files are written
//! atomically: each to a temporary name in the same directory, then renamed. Compiled
//! with the `figures` feature (on by default).

use std::path::{Path, PathBuf};
use std::sync::Once;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::{Figure, Heatmap, Panel, Series, Style};
use crate::error::{AnalysisError, Result};

/// Series colours by index (the first six as before; eight, so that the seven curves of
/// a Nyquist figure are told apart).
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(120, 120, 120),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(23, 190, 207),
];

static FONT: Once = Once::new();

fn register_font() {
    FONT.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/DejaVuSans.ttf");
        // The font is embedded and valid; failure here would be a build defect.
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .unwrap_or_else(|_| panic!("embedded DejaVu Sans font is invalid"));
    });
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1.0)
    };
    (lo - pad, hi + pad)
}

/// The data ranges of a panel (series, bands, markers and heatmap), padded.
fn panel_ranges(panel: &Panel) -> ((f64, f64), (f64, f64)) {
    let edges = |pick: fn(&Heatmap) -> &Vec<f64>| -> Vec<f64> {
        panel
            .heatmap
            .as_ref()
            .map(|h| pick(h).clone())
            .unwrap_or_default()
    };
    let xs = panel
        .series
        .iter()
        .flat_map(|s| s.x.iter().copied())
        .chain(panel.markers.iter().map(|m| m.0))
        .chain(edges(|h| &h.x_edges));
    let ys = panel
        .series
        .iter()
        .flat_map(|s| {
            let upper = match &s.style {
                Style::Band(u) => u.clone(),
                _ => Vec::new(),
            };
            s.y.iter().copied().chain(upper)
        })
        .chain(panel.markers.iter().map(|m| m.1))
        .chain(edges(|h| &h.y_edges));
    (range(xs), range(ys))
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The heatmap's cells, viridis over its finite range (non-finite cells are left white).
fn draw_heatmap<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    heatmap: &Heatmap,
) -> std::result::Result<(), String> {
    let (lo, hi) = heatmap.value_range();
    let span = if hi > lo { hi - lo } else { 1.0 };
    let mut cells = Vec::new();
    for (c, column) in heatmap.values.iter().enumerate() {
        for (r, v) in column.iter().enumerate() {
            let (Some(x), Some(y)) = (heatmap.x_edges.get(c..c + 2), heatmap.y_edges.get(r..r + 2))
            else {
                continue;
            };
            if v.is_finite() {
                let color = ViridisRGB.get_color(((v - lo) / span) as f32);
                cells.push(Rectangle::new([(x[0], y[0]), (x[1], y[1])], color.filled()));
            }
        }
    }
    chart.draw_series(cells).map_err(|e| e.to_string())?;
    Ok(())
}

/// One series in its style; labelled series get a legend entry.
fn draw_series<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    s: &Series,
) -> std::result::Result<bool, String> {
    let e = |err: DrawingAreaErrorKind<DB::ErrorType>| err.to_string();
    let color = PALETTE[s.color % PALETTE.len()];
    let points: Vec<(f64, f64)> =
        s.x.iter()
            .copied()
            .zip(s.y.iter().copied())
            .filter(|(a, b)| a.is_finite() && b.is_finite())
            .collect();
    // Wide polylines are drawn with miter joins: on dense, jagged series the sharp
    // corners become long spikes in the bitmap, so dense lines are drawn 1 px wide.
    let width = if points.len() > 1000 { 1 } else { 2 };
    let drawn = match &s.style {
        Style::Line => chart
            .draw_series(LineSeries::new(points, color.stroke_width(width)))
            .map_err(e)?,
        Style::Thin => chart
            .draw_series(LineSeries::new(points, color.mix(0.6).stroke_width(1)))
            .map_err(e)?,
        Style::Points => chart
            .draw_series(
                points
                    .into_iter()
                    .map(|p| Circle::new(p, 2, color.mix(0.6).filled())),
            )
            .map_err(e)?,
        Style::Band(upper) => {
            let mut vertices: Vec<(f64, f64)> =
                s.x.iter().copied().zip(s.y.iter().copied()).collect();
            vertices.extend(s.x.iter().copied().zip(upper.iter().copied()).rev());
            chart
                .draw_series(std::iter::once(Polygon::new(
                    vertices,
                    color.mix(0.25).filled(),
                )))
                .map_err(e)?
        }
    };
    if s.label.is_empty() {
        return Ok(false);
    }
    drawn
        .label(s.label.clone())
        .legend(move |(x, y)| Rectangle::new([(x, y - 4), (x + 18, y + 4)], color.filled()));
    Ok(true)
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
) -> std::result::Result<(), String> {
    let e = |err: DrawingAreaErrorKind<DB::ErrorType>| err.to_string();
    let ((x0, x1), (y0, y1)) = panel_ranges(panel);
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(&panel.x_label)
        .y_desc(&panel.y_label)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(e)?;
    if let Some(heatmap) = &panel.heatmap {
        draw_heatmap(&mut chart, heatmap)?;
    }
    let mut legend = false;
    for s in &panel.series {
        legend |= draw_series(&mut chart, s)?;
    }
    if !panel.markers.is_empty() {
        chart
            .draw_series(
                panel
                    .markers
                    .iter()
                    .map(|m| Circle::new(*m, 6, BLACK.stroke_width(2))),
            )
            .map_err(e)?;
    }
    if legend {
        chart
            .configure_series_labels()
            .label_font(("sans-serif", 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.5))
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(e)?;
    }
    Ok(())
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    figure: &Figure,
) -> std::result::Result<(), String> {
    let e = |err: DrawingAreaErrorKind<DB::ErrorType>| err.to_string();
    root.fill(&WHITE).map_err(e)?;
    let columns = figure.columns.max(1);
    let rows = figure.panels.len().div_ceil(columns);
    let areas = root.split_evenly((rows, columns));
    for (area, panel) in areas.iter().zip(&figure.panels) {
        draw_panel(area, panel)?;
    }
    root.present().map_err(e)
}

/// Write `figure` as `<stem>.svg` and `<stem>.png`; returns the two paths.
pub fn write_figure(stem: &Path, figure: &Figure) -> Result<Vec<PathBuf>> {
    register_font();
    if figure.panels.is_empty() {
        return Err(AnalysisError::Empty("figure panels"));
    }
    let fail = |path: &Path, reason: String| AnalysisError::Figure {
        path: path.display().to_string(),
        reason,
    };
    let name = stem
        .file_name()
        .and_then(|n| n.to_str())
        .ok_or_else(|| fail(stem, "no file name".into()))?
        .to_string();
    let dir = stem.parent().unwrap_or(Path::new("."));
    let mut written = Vec::new();
    for ext in ["svg", "png"] {
        let target = dir.join(format!("{name}.{ext}"));
        let tmp = dir.join(format!(".{name}.tmp.{ext}"));
        let result = if ext == "svg" {
            draw(
                SVGBackend::new(&tmp, figure.size).into_drawing_area(),
                figure,
            )
        } else {
            draw(
                BitMapBackend::new(&tmp, figure.size).into_drawing_area(),
                figure,
            )
        };
        if let Err(reason) = result {
            let _ = std::fs::remove_file(&tmp);
            return Err(fail(&target, reason));
        }
        std::fs::rename(&tmp, &target).map_err(|err| fail(&target, err.to_string()))?;
        written.push(target);
    }
    Ok(written)
}
