//! The paper's figures, composed from a run: frozen poles over time (Fig. 3), measured vs
//! simulated output (Fig. 5), the time-varying pole map with the trend and the scatter of
//! `a0` against the angle (Fig. 6). Black circles mark where the slow angle crosses
//! multiples of pi/2.

pub(crate) mod baseline;
pub(crate) mod impedance;
pub(crate) mod parts;
pub(crate) mod residual;

use std::f64::consts::FRAC_PI_2;

use ltvid_analysis::{Figure, Panel, Style};

use crate::pipeline::figures::parts::series;

use crate::pipeline::run::RunOutput;

/// Grid indices where the slow angle crosses `k pi/2`.
fn crossings(slow: &[f64], grid: &[usize]) -> Vec<usize> {
    let mut out = Vec::new();
    for w in grid.windows(2) {
        let (a, b) = (slow[w[0]] / FRAC_PI_2, slow[w[1]] / FRAC_PI_2);
        if a.floor() != b.floor() || a == a.round() {
            out.push(w[1]);
        }
    }
    out.dedup();
    out
}

/// What the figures of one run share: the grid times, the slow angle and the grid points
/// where it crosses `k pi/2` (marked in every panel).
struct Context<'a> {
    run: &'a RunOutput,
    grid: &'a [usize],
    t: Vec<f64>,
    slow: Vec<f64>,
    marks: Vec<usize>,
    /// Words for the scheduling variable: the angle, or a generic one.
    words: Words,
}

/// Labels of the scheduling variable in the figures.
struct Words {
    /// "the angle" or "the scheduling variable".
    against: &'static str,
    /// Axis label of the scheduling variable.
    axis: &'static str,
    /// Title and axis label of the output panel.
    output: (&'static str, &'static str),
    /// Title and axis label of the slow-output panel.
    slow: (&'static str, &'static str),
}

impl Words {
    fn new(angle: bool) -> Self {
        if angle {
            Self {
                against: "the angle",
                axis: "theta (rad)",
                output: ("Output angle and its trend", "theta (rad)"),
                slow: ("Slow angle", "theta_L (rad)"),
            }
        } else {
            Self {
                against: "the scheduling variable",
                axis: "scheduling variable",
                output: ("Output and its trend", "y"),
                slow: ("Slow output", "y_L"),
            }
        }
    }
}

impl<'a> Context<'a> {
    fn new(run: &'a RunOutput) -> Self {
        let grid = &run.grid;
        let slow: Vec<f64> = match (&run.truth, &run.trends) {
            (Some(truth), _) => truth.truth.y_slow.clone(),
            (None, Some((_, y_trend))) => y_trend.clone(),
            (None, None) => run.y.clone(),
        };
        Self {
            run,
            grid,
            t: grid.iter().map(|i| run.t[*i]).collect(),
            // Multiples of pi/2 mean something for an angle only.
            marks: if run.scheduling_is_angle {
                crossings(&slow, grid)
            } else {
                Vec::new()
            },
            slow,
            words: Words::new(run.scheduling_is_angle),
        }
    }

    /// Position on the grid of sample `i`.
    fn grid_pos(&self, i: usize) -> usize {
        self.grid.iter().position(|g| *g == i).unwrap_or(0)
    }

    /// `(t, value)` at the marks.
    fn mark_at(&self, values: &dyn Fn(usize) -> f64) -> Vec<(f64, f64)> {
        self.marks
            .iter()
            .map(|i| (self.run.t[*i], values(*i)))
            .collect()
    }

    /// Real and imaginary parts of the frozen poles over time, estimate with bands and the
    /// truth when simulated.
    fn pole_panels(&self) -> (Panel, Panel) {
        let run = self.run;
        let mut re_panel = Panel {
            title: "Frozen poles: real part".into(),
            x_label: "time (s)".into(),
            y_label: "Re p (1/s)".into(),
            ..Panel::default()
        };
        let mut im_panel = Panel {
            title: "Frozen poles: imaginary part".into(),
            x_label: "time (s)".into(),
            y_label: "Im p (rad/s)".into(),
            ..Panel::default()
        };
        self.truth_pole_series(&mut re_panel, &mut im_panel);
        self.estimated_pole_series(&mut re_panel, &mut im_panel);
        // A model without output dynamics (na = 0) has no poles and no markers on them.
        if let Some(first) = run.poles.branches.first() {
            re_panel.markers = self.mark_at(&|i| first[self.grid_pos(i)].re);
            im_panel.markers = self.mark_at(&|i| first[self.grid_pos(i)].im);
        }
        (re_panel, im_panel)
    }

