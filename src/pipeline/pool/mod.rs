//! **Stage 12, several records, one model** (`[data] csv = ["a.csv", "b.csv"]`;
//! docs/method.md "Several records, one model"). Takes each record's run (one structure for
//! all); gives one LPV model from all of them and its whole output on each record:
//!
//! - each varying coefficient's map `g(p)` is fitted to every record's `(p, a(t))` points at
//!   once, the order by BIC; the weights' covariance is the sum of each record's
//!   `L_r Cov(a_r) L_r'` (the records' estimates are independent, so the points' covariance
//!   is block-diagonal);
//! - each constant is the precision-weighted mean of the records' estimates;
//! - the delay, when estimated, is the precision-weighted mean of the records' delays;
//! - the static map `h(p)` is the P-spline of every record's `y - y_d` at once, and the
//!   equivalent circuit one circuit over every record, each from rest.
//!
//! `outputs` writes the pooled model's files.

pub mod outputs;

use crate::pipeline::analyse::full_output::{
    FullOutput, WholeRecord, on_full_output, static_map_warning, with_static_map_on_records,
};
use crate::pipeline::analyse::lpv_model::{ConstantCoefficient, LpvModel, VaryingCoefficient};
use crate::pipeline::analyse::output_errors::{OutputErrors, whole_errors};
use crate::pipeline::analyse::scheduling::{range_of, second_scheduling};
use crate::pipeline::analyse::{lpv_fit, lpv_points};
use crate::pipeline::baselines::ecm::{ecm_baseline_on_records, ecm_voltage};
use crate::pipeline::config::{ExperimentConfig, coefficient_named};
use crate::pipeline::run::RunOutput;
use crate::pipeline::slow::static_map::first_static_map;
use crate::pipeline::warning::Warning;
use crate::pipeline::{PipelineError, analysis_err};

/// The pooled model's whole output on one record.
#[derive(Debug, Clone, PartialEq)]
pub struct PooledRecord {
    /// The record's experiment name (`<name>_<file stem>`).
    pub name: String,
    /// The LTV model's whole output (`None` without `[model] static_map`).
    pub full: Option<FullOutput>,
    /// The circuit's voltage (`None` without `[baseline] ecm`).
    pub ecm: Option<Vec<f64>>,
    /// Their errors against the measured output.
    pub errors: Vec<OutputErrors>,
}

/// One model from several records.
#[derive(Debug, Clone, PartialEq)]
pub struct Pooled {
    /// The model (`lpv.json`).
    pub model: LpvModel,
    /// Its whole output on each record, in the order of `[data] csv`.
    pub records: Vec<PooledRecord>,
    /// `whole_output_unstable` per record.
    pub warnings: Vec<Warning>,
}

/// The runs' common structure `(orders, fixed, varying)`, or an error naming the record
/// whose structure differs.
fn common_structure(runs: &[&RunOutput]) -> Result<(), PipelineError> {
    let structure = |run: &RunOutput| {
        let varying: Vec<String> = run.lpv.iter().map(|(name, _)| name.clone()).collect();
        (run.estimate.orders(), run.estimate.fixed(), varying)
    };
    let first = structure(runs[0]);
    for run in &runs[1..] {
        let (orders, fixed, varying) = structure(run);
        if (orders, fixed, &varying) != (first.0, first.1, &first.2) {
            return Err(PipelineError::Config(format!(
                "several records need one structure: {} has orders {:?}, fixed {}, varying {:?}, {} has {orders:?}, {fixed}, {varying:?}; give [model] na, nb, fixed and varying (no structure search)",
                runs[0].name, first.0, first.1, first.2, run.name
            )));
        }
        if (run.ts - runs[0].ts).abs() > 1e-9 * runs[0].ts {
            return Err(PipelineError::Config(format!(
                "several records need one sample time: {} has {} s, {} has {} s",
                runs[0].name, runs[0].ts, run.name, run.ts
            )));
        }
    }
    if runs[0].lpv.is_empty() {
        return Err(PipelineError::Config(
            "several records make one LPV model: some coefficient must vary ([model] varying)"
                .into(),
        ));
    }
    Ok(())
}

