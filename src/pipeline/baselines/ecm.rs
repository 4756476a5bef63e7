//! The battery engineer's baseline (`[baseline] ecm`; `docs/method.md`, "The equivalent
//! circuit"): `R0 + n RC` with parameters quadratic in the scheduling column and its own
//! open-circuit voltage, `n` by BIC up to `ecm_max_stages`, fitted on the whole record
//! (input delayed by the run's delay) by [`ltvid_analysis::full_output::ecm`]. It is kept in
//! `lpv.json` so that `predict` runs it beside the LTV model on another record.

use ltvid_analysis::full_output::ecm::fit_ecm_by_bic;

use crate::pipeline::analyse::tables::EcmTable;
use crate::pipeline::config::ExperimentConfig;
use crate::pipeline::model::delay::delayed_held;
use crate::pipeline::{PipelineError, analysis_err};

/// Degree of each circuit parameter's polynomial in the scheduling variable.
pub const ECM_DEGREE: usize = 2;
/// Knots of the circuit's open-circuit-voltage spline.
pub const ECM_KNOTS: usize = 30;

/// The circuit of `[baseline] ecm` on the record (`None` when not asked for). Errors: no
/// scheduling column, a fit that fails at every stage count.
pub fn ecm_baseline(
    config: &ExperimentConfig,
    (u, y, p, ts): (&[f64], &[f64], &[f64], f64),
    delay_s: f64,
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
    let input = delayed_held(u, ts, delay_s);
    let (ecm, criteria) = fit_ecm_by_bic(
        &input,
        y,
        p,
        ts,
        (config.baseline.ecm_max_stages, ECM_DEGREE, ECM_KNOTS),
    )
    .map_err(analysis_err)?;
    Ok(Some(EcmTable::of(&ecm, criteria)))
}

/// The voltage `table`'s circuit gives for the current `u` along `p` (the run's delay held
/// at the record's ends, as the full-output model's input): on the identification record
/// and on a record `predict` is given.
pub fn ecm_voltage(
    table: &EcmTable,
    (u, p, ts): (&[f64], &[f64], f64),
    delay_s: f64,
) -> Result<Vec<f64>, PipelineError> {
    let circuit = table.circuit().map_err(PipelineError::Config)?;
    circuit
        .simulate(&delayed_held(u, ts, delay_s), p, ts)
        .map_err(analysis_err)
}
