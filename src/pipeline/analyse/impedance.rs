//! The frozen impedance of a simulated battery against its truth: the points of
//! `impedance.csv`, the truth there (`truth_impedance.csv`) and the errors per time (per
//! state of charge) and over all points, with the coverage of the ±2σ bands.

use num_complex::Complex64;

use ltvid_analysis::{FrozenValue, Heatmap};
use ltvid_sim::BatteryRecord;

use crate::pipeline::PipelineError;

/// The points of `impedance.csv`: 7 times evenly over the middle 80 % of the record and 30
/// log-spaced frequencies over the band (time-major).
#[derive(Debug, Clone, PartialEq)]
pub struct ImpedanceGrid {
    /// Times, s.
    pub times: Vec<f64>,
    /// Frequencies, Hz.
    pub frequencies: Vec<f64>,
}

impl ImpedanceGrid {
    /// The grid of `impedance.csv` for a record of `duration_s` and a band `band_hz`.
    pub fn new(duration_s: f64, band_hz: [f64; 2]) -> Self {
        Self::spread(duration_s, band_hz, (7, 0.1, 0.8), 30)
    }

    /// `count` times from `start` to `start + span` of the record (fractions of
    /// `duration_s`), and `frequencies` log-spaced over the band.
    fn spread(
        duration_s: f64,
        band_hz: [f64; 2],
        (count, start, span): (usize, f64, f64),
        frequencies: usize,
    ) -> Self {
        let [f_min, f_max] = band_hz;
        Self {
            times: (0..count)
                .map(|k| duration_s * (start + span * k as f64 / (count - 1) as f64))
                .collect(),
            frequencies: (0..frequencies)
                .map(|k| f_min * (f_max / f_min).powf(k as f64 / (frequencies - 1) as f64))
                .collect(),
        }
    }
}

/// The cell's frozen response at every point of `grid` (time-major), in the
/// convention `sign B/A`: the cell model's impedance `Z = -dV/dI` (current positive on
/// discharge) is `-B/A`, so the truth is `-sign Z`.
pub fn true_response(
    cell: &BatteryRecord,
    grid: &ImpedanceGrid,
    sign: f64,
) -> Result<Vec<(f64, f64, Complex64)>, PipelineError> {
    let frequencies_hz = &grid.frequencies;
    let mut out = Vec::with_capacity(grid.times.len() * frequencies_hz.len());
    for &t in &grid.times {
        let z = cell
            .frozen_impedance(sample_index(cell, t), frequencies_hz)
            .map_err(|source| PipelineError::Simulation {
                context: "battery truth",
                source,
            })?;
        out.extend(
            frequencies_hz
                .iter()
                .zip(z)
                .map(|(f, z)| (t, *f, -sign * z)),
        );
    }
    Ok(out)
}

/// The points grouped by time: `(t, points)` in the order of the points, which are
/// time-major (the layout of `impedance.csv` and of [`true_response`]).
pub(crate) fn by_time<T>(points: &[T], time: impl Fn(&T) -> f64) -> Vec<(f64, Vec<&T>)> {
    let mut groups: Vec<(f64, Vec<&T>)> = Vec::new();
    for p in points {
        match groups.last_mut() {
            Some((t, group)) if *t == time(p) => group.push(p),
            _ => groups.push((time(p), vec![p])),
        }
    }
    groups
}

/// The record's sample nearest to time `t` (s), within the record.
fn sample_index(cell: &BatteryRecord, t: f64) -> usize {
    ((t / cell.ts).round() as usize).min(cell.t.len().saturating_sub(1))
}

/// Errors of the frozen response at one time.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorsAtTime {
    /// Time, s.
    pub t_s: f64,
    /// State of charge of the slow trajectory there.
    pub soc: f64,
    /// Median over the frequencies of `|Z^ - Z| / |Z|`.
    pub median: f64,
    /// Largest of the same.
    pub max: f64,
    /// Frequency of the largest, Hz.
    pub worst_hz: f64,
}

/// Errors of the estimated frozen response against the truth.
#[derive(Debug, Clone, PartialEq)]
pub struct ImpedanceErrors {
    /// Per time of `impedance.csv`.
    pub per_time: Vec<ErrorsAtTime>,
    /// Median over all points.
    pub median: f64,
    /// Largest over all points.
    pub max: f64,
    /// Fraction of the real and imaginary parts within ±2σ of the truth (the posterior
    /// std: the noise).
    pub coverage: f64,
    /// The same with the bands of noise and misfit (`sqrt(std^2 + misfit_std^2)`).
    pub coverage_with_misfit: f64,
}