/// Every record's fitted points of the scheduling variable, at once: `p` of all records
/// in order, each record's `(offset in p, points, sample step)`, and the variable's
/// definition (every record's the same: one experiment).
struct PooledPoints {
    p: Vec<f64>,
    /// The second scheduling variable's points beside `p` (when the experiment has one).
    q: Option<Vec<f64>>,
    parts: Vec<(usize, usize, usize)>,
    definition: String,
}

impl PooledPoints {
    fn of(records: &[(ExperimentConfig, RunOutput)]) -> Self {
        let (mut p, mut q, mut parts) = (Vec::new(), None::<Vec<f64>>, Vec::new());
        let mut definition = String::new();
        for (record, run) in records {
            let scheduling = (&run.scheduling[..], run.scheduling_second.as_deref());
            let points = lpv_points(record, &run.trends, scheduling);
            parts.push((p.len(), points.p.len(), points.step));
            p.extend(points.p);
            if let Some(points_q) = points.q {
                q.get_or_insert_with(Vec::new).extend(points_q);
            }
            definition = points.definition;
        }
        Self {
            p,
            q,
            parts,
            definition,
        }
    }
}

/// One varying coefficient's map from every record's points, with the weights' covariance.
fn pooled_varying(
    config: &ExperimentConfig,
    records: &[(ExperimentConfig, RunOutput)],
    points: &PooledPoints,
    name: &str,
) -> Result<VaryingCoefficient, PipelineError> {
    let coefficient = coefficient_named(name)?;
    let mut a = Vec::with_capacity(points.p.len());
    for ((_, run), (_, len, step)) in records.iter().zip(&points.parts) {
        let series = run
            .estimate
            .sampled_coefficient(coefficient, 0)
            .map_err(analysis_err)?;
        a.extend(series.iter().step_by(*step).take(*len).copied());
    }
    let at = (&points.p[..], points.q.as_deref());
    let fit = lpv_fit(config, at, &a)?;
    let projection = fit.projection_at(at.0, at.1).map_err(analysis_err)?;
    let k = projection.len();
    let mut covariance = vec![vec![0.0; k]; k];
    for ((_, run), (offset, len, step)) in records.iter().zip(&points.parts) {
        let times: Vec<f64> = (0..*len).map(|j| (j * step) as f64 * run.ts).collect();
        let rows: Vec<Vec<f64>> = projection
            .iter()
            .map(|row| row[*offset..offset + len].to_vec())
            .collect();
        let part = run
            .estimate
            .projected_covariance(coefficient, &times, &rows)
            .map_err(analysis_err)?;
        for (total, add) in covariance.iter_mut().zip(&part) {
            total.iter_mut().zip(add).for_each(|(t, v)| *t += v);
        }
    }
    Ok(VaryingCoefficient::of(name, &fit, covariance))
}

/// `(value, std)` of the precision-weighted mean of `(value, std)` pairs (a std of 0, a
/// fixed coefficient or a given delay, gives the first value as it is).
fn precision_weighted(values: &[(f64, f64)]) -> (f64, f64) {
    if values
        .iter()
        .any(|(_, std)| !std.is_finite() || *std <= 0.0)
    {
        return (values[0].0, 0.0);
    }
    let precision: f64 = values.iter().map(|(_, s)| 1.0 / (s * s)).sum();
    let mean = values.iter().map(|(v, s)| v / (s * s)).sum::<f64>() / precision;
    (mean, precision.sqrt().recip())
}

/// The constants of the model, each the precision-weighted mean of the records'.
fn pooled_constants(runs: &[&RunOutput]) -> Result<Vec<ConstantCoefficient>, PipelineError> {
    let mut constants = Vec::new();
    for c in runs[0].estimate.coefficients() {
        if runs[0].estimate.is_varying(c).map_err(analysis_err)? {
            continue;
        }
        let values = runs
            .iter()
            .map(|run| {
                let value = run.estimate.coefficient(c, 0.0)?;
                Ok((value, run.estimate.coefficient_std(c, 0.0)?))
            })
            .collect::<Result<Vec<(f64, f64)>, ltvid_estimator::EstimatorError>>()
            .map_err(analysis_err)?;
        let (value, std) = precision_weighted(&values);
        constants.push(ConstantCoefficient {
            name: c.to_string(),
            value,
            std,
        });
    }
    Ok(constants)
}

