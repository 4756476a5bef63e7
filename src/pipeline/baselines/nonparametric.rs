//! The nonparametric operando response beside the LTV estimate (`[baseline] nonparametric`;
//! `ltvid_analysis::nonparametric`, `docs/method.md`, "Baselines"): at the excited lines and
//! the times of `impedance.csv`, with the LTV frozen response at the same points and, for a
//! simulated battery, both against the truth.

use num_complex::Complex64;

use ltvid_estimator::LtvEstimate;
use ltvid_sim::BatteryRecord;

use crate::pipeline::PipelineError;
use crate::pipeline::analyse::impedance::{ImpedanceGrid, true_response};
use crate::pipeline::analysis_err;
use crate::pipeline::config::ExperimentConfig;

/// One point of the nonparametric estimate.
#[derive(Debug, Clone, PartialEq)]
pub struct NonparametricPoint {
    /// Time, s.
    pub t_s: f64,
    /// Excited line, Hz.
    pub f_hz: f64,
    /// The smoothed per-period response, in the sign of `[analysis] impedance`.
    pub value: Complex64,
    /// Its std, real part.
    pub std_re: f64,
    /// Its std, imaginary part.
    pub std_im: f64,
}

/// Errors at one time of both estimates against the truth.
#[derive(Debug, Clone, PartialEq)]
pub struct NonparametricErrors {
    /// Time, s.
    pub t_s: f64,
    /// Median and max over the lines of `|G^ - G| / |G|`, nonparametric.
    pub nonparametric: [f64; 2],
    /// The same for the LTV frozen response at the same lines.
    pub ltv: [f64; 2],
}

/// The nonparametric baseline of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct NonparametricBaseline {
    /// Degree of the polynomials in time.
    pub degree: usize,
    /// Periods used.
    pub periods: usize,
    /// The sign of the values (`[analysis] impedance`, `+1` without it).
    pub sign: f64,
    /// The points, time-major (the times of `impedance.csv`, every excited line).
    pub points: Vec<NonparametricPoint>,
    /// Share of the truth's real and imaginary parts inside the nonparametric ±2σ bands
    /// (simulated battery).
    pub coverage: Option<f64>,
    /// Per time, both estimates against the truth (simulated battery).
    pub errors: Vec<NonparametricErrors>,
}

/// Median and max of `values` (not empty).
fn median_max(mut values: Vec<f64>) -> [f64; 2] {
    values.sort_by(f64::total_cmp);
    [values[values.len() / 2], values[values.len() - 1]]
}

/// The baseline of `config`, `None` when `[baseline] nonparametric` is off. Errors: no
/// declared period, and the analysis's (a period that is not whole samples, fewer than 3
/// periods, no excited line in the band).
pub(crate) fn nonparametric_baseline(
    config: &ExperimentConfig,
    (u, y, ts): (&[f64], &[f64], f64),
    estimate: &LtvEstimate,
    battery: Option<&BatteryRecord>,
) -> Result<Option<NonparametricBaseline>, PipelineError> {
    if !config.baseline.nonparametric {
        return Ok(None);
    }
    let Some(period_s) = crate::pipeline::data::period::declared_period(config) else {
        return Err(PipelineError::Config(
            "[baseline] nonparametric needs the excitation's period: give [data] period_s".into(),
        ));
    };
    let sign = config.analysis.impedance.map_or(1.0, |s| s.sign());
    let band = config.estimator.band_hz;
    let response = ltvid_analysis::nonparametric_response(
        u,
        y,
        ts,
        period_s,
        band,
        config.baseline.nonparametric_degree,
        sign,
    )
    .map_err(analysis_err)?;
    let grid = ImpedanceGrid {
        times: ImpedanceGrid::new(estimate.duration_s(), band).times,
        frequencies: response.lines_hz.clone(),
    };
    let mut points = Vec::with_capacity(grid.times.len() * grid.frequencies.len());
    for t in &grid.times {
        for (line, f) in grid.frequencies.iter().enumerate() {
            let (value, std_re, std_im) = response.at(line, *t);
            points.push(NonparametricPoint {
                t_s: *t,
                f_hz: *f,
                value,
                std_re,
                std_im,
            });
        }
    }
    let (coverage, errors) = match battery {
        Some(cell) => against_truth(cell, estimate, &grid, &points, sign)?,
        None => (None, Vec::new()),
    };
    Ok(Some(NonparametricBaseline {
        degree: response.degree,
        periods: response.period_times_s.len(),
        sign,
        points,
        coverage,
        errors,
    }))
}

/// The nonparametric response's ±2σ coverage of a simulated cell's truth, and both
/// estimates' median and max relative errors per time against it.
fn against_truth(
    cell: &BatteryRecord,
    estimate: &LtvEstimate,
    grid: &ImpedanceGrid,
    points: &[NonparametricPoint],
    sign: f64,
) -> Result<(Option<f64>, Vec<NonparametricErrors>), PipelineError> {
    let truth = true_response(cell, grid, sign)?;
    let ltv = ltvid_analysis::frozen_response(estimate, &grid.times, &grid.frequencies, sign)
        .map_err(analysis_err)?;
    let per = grid.frequencies.len();
    let mut inside = 0usize;
    for (p, (_, _, z)) in points.iter().zip(&truth) {
        let d = p.value - z;
        inside += usize::from(d.re.abs() <= 2.0 * p.std_re);
        inside += usize::from(d.im.abs() <= 2.0 * p.std_im);
    }
    let errors = grid
        .times
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let range = i * per..(i + 1) * per;
            let relative = |value: &dyn Fn(usize) -> Complex64| {
                median_max(
                    range
                        .clone()
                        .map(|j| (value(j) - truth[j].2).norm() / truth[j].2.norm())
                        .collect(),
                )
            };
            NonparametricErrors {
                t_s: *t,
                nonparametric: relative(&|j| points[j].value),
                ltv: relative(&|j| ltv[j].value),
            }
        })
        .collect();
    Ok((Some(inside as f64 / (2 * points.len()) as f64), errors))
}

/// report.md's section: the periods and degree, and for a simulated battery both
/// estimates' errors per time against the truth at the excited lines.
pub(crate) fn report_section(np: &NonparametricBaseline) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let lines = np
        .points
        .iter()
        .filter(|p| p.t_s == np.points[0].t_s)
        .count();
    let _ = writeln!(
        s,
        "\n## Baseline: nonparametric response at the excited lines (`baseline.csv`, docs/method.md \"Baselines\")\n\nThe ratio of the output's and input's DFTs at each of the {lines} excited lines in each of {} excitation periods, smoothed per line by a polynomial of degree {} in time.",
        np.periods, np.degree
    );
    if let Some(coverage) = np.coverage {
        let _ = writeln!(
            s,
            "Its ±2σ bands hold {:.1} % of the truth's real and imaginary parts.\n\n| t (s) | nonparametric median | max | LTV median | max |\n|---|---|---|---|---|",
            100.0 * coverage
        );
        for e in &np.errors {
            let _ = writeln!(
                s,
                "| {:.0} | {:.3} % | {:.2} % | {:.3} % | {:.2} % |",
                e.t_s,
                100.0 * e.nonparametric[0],
                100.0 * e.nonparametric[1],
                100.0 * e.ltv[0],
                100.0 * e.ltv[1]
            );
        }
    }
    s
}
