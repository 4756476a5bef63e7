//! `intersample_contradicted`: the record read with the other input intersample
//! (`docs/method.md`, "What each check can and cannot see"). A declared intersample that
//! the data contradicts biases the coefficients without failing any other check: a held
//! input read as band-limited in a noisy closed loop gave `a1` 41 posterior std off with
//! the residual tests passing (the trust issue's first class, `tests/validation_matrix/`).
//! The run's model is scored by the structure search's criterion against the same model
//! with the other intersample; when the other's is lower by more than the search's
//! margin, the record says the declaration is wrong.

use ltvid_estimator::{Intersample, LtvEstimate};

use crate::pipeline::config::structure::Structure;
use crate::pipeline::config::{DetrendMode, ExperimentConfig, IntersampleSetting};
use crate::pipeline::model::candidates::expand;
use crate::pipeline::model::choose::{Candidate, UNDECIDED_MARGIN, criterion_of};
use crate::pipeline::warning::{Warning, WarningCode};

/// What the check read: the declared intersample's criterion, the other's, and the other.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntersampleReading {
    /// The criterion of the run's model.
    pub declared: f64,
    /// The criterion of the same model with the other intersample.
    pub other: f64,
    /// The other intersample.
    pub other_intersample: Intersample,
    /// The other's model passes the residual tests and its reweighting settled (the
    /// warning needs both, as the structure search ranks settled candidates first).
    pub other_passes: bool,
}

/// The reading of a run whose intersample was declared (not `"auto"`, which chose it from
/// the data), in small-signal mode (the criterion needs the simulated fit), with `score`
/// the structure search's scoring of a structure on the run's record; `None` otherwise or
/// when either fit gives no criterion.
pub(crate) fn read_intersample(
    config: &ExperimentConfig,
    (estimate, fit): (&LtvEstimate, Option<f64>),
    score: &dyn Fn(&Structure) -> Option<Candidate>,
) -> Option<IntersampleReading> {
    let IntersampleSetting::Given(declared) = config.estimator.input_intersample else {
        return None;
    };
    if config.detrend.mode != DetrendMode::SmallSignal {
        return None;
    }
    let declared_criterion = criterion_of(estimate, fit?).map(|(m, p)| m + p)?;
    let other_intersample = match declared {
        Intersample::Zoh => Intersample::BandLimited,
        _ => Intersample::Zoh,
    };
    let structure: Structure = expand(&config.model.candidates, config.estimator.input_intersample)
        .ok()?
        .into_iter()
        .next()?;
    let other = Structure {
        intersample: other_intersample,
        ..structure
    };
    let candidate = score(&other)?;
    Some(IntersampleReading {
        declared: declared_criterion,
        other: candidate.criterion(),
        other_intersample,
        other_passes: candidate.residual_passes && candidate.settled,
    })
}

/// `intersample_contradicted` when the other intersample's criterion is lower than the
/// declared one's by more than [`UNDECIDED_MARGIN`] and its model passes the residual
/// tests with its reweighting settled. The criterion alone is not enough: it compares simulated outputs, and a record
/// of an unstable plant taken under feedback but read without its reference is simulated
/// in open loop, where a wrong, over-damped model simulates better (the shipped
/// `configs/example_csv.toml`: held, its criterion 3506 lower, `a1` 8.9 against the truth's
/// 1.0 and the band-limited's 1.002, its residual correlating with the input and its IWLS
/// unsettled; `"auto"` chooses band-limited there for the same reason).
pub(crate) fn on_intersample(reading: Option<&IntersampleReading>) -> Option<Warning> {
    let reading = reading?;
    let lower_by = reading.declared - reading.other;
    (lower_by > UNDECIDED_MARGIN && reading.other_passes).then(|| {
        let other = crate::pipeline::config::structure::intersample_name(reading.other_intersample);
        Warning::new(
            WarningCode::IntersampleContradicted,
            format!(
                "the record reads better with input_intersample = \"{other}\": the same model with it has a criterion {lower_by:.1} lower than the declared one's (beyond the margin {UNDECIDED_MARGIN}). Either the intersample is declared wrong (declare \"{other}\", or \"auto\" to let the data choose) or the model misses what the other intersample's half-sample phase absorbs (a delay, a filter, a coefficient declared constant that varies); the coefficients are not to be trusted"
            ),
        )
    })
}