/// The errors of `estimated` against `truth` (the same points, from [`true_response`]).
fn impedance_errors(
    estimated: &[FrozenValue],
    misfit_std: &[f64],
    truth: &[(f64, f64, Complex64)],
    cell: &BatteryRecord,
) -> ImpedanceErrors {
    let relative: Vec<f64> = estimated
        .iter()
        .zip(truth)
        .map(|(e, (_, _, z))| (e.value - z).norm() / z.norm())
        .collect();
    let covered = |misfit: &dyn Fn(usize) -> f64| {
        estimated
            .iter()
            .zip(truth)
            .enumerate()
            .map(|(i, (e, (_, _, z)))| {
                let m = misfit(i);
                usize::from((e.value.re - z.re).abs() <= 2.0 * e.std_re.hypot(m))
                    + usize::from((e.value.im - z.im).abs() <= 2.0 * e.std_im.hypot(m))
            })
            .sum::<usize>() as f64
            / (2 * estimated.len()).max(1) as f64
    };
    // (t, f, relative error) per point, grouped by time.
    let points: Vec<(f64, f64, f64)> = estimated
        .iter()
        .zip(&relative)
        .map(|(e, r)| (e.t_s, e.f_hz, *r))
        .collect();
    let per_time = by_time(&points, |p| p.0)
        .into_iter()
        .map(|(t, group)| {
            // The first of equal maxima.
            let worst = group
                .iter()
                .fold(group[0], |b, p| if p.2 > b.2 { p } else { b });
            let errors: Vec<f64> = group.iter().map(|p| p.2).collect();
            ErrorsAtTime {
                t_s: t,
                soc: cell.soc_slow[sample_index(cell, t)],
                median: median(&errors),
                max: worst.2,
                worst_hz: worst.1,
            }
        })
        .collect();
    ImpedanceErrors {
        per_time,
        median: median(&relative),
        max: relative.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        coverage: covered(&|_| 0.0),
        coverage_with_misfit: covered(&|i| misfit_std[i]),
    }
}

fn median(x: &[f64]) -> f64 {
    let mut sorted = x.to_vec();
    sorted.sort_by(f64::total_cmp);
    sorted.get(sorted.len() / 2).copied().unwrap_or(f64::NAN)
}

/// The Bode-magnitude map of the frozen response over time and frequency.
#[derive(Debug, Clone, PartialEq)]
pub struct BodeMap {
    /// `20 log10 |sign B/A|` of the estimate, dB.
    pub magnitude_db: Heatmap,
    /// A simulated battery: `100 |Z^ - Z| / |Z|`.
    pub error_percent: Option<Heatmap>,
}

/// Cell edges around `centres` (increasing): midpoints, and half a step beyond the ends.
fn edges(centres: &[f64]) -> Vec<f64> {
    let n = centres.len();
    let step = |i: usize| centres[i + 1] - centres[i];
    let mut out = Vec::with_capacity(n + 1);
    out.push(centres[0] - 0.5 * step(0));
    out.extend(centres.windows(2).map(|w| 0.5 * (w[0] + w[1])));
    out.push(centres[n - 1] + 0.5 * step(n - 2));
    out
}

/// The map on 60 times over the middle 90 % of the record and 40 log-spaced frequencies of
/// the band, and the error against `cell` when simulated.
fn bode_map(
    estimate: &ltvid_estimator::LtvEstimate,
    band_hz: [f64; 2],
    sign: f64,
    cell: Option<&BatteryRecord>,
) -> Result<BodeMap, PipelineError> {
    let (columns, rows) = (60, 40);
    let points = ImpedanceGrid::spread(estimate.duration_s(), band_hz, (columns, 0.05, 0.9), rows);
    let (times, frequencies) = (&points.times, &points.frequencies);
    let values: Vec<Complex64> =
        ltvid_analysis::frozen_response(estimate, times, frequencies, sign)
            .map_err(crate::pipeline::analysis_err)?
            .into_iter()
            .map(|v| v.value)
            .collect();
    let log_f: Vec<f64> = frequencies.iter().map(|f| f.log10()).collect();
    let grid = |value: &dyn Fn(usize, usize) -> f64| Heatmap {
        x_edges: edges(times),
        y_edges: edges(&log_f),
        values: (0..columns)
            .map(|c| (0..rows).map(|r| value(c, r)).collect())
            .collect(),
    };
    let magnitude_db = grid(&|c, r| 20.0 * values[c * rows + r].norm().log10());
    let error_percent = match cell {
        Some(cell) => {
            let truth = true_response(cell, &points, sign)?;
            Some(grid(&|c, r| {
                let z = truth[c * rows + r].2;
                100.0 * (values[c * rows + r] - z).norm() / z.norm()
            }))
        }
        None => None,
    };
    Ok(BodeMap {
        magnitude_db,
        error_percent,
    })
}