/// One model from the runs of `records` (each `(its experiment, its run)`, in the order of
/// `config`'s `[data] csv`), and its whole output on each (module docs). Errors: records of
/// other structures or sample times, no varying coefficient, and those of the fits.
pub fn pool(
    config: &ExperimentConfig,
    records: &[(ExperimentConfig, RunOutput)],
) -> Result<Pooled, PipelineError> {
    let runs: Vec<&RunOutput> = records.iter().map(|(_, run)| run).collect();
    common_structure(&runs)?;
    let points = PooledPoints::of(records);
    let varying = runs[0]
        .lpv
        .iter()
        .map(|(name, _)| pooled_varying(config, records, &points, name))
        .collect::<Result<Vec<_>, _>>()?;
    let constants = pooled_constants(&runs)?;
    let mut model = LpvModel::of(
        config,
        &runs[0].estimate,
        (points.definition.clone(), range_of(&points.p)),
        (constants, varying),
    );
    model.second_scheduling = second_scheduling(config, points.q.as_deref());
    let delays: Vec<(f64, f64)> = runs
        .iter()
        .map(|r| (r.delay.delay_s, r.delay.std_s.unwrap_or(0.0)))
        .collect();
    let delay_s = precision_weighted(&delays).0;
    model.delay_s = (delay_s != 0.0).then_some(delay_s);
    whole_outputs(config, &runs, model, delay_s)
}

/// The static map and the circuit from every record, and the whole output on each.
fn whole_outputs(
    config: &ExperimentConfig,
    runs: &[&RunOutput],
    mut model: LpvModel,
    delay_s: f64,
) -> Result<Pooled, PipelineError> {
    let whole: Vec<WholeRecord> = runs
        .iter()
        .map(|r| {
            let scheduling = (&r.scheduling[..], r.scheduling_second.as_deref());
            (&r.u[..], &r.y[..], scheduling, r.ts)
        })
        .collect();
    let first = first_static_map(config)?;
    let full = with_static_map_on_records(config, &mut model, &whole, (first.as_ref(), delay_s))?;
    let mut warnings = Vec::new();
    model.ecm = ecm_baseline_on_records(config, &whole, delay_s, &mut warnings)?;
    let mut out = Vec::with_capacity(runs.len());
    for (k, run) in runs.iter().enumerate() {
        let full = full.as_ref().map(|f| f[k].clone());
        let ecm = match &model.ecm {
            Some(table) => Some(ecm_voltage(
                table,
                (
                    &run.u,
                    (&run.scheduling, run.scheduling_second.as_deref()),
                    run.ts,
                ),
                delay_s,
            )?),
            None => None,
        };
        let y_full = full.as_ref().map(|f| (&f.y_full[..], &f.y_full_std[..]));
        let errors = whole_errors(
            &run.y,
            y_full,
            ecm.as_deref(),
            (&run.scheduling, model.range),
        );
        let place = format!("record {}", run.name);
        warnings.extend(full.as_ref().and_then(|f| on_full_output(f, &place)));
        if let (Some(full), Some((_, source))) = (&full, &first) {
            warnings.extend(static_map_warning(&run.y, full, (source, &place)));
        }
        out.push(PooledRecord {
            name: run.name.clone(),
            full,
            ecm,
            errors,
        });
    }
    Ok(Pooled {
        model,
        records: out,
        warnings,
    })
}

/// The experiment each record runs as: `config`'s records ([`ExperimentConfig::records`])
/// without the circuit (fitted once, on all of them, by [`pool`]). Errors: several records
/// with a structure search (each record could choose another structure, and one model
/// needs one), before any work.
pub fn record_experiments(
    config: &ExperimentConfig,
) -> Result<Vec<ExperimentConfig>, PipelineError> {
    let records = config.records();
    let searches = !config.model.candidates.is_one_structure()
        || config.estimator.input_intersample == crate::pipeline::config::IntersampleSetting::Auto;
    if records.len() > 1 && searches {
        return Err(PipelineError::Config(format!(
            "[data] csv names {} records, which make one model of one structure: give [model] na, nb, fixed and varying as single values and input_intersample as one (no structure search); search on one record first",
            records.len()
        )));
    }
    Ok(records
        .into_iter()
        .map(|mut record| {
            record.baseline.ecm = false;
            record
        })
        .collect())
}
