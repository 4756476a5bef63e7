//! The options of `ltvid.fit` and `fit_many`: the dict the Python layer resolves, and the
//! estimator it builds.

use pyo3::prelude::*;

use ltvid::estimator::{
    BinWeighting, Coefficient, Controller, Feedback, Hyper, Intersample, LtvEstimator, Method,
    NoiseCheck,
};

/// The estimator's options, as the TOML keys name them: the dict the Python layer resolves
/// (`ltvid._options`), read item by item.
#[derive(Clone, FromPyObject)]
#[pyo3(from_item_all)]
pub(crate) struct Options {
    na: usize,
    nb: usize,
    varying: Vec<String>,
    fixed: Option<String>,
    pub(crate) band_hz: (f64, f64),
    length_scale_s: Option<f64>,
    prior_std: Option<f64>,
    method: String,
    weighting: String,
    noise_check: String,
    input_intersample: String,
    pub(crate) iwls_iterations: usize,
    transient_terms: Option<usize>,
    smooth_term: bool,
    /// The loop's controller `u = C (r - y)` as JSON (`ltvid_estimator::Controller`'s
    /// serde form), or open loop.
    controller: Option<String>,
    /// Tones between the lines fitted beside the model, Hz.
    tones_hz: Vec<f64>,
}

/// A TOML enum value (`"gtls"`, `"zoh"`) through the crates' own serde names.
pub(crate) fn parse_enum<T: for<'de> serde::Deserialize<'de>>(
    key: &str,
    value: &str,
) -> Result<T, String> {
    serde_json::from_value(serde_json::Value::String(value.into()))
        .map_err(|e| format!("{key} = {value:?}: {e}"))
}

impl Options {
    pub(crate) fn estimator(&self) -> Result<LtvEstimator, String> {
        let method: Method = parse_enum("method", &self.method)?;
        let weighting: BinWeighting = parse_enum("weighting", &self.weighting)?;
        let noise_check: NoiseCheck = parse_enum("noise_check", &self.noise_check)?;
        let intersample: Intersample = parse_enum("input_intersample", &self.input_intersample)?;
        let hyper = |v: Option<f64>| v.map_or(Hyper::Auto, Hyper::Fixed);
        let feedback = match &self.controller {
            None => Feedback::Open,
            Some(json) => Feedback::Closed(
                serde_json::from_str::<Controller>(json)
                    .map_err(|e| format!("controller {json}: {e}"))?,
            ),
        };
        let mut builder = LtvEstimator::builder()
            .orders(self.na, self.nb)
            .varying(
                self.varying
                    .iter()
                    .map(Coefficient::try_from)
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(|e| e.to_string())?,
            )
            .fixed(
                self.fixed
                    .as_deref()
                    .map(Coefficient::try_from)
                    .transpose()
                    .map_err(|e| e.to_string())?,
            )
            .band_hz(self.band_hz.0, self.band_hz.1)
            .length_scale_s(hyper(self.length_scale_s))
            .prior_std(hyper(self.prior_std))
            .method(method)
            .weighting(weighting)
            .noise_check(noise_check)
            .intersample(intersample)
            .iwls(self.iwls_iterations)
            .smooth_term(self.smooth_term)
            .tones_hz(self.tones_hz.clone())
            .feedback(feedback);
        if let Some(r) = self.transient_terms {
            builder = builder.transient_terms(r);
        }
        builder.build().map_err(|e| e.to_string())
    }
}
