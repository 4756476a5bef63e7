//! The estimator of an experiment's `[model]` and `[estimator]` tables.

use ltvid_estimator::{Feedback, Hyper, LtvEstimator};

use crate::pipeline::PipelineError;
use crate::pipeline::config::{
    AutoOr, ExperimentConfig, IntersampleSetting, coefficient_named, coefficients_named,
};

fn to_hyper(v: AutoOr<f64>) -> Hyper {
    match v {
        AutoOr::Auto => Hyper::Auto,
        AutoOr::Value(x) => Hyper::Fixed(x),
    }
}

/// The estimator of `config`'s structure and settings (`auto` intersample: band-limited;
/// the structure search resolves it first; `auto` tones: none, `slow::tones` resolves
/// them first).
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
        .smooth_term(e.smooth_term)
        .tones_hz(match &e.tones_hz {
            AutoOr::Value(tones) => tones.clone(),
            AutoOr::Auto => Vec::new(),
        });
    if let Some(r) = e.transient_terms {
        builder = builder.transient_terms(r);
    }
    builder
        .build()
        .map_err(|err| PipelineError::Config(format!("[model]/[estimator]: {err}")))
}
