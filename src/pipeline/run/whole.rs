//! The whole-output stage (after the baselines): the static map and the delay written into
//! the LPV model ([`crate::pipeline::analyse::full_output`]), the equivalent circuit beside
//! it ([`crate::pipeline::baselines::ecm`]), and both models' whole output on the
//! identification record.

use crate::pipeline::PipelineError;
use crate::pipeline::analyse::circuit::{CircuitTable, circuit_table};
use crate::pipeline::analyse::full_output::{
    FullOutput, on_full_output, static_map_warning, with_static_map,
};
use crate::pipeline::analyse::lpv_model::LpvModel;
use crate::pipeline::analyse::output_errors::{OutputErrors, whole_errors, whole_output_csv};
use crate::pipeline::baselines::ecm::{ecm_baseline, ecm_voltage};
use crate::pipeline::config::ExperimentConfig;
use crate::pipeline::data::load::Loaded;
use crate::pipeline::model::delay::Delay;
use crate::pipeline::warning::Warning;
use ltvid_analysis::full_output::static_map::StaticMap;

/// The whole output of a run on its record.
#[derive(Debug, Clone, PartialEq)]
pub struct WholeOutput {
    /// The LTV model's (`None` without `[model] static_map`).
    pub model: Option<FullOutput>,
    /// The equivalent circuit's voltage (`None` without `[baseline] ecm`).
    pub ecm: Option<Vec<f64>>,
    /// Their errors against the measured output, the LTV model's first.
    pub errors: Vec<OutputErrors>,
    /// `ecm_table.csv` (`crate::pipeline::analyse::circuit`): header, rows and the points
    /// left out; `None` without a static map or `[analysis] impedance`.
    pub circuit: Option<CircuitTable>,
}

impl WholeOutput {
    /// `whole_output.csv`.
    pub fn csv(&self, ts: f64, measured: &[f64]) -> Result<Vec<u8>, PipelineError> {
        let full = self
            .model
            .as_ref()
            .map(|f| (&f.y_full[..], &f.y_full_std[..]));
        whole_output_csv(ts, measured, full, self.ecm.as_deref())
    }

    /// summary.json's `whole_output`: the errors and the circuit table's size.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "errors": self.errors,
            "ecm_table_points": self.circuit.as_ref().map(|c| c.1.len()),
            "ecm_table_left_out": self.circuit.as_ref().map(|c| c.2),
        })
    }

    /// report.md's section: each model's RMS error over the record and its largest, and
    /// the circuit `model` keeps (its stages, degree and the circuits refused).
    pub fn report_section(&self, model: Option<&LpvModel>) -> String {
        let mut s = String::from(
            "\n## The whole output on this record (`whole_output.csv`)\n\n| model | RMS error | max error | bias |\n|---|---|---|---|\n",
        );
        for e in &self.errors {
            s.push_str(&format!(
                "| {} | {:.4e} | {:.4e} | {:+.3e} |\n",
                e.model, e.rms, e.max, e.bias
            ));
        }
        if let Some(model) = model
            && let Some(ecm) = &model.ecm
        {
            let second = model.second_scheduling.as_ref().map(|s| &s.scheduling[..]);
            s.push_str(&format!("\n{}\n", ecm.describe(&model.scheduling, second)));
        }
        s
    }
}

/// What the whole-output stage takes: the record, the delay, the slow stage's static map
/// and the LPV model it completes.
pub(crate) type Stage<'a> = (
    &'a Loaded,
    &'a Delay,
    Option<&'a (StaticMap, String)>,
    &'a mut Option<LpvModel>,
);

/// The stage (module docs); `None` when neither `[model] static_map` nor `[baseline] ecm`
/// is set; `first` is the slow stage's static map; `whole_output_unstable`, `static_map_mismatch` (a given map) and `circuit_not_fitted` into `warnings`. Errors: either without an LPV model (no varying coefficient), and those of the
/// map and the circuit.
pub(crate) fn whole_output_stage(
    config: &ExperimentConfig,
    (loaded, delay, first, lpv_model): Stage<'_>,
    (warnings, lap): (&mut Vec<Warning>, &mut dyn FnMut(&'static str)),
) -> Result<Option<WholeOutput>, PipelineError> {
    let wanted = config.model.candidates.static_map.is_some() || config.baseline.ecm;
    if !wanted {
        return Ok(None);
    }
    let model = lpv_model.as_mut().ok_or_else(|| {
        PipelineError::Config(
            "[model] static_map and [baseline] ecm need an LPV model: a coefficient that varies ([model] varying)".into(),
        )
    })?;
    let scheduling = (&loaded.scheduling[..], loaded.scheduling_second.as_deref());
    let record = (&loaded.u[..], &loaded.y[..], scheduling, loaded.ts);
    let full = with_static_map(config, model, record, (first, delay.delay_s))?;
    warnings.extend(full.as_ref().and_then(|f| on_full_output(f, "the record")));
    // An estimated map is fitted to this record's `y - y_d`: only a given one can miss it.
    if let (Some(full), Some((_, source))) = (&full, first) {
        warnings.extend(static_map_warning(&loaded.y, full, (source, "the record")));
    }
    model.ecm = ecm_baseline(config, record, delay.delay_s, warnings)?;
    let ecm = match &model.ecm {
        Some(table) => Some(ecm_voltage(
            table,
            (&loaded.u, scheduling, loaded.ts),
            delay.delay_s,
        )?),
        None => None,
    };
    lap("whole_output");
    let y_full = full.as_ref().map(|f| (&f.y_full[..], &f.y_full_std[..]));
    let p = (&loaded.scheduling[..], model.range);
    let errors = whole_errors(&loaded.y, y_full, ecm.as_deref(), p);
    let circuit = match config.analysis.impedance {
        Some(sign) => circuit_table(model, sign.sign())?,
        None => None,
    };
    Ok(Some(WholeOutput {
        model: full,
        ecm,
        errors,
        circuit,
    }))
}
