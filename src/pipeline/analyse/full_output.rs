//! The model of the whole output (`[model] static_map`; `docs/method.md`, "The full-output
//! model"): `y(t) = h(p(t)) + y_d(t)`, with `y_d` the LPV model's response to the whole
//! input (delayed by the run's delay) from rest, along the scheduling column `p`, and `h`
//! the static map, given as a table (an OCV measured apart) or estimated as the P-spline of
//! `y - y_d` against `p` on the identification record
//! ([`ltvid_analysis::full_output::static_map`]).
//!
//! Beyond the identified range of `p` (with extrapolation allowed) the coefficients are
//! held at the range's edge, the static map extended linearly; where the frozen model is
//! unstable (an LPV polynomial at the range's end turning a pole over), the dynamics of the
//! nearest point of the range where it is stable are taken, and `whole_output_unstable`
//! says where.
//!
//! The band `y_full_std` propagates the LPV weights' posterior one coefficient at a time
//! (`lpv.json` keeps each coefficient's weight covariance, not the covariance between
//! coefficients): along each one-sigma direction `s_j` of a coefficient's covariance the
//! response moves by `dy_j = y_d(w + s_j) - y_d(w)`, and `var y = var h(p) + sum_j dy_j^2`.

use ltvid_analysis::full_output::static_map::{StaticMap, fit_static_map};
use ltvid_analysis::full_output::{covariance_root, time_domain::simulate_from_rest};

use rayon::prelude::*;

use crate::pipeline::analyse::lpv_model::{
    FrozenPolynomials, LpvModel, Point, Trajectories, TrajectoriesAlong,
};
use crate::pipeline::analyse::scheduling::Scheduling;
pub use crate::pipeline::analyse::tables::{EcmTable, StaticMapTable};
use crate::pipeline::config::{ExperimentConfig, StaticMapSource};
use crate::pipeline::model::delay::delayed_held;
use crate::pipeline::slow::static_map::{STATIC_MAP_KNOTS, scheduling_column};
use crate::pipeline::{PipelineError, analysis_err};

/// The whole output on a record.
#[derive(Debug, Clone, PartialEq)]
pub struct FullOutput {
    /// `h(p(t)) + y_d(t)` at every sample.
    pub y_full: Vec<f64>,
    /// Its std.
    pub y_full_std: Vec<f64>,
    /// The dynamic part `y_d`.
    pub dynamic: Vec<f64>,
    /// Where the frozen model along the record is unstable (a pole with a positive real
    /// part), so that the dynamics of the nearest stable point of the range are taken
    /// instead: `(lowest p, highest p, share of the samples)`; `None` where stable
    /// throughout.
    pub unstable: Option<(f64, f64, f64)>,
}

/// The `whole_output_unstable` warning of `full` (`where`: "the record" or "this record").
pub fn on_full_output(full: &FullOutput, place: &str) -> Option<crate::pipeline::warning::Warning> {
    let (lo, hi, share) = full.unstable?;
    Some(crate::pipeline::warning::Warning::new(
        crate::pipeline::warning::WarningCode::WholeOutputUnstable,
        format!(
            "the LPV model's frozen poles are unstable for the scheduling variable in [{lo:.4}, {hi:.4}] ({:.1} % of {place}): the whole output takes the dynamics of the nearest point of the identified range where they are stable, and is not to be trusted there",
            100.0 * share
        ),
    ))
}

/// `static_map_mismatch` when the output less the model's dynamic response is further
/// than this share from the static map.
pub const STATIC_MAP_GAIN_TOLERANCE: f64 = 0.05;

/// The gain `g` that brings the static map onto the output less the model's dynamic
/// response, `y - y_d ~ g h(p)` by least squares through zero over the samples of `full`
/// (`None` when the map is zero there). A logged output with a gain (a sensor's scale, a
/// unit) reads `g` off 1 by that gain; the slow part the model misses (its response below
/// the band, a slow polarisation) moves it by that part's share of the map's level only.
pub fn static_map_gain(y: &[f64], full: &FullOutput) -> Option<f64> {
    let (mut cross, mut square) = (0.0, 0.0);
    for ((y, full), dynamic) in y.iter().zip(&full.y_full).zip(&full.dynamic) {
        let h = full - dynamic;
        if (y - dynamic).is_finite() && h.is_finite() {
            cross += (y - dynamic) * h;
            square += h * h;
        }
    }
    (square > 0.0).then(|| cross / square)
}

