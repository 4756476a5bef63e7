//! Figures are written as SVG and PNG, atomically, and fail cleanly on bad paths.

use ltvid_analysis::{Figure, Panel, Series, Style, write_figure};

fn figure() -> Figure {
    let x: Vec<f64> = (0..200).map(|i| i as f64 * 0.1).collect();
    let y: Vec<f64> = x.iter().map(|v| v.sin()).collect();
    let lo: Vec<f64> = y.iter().map(|v| v - 0.2).collect();
    let hi: Vec<f64> = y.iter().map(|v| v + 0.2).collect();
    Figure {
        panels: vec![
            Panel {
                title: "sine with band".into(),
                x_label: "time (s)".into(),
                y_label: "value (-)".into(),
                series: vec![
                    Series {
                        label: "band".into(),
                        x: x.clone(),
                        y: lo,
                        style: Style::Band(hi),
                        color: 0,
                    },
                    Series {
                        label: "sin".into(),
                        x: x.clone(),
                        y: y.clone(),
                        style: Style::Line,
                        color: 0,
                    },
                ],
                markers: vec![(0.0, 0.0), (std::f64::consts::PI, 0.0)],
                heatmap: None,
            },
            Panel {
                title: "points".into(),
                x_label: "x".into(),
                y_label: "y".into(),
                series: vec![Series {
                    label: String::new(),
                    x,
                    y,
                    style: Style::Points,
                    color: 1,
                }],
                markers: vec![],
                heatmap: None,
            },
        ],
        columns: 2,
        size: (1000, 400),
    }
}

#[test]
fn writes_svg_and_png_without_temporary_files() {
    let dir = std::env::temp_dir().join(format!("ltvid-figures-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let paths = write_figure(&dir.join("demo"), &figure()).unwrap();
    assert_eq!(paths.len(), 2);
    let svg = std::fs::read_to_string(&paths[0]).unwrap();
    assert!(svg.contains("<svg") && svg.contains("sine with band") && svg.contains("time (s)"));
    let png = std::fs::read(&paths[1]).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    assert!(png.len() > 10_000, "a rendered figure, not an empty image");
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_missing_directory_is_an_error_and_leaves_nothing() {
    let err = write_figure(
        std::path::Path::new("/nonexistent-ltvid-dir/fig"),
        &figure(),
    )
    .unwrap_err();
    assert!(
        err.to_string().contains("/nonexistent-ltvid-dir/fig.svg"),
        "{err}"
    );
    let empty = Figure {
        panels: vec![],
        columns: 1,
        size: (100, 100),
    };
    assert!(write_figure(std::path::Path::new("/tmp/x"), &empty).is_err());
}

#[test]
fn a_heatmap_is_drawn_from_the_low_to_the_high_end_of_viridis() {
    use ltvid_analysis::Heatmap;
    let heatmap = Heatmap {
        x_edges: vec![0.0, 1.0, 2.0, 3.0],
        y_edges: vec![0.0, 1.0, 2.0],
        values: vec![vec![0.0, 1.0], vec![2.0, f64::NAN], vec![3.0, 4.0]],
    };
    assert_eq!(heatmap.value_range(), (0.0, 4.0));
    let figure = Figure {
        panels: vec![Panel {
            title: "map".into(),
            heatmap: Some(heatmap),
            ..Panel::default()
        }],
        columns: 1,
        size: (400, 300),
    };
    let dir = std::env::temp_dir().join(format!("ltvid-heatmap-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let paths = write_figure(&dir.join("map"), &figure).unwrap();
    let svg = std::fs::read_to_string(&paths[0]).unwrap().to_uppercase();
    // Plotters' viridis runs from #440154 (the smallest value) to #FEE825 (the largest);
    // the NaN cell is left out: 5 cells, 5 colours.
    assert!(svg.contains("FILL=\"#440154\""), "low end missing");
    assert!(svg.contains("FILL=\"#FEE825\""), "high end missing");
    let cells = ["#440154", "#3A528A", "#23918C", "#60C861", "#FEE825"];
    assert!(
        cells.iter().all(|c| svg.contains(&format!("FILL=\"{c}\""))),
        "cell colours"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
