//! What every later stage starts from: the experiment's record, simulated or read
//! (`Loaded`).

use crate::pipeline::PipelineError;
use crate::pipeline::config::ExperimentConfig;
use crate::pipeline::data::csv::read_csv;
use crate::pipeline::data::truth::SimulatedTruth;

/// The slow trends of the input and output (small-signal mode).
pub(crate) type Trends = Option<(Vec<f64>, Vec<f64>)>;

/// The record of a run, simulated or read.
pub(crate) struct Loaded {
    pub(crate) ts: f64,
    pub(crate) t: Vec<f64>,
    pub(crate) time_origin_s: f64,
    pub(crate) u: Vec<f64>,
    pub(crate) y: Vec<f64>,
    pub(crate) scheduling: Vec<f64>,
    /// The second scheduling signal (`[data] scheduling = [first, second]`).
    pub(crate) scheduling_second: Option<Vec<f64>>,
    pub(crate) truth: Option<SimulatedTruth>,
    pub(crate) reference: Option<Vec<f64>>,
    /// A simulated battery: its frozen impedance is the truth.
    pub(crate) battery: Option<ltvid_sim::BatteryRecord>,
}

/// Simulate `[simulate]` or read `[data]`.
pub(crate) fn load(config: &ExperimentConfig) -> Result<Loaded, PipelineError> {
    if let Some(experiment) = &config.simulate {
        let simulated = experiment
            .simulate()
            .map_err(|source| PipelineError::Simulation {
                context: "[simulate]",
                source,
            })?;
        let record = match simulated {
            ltvid_sim::Simulated::Loop(record) => record,
            ltvid_sim::Simulated::Battery(cell) => {
                return Ok(Loaded {
                    ts: cell.ts,
                    t: cell.t.clone(),
                    time_origin_s: 0.0,
                    u: cell.current.clone(),
                    y: cell.voltage.clone(),
                    scheduling: cell.soc_slow.clone(),
                    scheduling_second: None,
                    truth: None,
                    reference: None,
                    battery: Some(cell),
                });
            }
        };
        let truth = SimulatedTruth {
            system: match experiment {
                ltvid_sim::Experiment::Pendulum(_) => "pendulum",
                _ => "rrr_joint",
            },
            truth: record.truth.clone(),
            r: record.r.clone(),
            diagnostics: record.diagnostics.clone(),
        };
        Ok(Loaded {
            ts: record.ts,
            t: record.t,
            time_origin_s: 0.0,
            u: record.u,
            scheduling: record.y.clone(),
            scheduling_second: None,
            y: record.y,
            truth: Some(truth),
            reference: Some(record.r),
            battery: None,
        })
    } else {
        let Some(data) = config.data.as_ref() else {
            return Err(PipelineError::Config(format!(
                "{}: give one of [simulate] and [data]",
                config.name
            )));
        };
        let m = read_csv(data, &config.base_dir)?;
        Ok(Loaded {
            ts: m.ts,
            t: m.t,
            time_origin_s: m.time_origin_s,
            u: m.u,
            y: m.y,
            scheduling: m.scheduling,
            scheduling_second: m.scheduling_second,
            truth: None,
            reference: m.reference,
            battery: None,
        })
    }
}