    /// The true frozen poles (along the slow trajectory and on the raw angle), simulations
    /// only.
    fn truth_pole_series(&self, re_panel: &mut Panel, im_panel: &mut Panel) {
        let (run, grid, t) = (self.run, self.grid, &self.t);
        if let Some(truth) = &run.truth {
            for b in 0..2 {
                let label = if b == 0 {
                    "truth (slow trajectory)"
                } else {
                    ""
                };
                let raw_label = if b == 0 { "truth on raw angle" } else { "" };
                re_panel.series.push(series(
                    raw_label,
                    t.clone(),
                    grid.iter()
                        .map(|i| truth.truth.poles_raw[*i][b].re)
                        .collect(),
                    Style::Thin,
                    3,
                ));
                im_panel.series.push(series(
                    raw_label,
                    t.clone(),
                    grid.iter()
                        .map(|i| truth.truth.poles_raw[*i][b].im)
                        .collect(),
                    Style::Thin,
                    3,
                ));
                re_panel.series.push(series(
                    label,
                    t.clone(),
                    grid.iter().map(|i| truth.truth.poles[*i][b].re).collect(),
                    Style::Line,
                    1,
                ));
                im_panel.series.push(series(
                    label,
                    t.clone(),
                    grid.iter().map(|i| truth.truth.poles[*i][b].im).collect(),
                    Style::Line,
                    1,
                ));
            }
        }
    }

    /// The estimated frozen poles with their +-2 std bands.
    fn estimated_pole_series(&self, re_panel: &mut Panel, im_panel: &mut Panel) {
        let (run, t) = (self.run, &self.t);
        for (b, branch) in run.poles.branches.iter().enumerate() {
            let re: Vec<f64> = branch.iter().map(|p| p.re).collect();
            let im: Vec<f64> = branch.iter().map(|p| p.im).collect();
            let band = |v: &[f64], s: &[f64], sign: f64| -> Vec<f64> {
                v.iter()
                    .zip(s)
                    .map(|(a, b)| a + sign * 2.0 * b.min(10.0))
                    .collect()
            };
            let label = if b == 0 { "estimate" } else { "" };
            let band_label = if b == 0 { "estimate +-2 std" } else { "" };
            re_panel.series.push(series(
                band_label,
                t.clone(),
                band(&re, &run.poles.std_re[b], -1.0),
                Style::Band(band(&re, &run.poles.std_re[b], 1.0)),
                0,
            ));
            re_panel
                .series
                .push(series(label, t.clone(), re.clone(), Style::Line, 0));
            im_panel.series.push(series(
                band_label,
                t.clone(),
                band(&im, &run.poles.std_im[b], -1.0),
                Style::Band(band(&im, &run.poles.std_im[b], 1.0)),
                0,
            ));
            im_panel
                .series
                .push(series(label, t.clone(), im.clone(), Style::Line, 0));
        }
    }

    /// The measured output and its trend.
    fn angle_panel(&self) -> Panel {
        let (run, grid, t) = (self.run, self.grid, &self.t);
        let mut angle_panel = Panel {
            title: self.words.output.0.into(),
            x_label: "time (s)".into(),
            y_label: self.words.output.1.into(),
            ..Panel::default()
        };
        angle_panel.series.push(series(
            "measured",
            t.clone(),
            grid.iter().map(|i| run.y[*i]).collect(),
            Style::Thin,
            3,
        ));
        if let Some((_, trend)) = &run.trends {
            angle_panel.series.push(series(
                "trend",
                t.clone(),
                grid.iter().map(|i| trend[*i]).collect(),
                Style::Line,
                0,
            ));
        }
        angle_panel.markers = self.mark_at(&|i| self.slow[i]);
        angle_panel
    }

    /// Coefficient `name` against the scheduling signal, with the truth along the slow
    /// trajectory when simulated.
    fn scatter_panel(&self, name: &str, title: &str) -> Option<Panel> {
        let (run, grid, marks, slow) = (self.run, self.grid, &self.marks, &self.slow);
        let (_, values, _) = run.coefficients.iter().find(|c| c.0 == name)?;
        let mut panel = Panel {
            title: format!("{title} against {}", self.words.against),
            x_label: self.words.axis.into(),
            y_label: format!("{name} (model units)"),
            ..Panel::default()
        };
        panel.series.push(series(
            &format!("estimated {name}"),
            grid.iter().map(|i| run.scheduling[*i]).collect(),
            values.clone(),
            Style::Points,
            0,
        ));
        if let Some(truth) = &run.truth {
            let order: usize = name[1..].parse().ok()?;
            if order <= 2 {
                let mut pairs: Vec<(f64, f64)> = grid
                    .iter()
                    .map(|i| (truth.truth.y_slow[*i], truth.truth.coefficients[order][*i]))
                    .collect();
                pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
                let (x, y): (Vec<f64>, Vec<f64>) = pairs.into_iter().unzip();
                panel.series.push(series(
                    "truth along the slow trajectory",
                    x,
                    y,
                    Style::Line,
                    1,
                ));
            }
        }
        panel.markers = marks
            .iter()
            .map(|i| (slow[*i], values[self.grid_pos(*i)]))
            .collect();
        Some(panel)
    }