/// What `[analysis] impedance` gives: the values of `impedance.csv`, a simulated battery's
/// truth at the same points and the errors there, and the Bode map (when figures are
/// written). All empty without the key.
pub(crate) struct FrozenResponses {
    pub values: Vec<FrozenValue>,
    pub truth: Vec<(f64, f64, Complex64)>,
    /// Per point of `values`: the misfit's std per real component, `delta |Z| / sqrt(2)`.
    pub misfit_std: Vec<f64>,
    pub errors: Option<ImpedanceErrors>,
    pub bode_map: Option<BodeMap>,
}

/// The frozen responses of a run on the grid of `impedance.csv`, with the truth of a
/// simulated `battery`.
pub(crate) fn frozen_responses(
    config: &crate::pipeline::config::ExperimentConfig,
    estimate: &ltvid_estimator::LtvEstimate,
    y_used: &[f64],
    battery: Option<&BatteryRecord>,
) -> Result<FrozenResponses, PipelineError> {
    let Some(sign) = config.analysis.impedance.map(|s| s.sign()) else {
        return Ok(FrozenResponses {
            values: Vec::new(),
            truth: Vec::new(),
            misfit_std: Vec::new(),
            errors: None,
            bode_map: None,
        });
    };
    let grid = ImpedanceGrid::new(estimate.duration_s(), config.estimator.band_hz);
    let values = ltvid_analysis::frozen_response(estimate, &grid.times, &grid.frequencies, sign)
        .map_err(crate::pipeline::analysis_err)?;
    let misfit_std = misfit_std(estimate, y_used, &grid, &values)?;
    let (truth, errors) = match battery {
        Some(cell) => {
            let truth = true_response(cell, &grid, sign)?;
            let errors = impedance_errors(&values, &misfit_std, &truth, cell);
            (truth, Some(errors))
        }
        None => (Vec::new(), None),
    };
    let bode_map = if config.analysis.figures {
        Some(bode_map(estimate, config.estimator.band_hz, sign, battery)?)
    } else {
        None
    };
    Ok(FrozenResponses {
        values,
        truth,
        misfit_std,
        errors,
        bode_map,
    })
}

/// The misfit's std per real component at every point of `values` (time-major on `grid`),
/// from [`ltvid_analysis::misfit_map`] on windows of the estimate's length scale (within
/// the map's shortest window and half the record), less the sensor noise of the estimate's
/// diagnostics (GTLS's; when the noise check kept least squares, the white-noise floor
/// above the band; 0 under least squares).
fn misfit_std(
    estimate: &ltvid_estimator::LtvEstimate,
    y_used: &[f64],
    grid: &ImpedanceGrid,
    values: &[FrozenValue],
) -> Result<Vec<f64>, PipelineError> {
    let d = &estimate.diagnostics;
    let noise = ltvid_analysis::misfit_noise_variance(estimate);
    let shortest = ltvid_analysis::misfit::MIN_WINDOW_SAMPLES as f64 * estimate.sample_time_s();
    let window = d
        .length_scale_s
        .clamp(shortest, 0.5 * estimate.duration_s());
    let map = ltvid_analysis::misfit_map(estimate, y_used, noise, window, &grid.frequencies)
        .map_err(crate::pipeline::analysis_err)?;
    let per_time = grid.frequencies.len();
    Ok(values
        .iter()
        .enumerate()
        .map(|(i, v)| map.relative_at(v.t_s, i % per_time) * v.value.norm() / 2f64.sqrt())
        .collect())
}