/// `static_map_mismatch` of `full` on the output `y` (`source`: the map's table, or
/// "estimated"; `place`: "the record" or "this record"), when [`static_map_gain`] is
/// further than [`STATIC_MAP_GAIN_TOLERANCE`] from 1.
pub fn static_map_warning(
    y: &[f64],
    full: &FullOutput,
    (source, place): (&str, &str),
) -> Option<crate::pipeline::warning::Warning> {
    let gain = static_map_gain(y, full)?;
    ((gain - 1.0).abs() > STATIC_MAP_GAIN_TOLERANCE).then(|| {
        crate::pipeline::warning::Warning::new(
            crate::pipeline::warning::WarningCode::StaticMapMismatch,
            format!(
                "{place}'s output less the model's dynamic response is {gain:.4} times the static map ({source}) along the scheduling variable (least squares through zero; more than {:.0} % from 1): a gain on the logged output (its units, a sensor's scale or divider), or a map of another system or in other units; the whole output is not to be trusted",
                100.0 * STATIC_MAP_GAIN_TOLERANCE
            ),
        )
    })
}

/// The frozen `A(s)` has no root with a positive real part (and its roots were found).
fn stable(a: &[f64]) -> bool {
    ltvid_analysis::polynomial_roots(a).is_ok_and(|roots| roots.iter().all(|r| r.re <= 0.0))
}

/// `(lowest p, highest p, share of the samples)` of an unstable stretch.
type UnstableSpan = (f64, f64, f64);

/// Points of the identified range where the dynamics are evaluated.
const STABILITY_GRID: usize = 401;

/// The scheduling value whose dynamics each sample takes: `p` (and `q`) held at the
/// identified range's edge beyond it (a polynomial carried outside can turn a pole
/// unstable), and where the frozen model there is unstable, the nearest point of the range
/// of `p` (at that `q`) where it is stable; with [`FullOutput::unstable`] of the samples so
/// moved. Errors: a point outside the ranges without `allow_extrapolation`.
fn held_points(
    model: &LpvModel,
    (p, q): Scheduling<'_>,
    allow_extrapolation: bool,
) -> Result<(Vec<Point>, Option<UnstableSpan>), PipelineError> {
    let [lo, hi] = model.range;
    let grid: Vec<f64> = (0..STABILITY_GRID)
        .map(|g| lo + (hi - lo) * g as f64 / (STABILITY_GRID - 1) as f64)
        .collect();
    let polynomials = FrozenPolynomials::of(model)?;
    let stable_at =
        |point: Point| -> Result<bool, PipelineError> { Ok(stable(&polynomials.at(point).0)) };
    let stable_grid: Vec<bool> = grid
        .iter()
        .map(|v| stable_at((*v, None)))
        .collect::<Result<_, _>>()?;
    // The nearest stable grid point to `index` (the lower of two as near), at `q` (the
    // grid above at the centre), searched outward from `index`.
    let nearest_stable = |index: usize, q: Option<f64>| -> Result<Option<usize>, PipelineError> {
        for distance in 0..STABILITY_GRID {
            let below = index.checked_sub(distance);
            let above = (distance > 0).then_some(index + distance);
            for g in [below, above]
                .into_iter()
                .flatten()
                .filter(|g| *g < STABILITY_GRID)
            {
                let stable = match q {
                    None => stable_grid[g],
                    Some(_) => stable_at((grid[g], q))?,
                };
                if stable {
                    return Ok(Some(g));
                }
            }
        }
        Ok(None)
    };
    let q_range = model.second_scheduling.as_ref().map(|s| s.range);
    let (mut held, mut span, mut moved) = (Vec::with_capacity(p.len()), None, 0usize);
    for (k, value) in p.iter().enumerate() {
        let q_value = q.zip(q_range).map(|(q, _)| q[k]);
        if !(allow_extrapolation || model.covers_point(*value, q_value)) {
            model.coefficients_at((*value, q_value), false)?;
        }
        let q_held = q_value.zip(q_range).map(|(v, [a, b])| v.clamp(a, b));
        let mut at = value.clamp(lo, hi);
        if !stable_at((at, q_held))? {
            let index = if hi > lo {
                ((at - lo) / (hi - lo) * (STABILITY_GRID - 1) as f64).round() as usize
            } else {
                0
            };
            if let Some(g) = nearest_stable(index, q_held)? {
                at = grid[g];
            }
            moved += 1;
            let (a, b): (f64, f64) = span.unwrap_or((*value, *value));
            span = Some((a.min(*value), b.max(*value)));
        }
        held.push((at, q_held));
    }
    let share = moved as f64 / p.len().max(1) as f64;
    Ok((held, span.map(|(a, b)| (a, b, share))))
}