    /// Fig. 3: frozen poles, the angle and its trend, a0 against the angle.
    fn fig3(&self) -> Figure {
        let (re_panel, im_panel) = self.pole_panels();
        let mut panels = vec![re_panel, im_panel, self.angle_panel()];
        panels.extend(self.scatter_panel("a0", "a0"));
        Figure {
            panels,
            columns: 2,
            size: (1400, 1000),
        }
    }

    /// Fig. 5: measured against simulated output and their difference; a1 against the angle.
    fn fig5(&self) -> Figure {
        let run = self.run;
        let (measured, simulated) = &run.simulated;
        let step = (run.t.len() / 4000).max(1);
        let tt: Vec<f64> = run.t.iter().step_by(step).copied().collect();
        let m: Vec<f64> = measured.iter().step_by(step).copied().collect();
        let s: Vec<f64> = simulated.iter().step_by(step).copied().collect();
        let diff: Vec<f64> = m.iter().zip(&s).map(|(a, b)| a - b).collect();
        let mut fig5 = vec![
            Panel {
                title: match run.fit_estimation {
                    Some(fit) if run.noise_path.loop_controller.is_some() => format!(
                        "Detrended output: measured and simulated through the loop's controller (fit {fit:.3})"
                    ),
                    Some(fit) => format!("Detrended output: measured and simulated (fit {fit:.3})"),
                    None if simulated.is_empty() => {
                        "Detrended output: measured (the simulation was not computed)".into()
                    }
                    None => "Output: measured and simulated (large-signal mode)".into(),
                },
                x_label: "time (s)".into(),
                y_label: "output (band-passed)".into(),
                series: vec![
                    series("measured", tt.clone(), m, Style::Line, 3),
                    series("simulated", tt.clone(), s, Style::Thin, 0),
                ],
                ..Panel::default()
            },
            Panel {
                title: "Difference".into(),
                x_label: "time (s)".into(),
                y_label: "measured - simulated".into(),
                series: vec![series("", tt, diff, Style::Line, 1)],
                ..Panel::default()
            },
        ];
        fig5.extend(self.scatter_panel("a1", "a1"));
        Figure {
            panels: fig5,
            columns: 1,
            size: (1200, 1200),
        }
    }

    /// Fig. 6: the frozen-pole map, the slow angle, a0 against the angle.
    fn fig6(&self) -> Figure {
        let run = self.run;
        let mut map = Panel {
            title: "Time-varying frozen pole map".into(),
            x_label: "Re p (1/s)".into(),
            y_label: "Im p (rad/s)".into(),
            ..Panel::default()
        };
        for (b, branch) in run.poles.branches.iter().enumerate() {
            map.series.push(series(
                if b == 0 { "frozen poles" } else { "" },
                branch.iter().map(|p| p.re).collect(),
                branch.iter().map(|p| p.im).collect(),
                Style::Points,
                b,
            ));
        }
        if let Some(first) = run.poles.branches.first() {
            map.markers = self
                .marks
                .iter()
                .map(|i| (first[self.grid_pos(*i)].re, first[self.grid_pos(*i)].im))
                .collect();
        }
        let mut trend = Panel {
            title: self.words.slow.0.into(),
            x_label: "time (s)".into(),
            y_label: self.words.slow.1.into(),
            ..Panel::default()
        };
        trend.series.push(series(
            &self.words.slow.0.to_lowercase(),
            self.t.clone(),
            self.grid.iter().map(|i| self.slow[*i]).collect(),
            Style::Line,
            0,
        ));
        trend.markers = self.mark_at(&|i| self.slow[i]);
        let mut panels = vec![map, trend];
        panels.extend(self.scatter_panel("a0", "a0"));
        Figure {
            panels,
            columns: 3,
            size: (1800, 600),
        }
    }
}

/// `(stem, figure)` for each figure of the run.
pub fn paper_figures(run: &RunOutput) -> Vec<(String, Figure)> {
    let context = Context::new(run);
    let mut figures = vec![
        ("fig3_frozen_poles".to_string(), context.fig3()),
        ("fig5_simulation".to_string(), context.fig5()),
        ("fig6_pole_map".to_string(), context.fig6()),
    ];
    if !run.impedance.is_empty() {
        figures.push(("fig_nyquist".to_string(), impedance::nyquist(run)));
    }
    if let Some(map) = &run.bode_map {
        figures.push(("fig_bode_map".to_string(), impedance::bode_map(map)));
    }
    if let Some(figure) = crate::pipeline::figures::baseline::baseline_figure(run) {
        figures.push(("fig_baseline".to_string(), figure));
    }
    if let Some(tests) = &run.residual_tests {
        figures.push((
            "fig_residual_tests".to_string(),
            crate::pipeline::figures::residual::residual_figure(tests, run.ts),
        ));
    }
    figures
}
