//! The scheduling variables of an LPV model (`docs/method.md`, "A second scheduling
//! variable"): a run's signals, the second variable's range and each map's terms in it as
//! `lpv.json` keeps them.

use serde::{Deserialize, Serialize};

use ltvid_analysis::SecondBasis;

use crate::pipeline::config::ExperimentConfig;

/// The scheduling signal of a run: the first and, when given, the second.
pub type Scheduling<'a> = (&'a [f64], Option<&'a [f64]>);

/// `[min, max]` of `values`.
pub(crate) fn range_of(values: &[f64]) -> [f64; 2] {
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    [lo, hi]
}

/// The model's second scheduling variable: `config`'s second column over the range of
/// its fitted points `q`.
pub(crate) fn second_scheduling(
    config: &ExperimentConfig,
    q: Option<&[f64]>,
) -> Option<SecondScheduling> {
    let (name, q) = (config.second_scheduling_column()?, q?);
    Some(SecondScheduling {
        scheduling: format!("column {name}"),
        range: range_of(q),
    })
}

/// A varying coefficient's terms in the second scheduling variable `q`
/// (`ltvid_analysis::SecondBasis`): powers `1..=degree` of `z = (q - centre) / half_range`
/// added to the basis in `p`, or (`tensor`) powers `0..=degree` times each function of `p`,
/// the weights ordered function of `p` first.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SecondTerms {
    /// Centre of the normalisation of `q`.
    pub centre: f64,
    /// Half range of that normalisation.
    pub half_range: f64,
    /// The highest power of `z`.
    pub degree: usize,
    /// Products with every function of `p` (`true`) or added powers.
    pub tensor: bool,
}

impl SecondTerms {
    pub(crate) fn basis(&self) -> Result<SecondBasis, String> {
        if !(self.centre.is_finite() && self.half_range.is_finite() && self.half_range > 0.0)
            || self.degree == 0
        {
            return Err(
                "second: a finite `centre`, a positive `half_range` and a `degree` of at least 1"
                    .into(),
            );
        }
        Ok(SecondBasis {
            centre: self.centre,
            half_range: self.half_range,
            degree: self.degree,
            tensor: self.tensor,
        })
    }
}

/// The second scheduling variable of a model (`[data] scheduling = [first, second]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SecondScheduling {
    /// `"column <name>"` of a CSV.
    pub scheduling: String,
    /// The range of `q` the identification record covered.
    pub range: [f64; 2],
}

/// `value` lies in `range` with the margin of `LpvModel::covers`.
pub(crate) fn within([lo, hi]: [f64; 2], value: f64) -> bool {
    let margin = 1e-9 * (hi - lo).abs().max(1.0);
    value >= lo - margin && value <= hi + margin
}
