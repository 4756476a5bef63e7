//! The log evidence of many inputs against one output (a child of `estimator`): a delay
//! search moves the input alone, so the output's side of each length scale's problem (its
//! DFT, its modulated spectra) and the columns that depend on neither signal (transient,
//! smooth, tones) are built once ([`crate::problem::OutputSide`]), and each input builds
//! only its own side. Each call is [`LtvEstimator::log_evidence`] on the same record to
//! the bit, its errors included.
//!
//! [`LtvEstimator::log_evidence`]: super::LtvEstimator::log_evidence

use crate::basis::HilbertSe;
use crate::error::{EstimatorError, Result};
use crate::problem::OutputSide;
use crate::settings::Settings;
use crate::spectra::Spectra;

use super::length_scale::CheckedBases;

/// The output's side of each length scale's problem, built once
/// ([`super::LtvEstimator::evidence_against`]).
struct Built {
    spectra: Spectra,
    /// Each checked basis with its output side.
    candidates: Vec<(HilbertSe, OutputSide)>,
    refused: Option<EstimatorError>,
    scored: bool,
    side_by_side: bool,
}

/// The log evidence of inputs against one output `y` (module docs), made by
/// [`super::LtvEstimator::evidence_against`]; [`EvidenceAgainst::log_evidence`] takes
/// each input.
pub struct EvidenceAgainst<'a> {
    settings: &'a Settings,
    y: &'a [f64],
    ts: f64,
    /// The output's sides; `None` when the record's output or band does not check (the
    /// call then gives [`LtvEstimator::log_evidence`]'s error), or when there are several
    /// length scales whose problems together are too large to be built side by side
    /// (`PARALLEL_CANDIDATE_ENTRIES`: holding all their output sides would then cost
    /// several problems' memory; each call then builds everything, as
    /// [`LtvEstimator::log_evidence`]).
    ///
    /// [`LtvEstimator::log_evidence`]: super::LtvEstimator::log_evidence
    built: Option<Built>,
}

impl<'a> EvidenceAgainst<'a> {
    pub(super) fn new(settings: &'a Settings, y: &'a [f64], ts: f64) -> Self {
        let built = settings
            .validate(y, y, ts)
            .and_then(|()| settings.checked_bases(y.len(), ts))
            .ok()
            .and_then(|(spectra, checked)| {
                let CheckedBases {
                    bases,
                    refused,
                    scored,
                    side_by_side,
                } = checked;
                // Several length scales too large to be built side by side.
                if bases.len() > 1 && !side_by_side {
                    return None;
                }
                let candidates = bases
                    .into_iter()
                    .map(|basis| {
                        let output = settings.output_side(&spectra, y, &basis);
                        (basis, output)
                    })
                    .collect();
                Some(Built {
                    spectra,
                    candidates,
                    refused,
                    scored,
                    side_by_side,
                })
            });
        Self {
            settings,
            y,
            ts,
            built,
        }
    }

    /// The log evidence `ln p(y | u)` of input `u`: [`LtvEstimator::log_evidence`]`(u, y,
    /// ts)` to the bit. Errors: those of [`LtvEstimator::log_evidence`].
    ///
    /// [`LtvEstimator::log_evidence`]: super::LtvEstimator::log_evidence
    pub fn log_evidence(&self, u: &[f64]) -> Result<f64> {
        let settings = self.settings;
        let Some(built) = &self.built else {
            return settings.log_evidence(u, self.y, self.ts);
        };
        settings.validate(u, self.y, self.ts)?;
        let spectra = &built.spectra;
        let best = settings.best_of(
            spectra,
            built.candidates.iter().collect(),
            (built.scored, built.side_by_side),
            &|(basis, output): &(HilbertSe, OutputSide)| {
                let problem = settings.problem_against(spectra, u, basis, output);
                (basis.clone(), problem)
            },
        )?;
        if let Some(e) = &built.refused {
            return Err(e.clone());
        }
        let (_, basis, problem) = best.expect("at least one length scale");
        settings.evidence_of(spectra, &basis, &problem)
    }
}
