//! The battery engineer's baseline (`[baseline] ecm`; `docs/method.md`, "The equivalent
//! circuit"): `R0 + n RC` with parameters quadratic in the scheduling column and its own
//! open-circuit voltage, `n` by BIC up to `ecm_max_stages`, fitted on the whole record
//! (input delayed by the run's delay) by [`ltvid_analysis::full_output::ecm`]. It is kept in
//! `lpv.json` so that `predict` runs it beside the LTV model on another record.

use ltvid_analysis::full_output::ecm::fit_ecm_by_bic_on_records;

use crate::pipeline::analyse::scheduling::Scheduling;
use crate::pipeline::analyse::tables::{EcmTable, RefusedCircuit};
use crate::pipeline::config::ExperimentConfig;
use crate::pipeline::model::delay::delayed_held;
use crate::pipeline::warning::{Warning, WarningCode};
use crate::pipeline::{PipelineError, analysis_err};

/// One record of the circuit's fit: current, voltage, scheduling columns, sample time.
pub type EcmRecord<'a> = (&'a [f64], &'a [f64], Scheduling<'a>, f64);

/// Degree of each circuit parameter's polynomial in the scheduling variable.
pub const ECM_DEGREE: usize = 2;
/// Knots of the circuit's open-circuit-voltage spline.
pub const ECM_KNOTS: usize = 30;

/// The circuit of `[baseline] ecm` on the record (`None` when not asked for, or when no
/// circuit could be fitted: `circuit_not_fitted` then goes to `warnings`). Errors: no
/// scheduling column.
pub fn ecm_baseline(
    config: &ExperimentConfig,
    record: EcmRecord<'_>,
    delay_s: f64,
    warnings: &mut Vec<Warning>,
) -> Result<Option<EcmTable>, PipelineError> {
    ecm_baseline_on_records(config, &[record], delay_s, warnings)
}

/// [`ecm_baseline`] on several records of one cell at once (each from rest; the sample time
/// is the first record's, the runs checked the others equal).
pub fn ecm_baseline_on_records(
    config: &ExperimentConfig,
    records: &[EcmRecord<'_>],
    delay_s: f64,
    warnings: &mut Vec<Warning>,
) -> Result<Option<EcmTable>, PipelineError> {
    if !config.baseline.ecm {
        return Ok(None);
    }
    if config
        .data
        .as_ref()
        .and_then(|d| d.scheduling.as_ref())
        .is_none()
    {
        return Err(PipelineError::Config(
            "[baseline] ecm needs the scheduling variable (the state of charge) as a CSV column ([data] scheduling)".into(),
        ));
    }
    let ts = records.first().map_or(1.0, |r| r.3);
    let inputs: Vec<Vec<f64>> = records
        .iter()
        .map(|(u, _, _, ts)| delayed_held(u, *ts, delay_s))
        .collect();
    let joined: Vec<_> = records
        .iter()
        .zip(&inputs)
        .map(|((_, y, (p, q), _), input)| (&input[..], *y, *p, *q))
        .collect();
    // The quadratic first; a lower degree when no circuit of it is one (a polynomial over a
    // wide range of the state of charge that turns a resistance negative near an end).
    let mut refused = Vec::new();
    for degree in (0..=ECM_DEGREE).rev() {
        match fit_ecm_by_bic_on_records(
            &joined,
            ts,
            (config.baseline.ecm_max_stages, degree, ECM_KNOTS),
        ) {
            Ok(choice) => {
                refused.extend(
                    choice
                        .refused
                        .into_iter()
                        .map(|(stages, reason)| RefusedCircuit {
                            stages: Some(stages),
                            degree,
                            reason,
                        }),
                );
                return Ok(Some(EcmTable::of(&choice.ecm, choice.criteria, refused)));
            }
            Err(error) => {
                refused.push(RefusedCircuit {
                    stages: None,
                    degree,
                    reason: error.reason(),
                });
            }
        }
    }
    // Every degree failed: the first refusal is the quadratic's.
    let cause = refused.first().map_or("", |r| &r.reason[..]);
    warnings.push(Warning::new(
        WarningCode::CircuitNotFitted,
        format!("no equivalent circuit could be fitted with its parameters quadratic, linear or constant in the scheduling variable (the quadratic's: {cause}); the run goes on without the circuit baseline"),
    ));
    Ok(None)
}

/// The voltage `table`'s circuit gives for the current `u` along `p` (the run's delay held
/// at the record's ends, as the full-output model's input): on the identification record
/// and on a record `predict` is given.
pub fn ecm_voltage(
    table: &EcmTable,
    (u, scheduling, ts): (&[f64], Scheduling<'_>, f64),
    delay_s: f64,
) -> Result<Vec<f64>, PipelineError> {
    let circuit = table.circuit().map_err(PipelineError::Config)?;
    if circuit.second.is_some() && scheduling.1.is_none() {
        return Err(PipelineError::Config(
            "the equivalent circuit is scheduled also on a second column: give it as the second [data] scheduling".into(),
        ));
    }
    let scheduling = (
        scheduling.0,
        scheduling.1.filter(|_| circuit.second.is_some()),
    );
    circuit
        .simulate(&delayed_held(u, ts, delay_s), scheduling, ts)
        .map_err(analysis_err)
}