/// The LPV model's responses to the whole input along a record: the delayed input and the
/// held scheduling points, from which the response `y_d` (the part of the whole output
/// that does not depend on the static map) and its band are simulated.
struct Responses<'a> {
    model: &'a LpvModel,
    input: Vec<f64>,
    /// The coefficients at the held points.
    along: TrajectoriesAlong,
    unstable: Option<UnstableSpan>,
    ts: f64,
}

impl<'a> Responses<'a> {
    /// `model`'s responses for input `u` along `p` (and `q`). Errors: a point outside the
    /// identified ranges without `allow_extrapolation`.
    fn new(
        model: &'a LpvModel,
        (u, scheduling, ts): (&[f64], Scheduling<'_>, f64),
        allow_extrapolation: bool,
    ) -> Result<Self, PipelineError> {
        let (held, unstable) = held_points(model, scheduling, allow_extrapolation)?;
        Ok(Self {
            model,
            input: delayed_held(u, ts, model.delay_s.unwrap_or(0.0)),
            along: FrozenPolynomials::of(model)?.trajectories(&held),
            unstable,
            ts,
        })
    }

    /// The response with `shift` added to one varying coefficient's weights
    /// (`(index, direction)`, to propagate its std). Errors: a response that diverges.
    fn response(&self, shift: Option<(usize, &[f64])>) -> Result<Vec<f64>, PipelineError> {
        let simulate = |(a, b): &Trajectories| {
            simulate_from_rest(a, b, &self.input, self.ts).map_err(analysis_err)
        };
        match shift {
            None => simulate(self.along.base()),
            Some((index, direction)) => simulate(&self.along.shifted(index, direction)),
        }
    }

    /// The whole output: `h(p) + dynamic` and its std, `variance` (the static map's, at
    /// each sample) plus the weights' posterior along each one-sigma direction.
    fn whole(
        &self,
        (map, p): (&StaticMap, &[f64]),
        dynamic: Vec<f64>,
    ) -> Result<FullOutput, PipelineError> {
        let mut variance: Vec<f64> = p.iter().map(|v| map.std_at(*v).powi(2)).collect();
        let directions: Vec<(usize, Vec<f64>)> = self
            .model
            .varying
            .iter()
            .enumerate()
            .flat_map(|(index, c)| {
                covariance_root(&c.covariance)
                    .into_iter()
                    .map(move |d| (index, d))
            })
            .collect();
        // The directions' responses side by side, as many at once as there are threads (a
        // long record holds that many responses, not one per direction), summed in their
        // order: the same numbers as one after another.
        for chunk in directions.chunks(rayon::current_num_threads().max(1)) {
            let moved: Vec<Result<Vec<f64>, PipelineError>> = chunk
                .par_iter()
                .map(|(index, direction)| self.response(Some((*index, direction))))
                .collect();
            for moved in moved {
                for (k, value) in moved?.iter().enumerate() {
                    variance[k] += (value - dynamic[k]).powi(2);
                }
            }
        }
        Ok(FullOutput {
            y_full: p
                .iter()
                .zip(&dynamic)
                .map(|(v, d)| map.eval(*v) + d)
                .collect(),
            y_full_std: variance.iter().map(|v| v.sqrt()).collect(),
            dynamic,
            unstable: self.unstable,
        })
    }
}

/// `model`'s static map. Errors: a model without one, a table that is not a map.
fn static_map_of(model: &LpvModel) -> Result<StaticMap, PipelineError> {
    let table = model.static_map.as_ref().ok_or_else(|| {
        PipelineError::Config("the LPV model has no static map ([model] static_map)".into())
    })?;
    table.map().map_err(PipelineError::Config)
}

/// The whole output of `model` (with its static map) for input `u` along `p` (and `q`),
/// with its band (module docs). Errors: a model without a static map, a point outside the
/// identified ranges without `allow_extrapolation`, a response that diverges.
pub fn full_output(
    model: &LpvModel,
    record: (&[f64], Scheduling<'_>, f64),
    allow_extrapolation: bool,
) -> Result<FullOutput, PipelineError> {
    let map = static_map_of(model)?;
    let responses = Responses::new(model, record, allow_extrapolation)?;
    responses.whole((&map, record.1.0), responses.response(None)?)
}

/// The whole output `h(p) + y_d` of `model` along `p` (and `q`) without its band, the
/// identified ranges left as extrapolation allows (a scheduling signal shifted by its own
/// error, `crate::pipeline::predict::scheduling_error`). Errors: a model without a static
/// map, a response that diverges.
pub fn whole_output_along(
    model: &LpvModel,
    record: (&[f64], Scheduling<'_>, f64),
) -> Result<Vec<f64>, PipelineError> {
    let map = static_map_of(model)?;
    let dynamic = Responses::new(model, record, true)?.response(None)?;
    Ok(record
        .1
        .0
        .iter()
        .zip(dynamic)
        .map(|(p, d)| map.eval(*p) + d)
        .collect())
}

/// One record of the whole-output fit: input, output, scheduling columns, sample time.
pub type WholeRecord<'a> = (&'a [f64], &'a [f64], Scheduling<'a>, f64);

/// `model` with the run's static map and delay, and its whole output on the
/// identification record: the response to the whole input, then `h` from `[model]
/// static_map`, the slow stage's table (`table`, with its source) as it is, or the P-spline
/// of `y - y_d` against `p` (`None` when the key is absent: the model is left as it is).
pub fn with_static_map(
    config: &ExperimentConfig,
    model: &mut LpvModel,
    record: WholeRecord<'_>,
    (table, delay_s): (Option<&(StaticMap, String)>, f64),
) -> Result<Option<FullOutput>, PipelineError> {
    let whole = with_static_map_on_records(config, model, &[record], (table, delay_s))?;
    Ok(whole.map(|mut w| w.remove(0)))
}

/// [`with_static_map`] on several records of one system: the estimated map is the P-spline
/// of every record's `y - y_d` against `p` at once; the whole output of each record.
pub fn with_static_map_on_records(
    config: &ExperimentConfig,
    model: &mut LpvModel,
    records: &[WholeRecord<'_>],
    (table, delay_s): (Option<&(StaticMap, String)>, f64),
) -> Result<Option<Vec<FullOutput>>, PipelineError> {
    let Some(source) = &config.model.candidates.static_map else {
        return Ok(None);
    };
    scheduling_column(config)?;
    model.delay_s = (delay_s != 0.0).then_some(delay_s);
    let mut responses = Vec::with_capacity(records.len());
    for (u, _, p, ts) in records {
        let response = Responses::new(model, (u, *p, *ts), true)?;
        let dynamic = response.response(None)?;
        responses.push((response, dynamic));
    }
    let (map, source) = match (source, table) {
        (StaticMapSource::Table(_), Some((map, source))) => (map.clone(), source.clone()),
        (StaticMapSource::Table(path), None) => {
            return Err(PipelineError::Config(format!(
                "[model] static_map {}: the slow stage read no table",
                path.display()
            )));
        }
        (StaticMapSource::Estimate, _) => {
            let (mut points, mut slow) = (Vec::new(), Vec::new());
            for ((_, y, (p, _), _), (_, dynamic)) in records.iter().zip(&responses) {
                points.extend_from_slice(p);
                slow.extend(y.iter().zip(dynamic).map(|(a, b)| a - b));
            }
            let fit = fit_static_map(&points, &slow, STATIC_MAP_KNOTS).map_err(analysis_err)?;
            (fit.map, StaticMapTable::ESTIMATED.to_string())
        }
    };
    let mut whole = Vec::with_capacity(records.len());
    for ((_, _, (p, _), _), (response, dynamic)) in records.iter().zip(responses) {
        whole.push(response.whole((&map, p), dynamic)?);
    }
    model.static_map = Some(StaticMapTable::of(&map, source));
    Ok(Some(whole))
}
