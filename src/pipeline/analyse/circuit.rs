//! `ecm_table.csv`: the LTV model of the whole output as the lookup tables of an equivalent
//! circuit (`docs/method.md`, "The full-output model"): at points of the identified range,
//! the static map as `Open-circuit voltage [V]` and the frozen impedance `Z = sign B/A` as
//! `R0 [Ohm]`, `R1 [Ohm]`, `C1 [F]`, ... (PyBaMM's Thevenin parameter names;
//! [`ltvid_analysis::full_output::circuit::frozen_circuit`]), where its poles are real,
//! negative and distinct and its resistances positive; other points are left out and
//! counted. With a second scheduling variable (a temperature) the table holds each point
//! of the first at [`SECOND_POINTS`] levels of the second over its identified range, in
//! long form (the second column beside the first): the tables of a 2-D lookup.

use ltvid_analysis::full_output::circuit::frozen_circuit;

use crate::pipeline::PipelineError;
use crate::pipeline::analyse::lpv_model::LpvModel;

/// `ecm_table.csv`'s header, rows and the points left out (no circuit there).
pub type CircuitTable = (Vec<String>, Vec<Vec<f64>>, usize);

/// Points of the identified range the table is written at.
pub const CIRCUIT_POINTS: usize = 41;

/// Levels of the second scheduling variable's range the table is written at (its ends,
/// its centre and the quarters between).
pub const SECOND_POINTS: usize = 5;

/// The table: header, rows, and the points left out (no circuit there); `None` without a
/// static map.
pub fn circuit_table(model: &LpvModel, sign: f64) -> Result<Option<CircuitTable>, PipelineError> {
    let Some(table) = &model.static_map else {
        return Ok(None);
    };
    let map = table.map().map_err(PipelineError::Config)?;
    let column = model.scheduling.strip_prefix("column ").unwrap_or("p");
    let stages = model.orders[0];
    let second = model.second_scheduling.as_ref();
    let mut header = vec![column.to_string()];
    // The second variable's levels (`None`: the model has one variable).
    let levels: Vec<Option<f64>> = match second {
        Some(s) => {
            let name = s.scheduling.strip_prefix("column ").unwrap_or("q");
            header.push(name.to_string());
            let [lo, hi] = s.range;
            (0..SECOND_POINTS)
                .map(|i| Some(lo + (hi - lo) * i as f64 / (SECOND_POINTS - 1) as f64))
                .collect()
        }
        None => vec![None],
    };
    header.extend(["Open-circuit voltage [V]".into(), "R0 [Ohm]".into()]);
    for k in 1..=stages {
        header.extend([format!("R{k} [Ohm]"), format!("C{k} [F]")]);
    }
    let [lo, hi] = model.range;
    let (mut rows, mut skipped) = (Vec::new(), 0);
    for j in 0..CIRCUIT_POINTS {
        let p = lo + (hi - lo) * j as f64 / (CIRCUIT_POINTS - 1) as f64;
        for q in &levels {
            let (a, b) = model.polynomials_at((p, *q))?;
            match frozen_circuit(&a, &b, sign) {
                Some((r0, circuit)) if circuit.len() == stages => {
                    let mut row: Vec<f64> = [p].into_iter().chain(*q).collect();
                    row.extend([map.eval(p), r0]);
                    row.extend(circuit.iter().flat_map(|(r, c)| [*r, *c]));
                    rows.push(row);
                }
                _ => skipped += 1,
            }
        }
    }
    Ok(Some((header, rows, skipped)))
}

/// `ecm_table.csv`'s bytes (module docs).
pub fn circuit_csv(header: &[String], rows: &[Vec<f64>]) -> Result<Vec<u8>, PipelineError> {
    crate::pipeline::table::csv(header, rows.iter().cloned())
}
