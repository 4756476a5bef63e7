//! What every stage starts from: the experiment's record, simulated or read (`Loaded`),
//! and its estimator (`estimator`, from `[model]` and `[estimator]`). A leaf of the
//! pipeline: the run, the baselines, the structure search, the LPV model and predict use
//! it, and it uses none of them.

use ltvid_estimator::{Feedback, Hyper, LtvEstimator};

use super::PipelineError;
use super::config::{
    AutoOr, ExperimentConfig, IntersampleSetting, coefficient_named, coefficients_named,
};
use super::data::read_csv;
use super::truth::SimulatedTruth;

/// The slow trends of the input and output (small-signal mode).
pub(crate) type Trends = Option<(Vec<f64>, Vec<f64>)>;

fn to_hyper(v: AutoOr<f64>) -> Hyper {
    match v {
        AutoOr::Auto => Hyper::Auto,
        AutoOr::Value(x) => Hyper::Fixed(x),
    }
}

/// The estimator of `config`'s structure and settings (`auto` intersample: band-limited;
/// the structure search resolves it first).
pub(crate) fn estimator(
    config: &ExperimentConfig,
    feedback: Feedback,
) -> Result<LtvEstimator, PipelineError> {
    let e = &config.estimator;
    let mut builder = LtvEstimator::builder()
        .method(e.method)
        .weighting(e.weighting)
        .noise_check(e.noise_check)
        .feedback(feedback)
        .orders(config.model.na, config.model.nb)
        .varying(coefficients_named(&config.model.varying)?)
        .fixed(
            config
                .model
                .fixed
                .as_deref()
                .map(coefficient_named)
                .transpose()?,
        )
        .band_hz(e.band_hz[0], e.band_hz[1])
        .length_scale_s(to_hyper(e.length_scale_s))
        .prior_std(to_hyper(e.prior_std))
        .iwls(e.iwls_iterations)
        .intersample(match e.input_intersample {
            IntersampleSetting::Given(i) => i,
            IntersampleSetting::Auto => ltvid_estimator::Intersample::BandLimited,
        })
        .smooth_term(e.smooth_term);
    if let Some(r) = e.transient_terms {
        builder = builder.transient_terms(r);
    }
    builder
        .build()
        .map_err(|err| PipelineError::Config(format!("[model]/[estimator]: {err}")))
}

/// The record of a run, simulated or read.
pub(crate) struct Loaded {
    pub(crate) ts: f64,
    pub(crate) t: Vec<f64>,
    pub(crate) time_origin_s: f64,
    pub(crate) u: Vec<f64>,
    pub(crate) y: Vec<f64>,
    pub(crate) scheduling: Vec<f64>,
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
            y: record.y,
            truth: Some(truth),
            reference: Some(record.r),
            battery: None,
        })
    } else {
        let data = config.data.as_ref().expect("checked when parsed");
        let m = read_csv(data, &config.base_dir)?;
        Ok(Loaded {
            ts: m.ts,
            t: m.t,
            time_origin_s: m.time_origin_s,
            u: m.u,
            y: m.y,
            scheduling: m.scheduling,
            truth: None,
            reference: m.reference,
            battery: None,
        })
    }
}
