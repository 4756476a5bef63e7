//! `[estimator]`: the band, the hyperparameters, the weighting, the tones.

use serde::{Deserialize, Deserializer};

use ltvid_estimator::{BinWeighting, Method, NoiseCheck};

use crate::pipeline::config::analysis::default_true;
use crate::pipeline::config::{AutoOr, IntersampleSetting};

/// `[estimator]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorConfig {
    /// Band `[f_min, f_max]`, Hz (required; exactly two numbers).
    #[serde(deserialize_with = "two_numbers")]
    pub band_hz: [f64; 2],
    /// SE length scale in s, or `"auto"` (default).
    #[serde(default = "auto")]
    pub length_scale_s: AutoOr<f64>,
    /// Prior std in the coefficients' units, or `"auto"` (default).
    #[serde(default = "auto")]
    pub prior_std: AutoOr<f64>,
    /// The most IWLS passes after the first solve (default 10; they stop when the
    /// coefficient trajectories move by less than 1e-5 relative).
    #[serde(default = "default_iwls")]
    pub iwls_iterations: usize,
    /// `band_limited` (default), `zoh`, or `auto` (both are candidates of the structure
    /// search).
    #[serde(default)]
    pub input_intersample: IntersampleSetting,
    /// Transient terms (default `max(na, nb) + 2`).
    #[serde(default)]
    pub transient_terms: Option<usize>,
    /// Include the smooth term `f(t)` (default true).
    #[serde(default = "default_true")]
    pub smooth_term: bool,
    /// `gtls` (default: errors-in-variables, consistent under sensor noise) or `ls`.
    #[serde(default)]
    pub method: Method,
    /// `auto` (default: `residual` for `nb = 0`, `output_error` for `nb >= 1`), `residual`
    /// (IWLS, the paper's) or `output_error` (Sanathanan-Koerner weights over
    /// log-frequency: for responses spanning decades, such as an impedance).
    #[serde(default)]
    pub weighting: BinWeighting,
    /// `out_of_band` (default: GTLS keeps least squares when its noise level is over 100
    /// times the output's white-noise floor above the band) or `off`.
    #[serde(default)]
    pub noise_check: NoiseCheck,
    /// Narrowband output between the excitation's lines, modelled as disturbances:
    /// `"auto"` (default: found in the output's small signal when the excitation's period
    /// is known, `ltvid_signals::narrowband_tones`), or the frequencies in Hz (`[]`: none).
    #[serde(default = "auto")]
    pub tones_hz: AutoOr<Vec<f64>>,
}

impl EstimatorConfig {
    /// The band, the hyperparameters and the given tones (inside the band):
    /// `Err((table, key, message))`.
    pub(super) fn validate(&self) -> Result<(), (&'static str, &'static str, String)> {
        let [f_min, f_max] = self.band_hz;
        if !(f_min.is_finite() && f_max.is_finite() && f_min > 0.0 && f_min < f_max) {
            return Err((
                "estimator",
                "band_hz",
                format!("[{f_min}, {f_max}] must satisfy 0 < f_min < f_max (finite, Hz)"),
            ));
        }
        for (key, value) in [
            ("length_scale_s", self.length_scale_s),
            ("prior_std", self.prior_std),
        ] {
            if let AutoOr::Value(v) = value
                && !(v.is_finite() && v > 0.0)
            {
                return Err((
                    "estimator",
                    key,
                    format!("{v} must be positive and finite, or \"auto\""),
                ));
            }
        }
        match &self.tones_hz {
            AutoOr::Value(tones) => match tones
                .iter()
                .find(|f| !(f.is_finite() && **f > f_min && **f < f_max))
            {
                Some(f) => Err((
                    "estimator",
                    "tones_hz",
                    format!("{f} must lie inside the band ({f_min}, {f_max}) Hz"),
                )),
                None => Ok(()),
            },
            AutoOr::Auto => Ok(()),
        }
    }
}

/// `[f_min, f_max]`: exactly two numbers (a third is an error, not dropped).
fn two_numbers<'de, D: Deserializer<'de>>(deserializer: D) -> Result<[f64; 2], D::Error> {
    let values = Vec::<f64>::deserialize(deserializer)?;
    <[f64; 2]>::try_from(values.as_slice()).map_err(|_| {
        serde::de::Error::custom(format!(
            "expected two numbers [f_min, f_max], got {}",
            values.len()
        ))
    })
}

fn auto<T>() -> AutoOr<T> {
    AutoOr::Auto
}
fn default_iwls() -> usize {
    10
}
