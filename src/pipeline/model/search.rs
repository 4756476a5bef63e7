//! Choosing the structure from the data (`docs/method.md`, "Choosing the structure"): every
//! candidate of `[model]` and `input_intersample` is fitted to the same detrended record and
//! scored by a criterion that does not depend on the parameterisation.
//!
//! The criterion is the Bayesian information criterion of the **output error** on the band:
//! the measured output `Y_k` against the output `Yhat_k` the candidate simulates from the
//! input (through the loop when its controller is known), on the `F` band bins,
//!
//! ```text
//! C = 2F ln(RSS / 2F) + p ln(2F),     RSS = sum_k |Y_k - Yhat_k|^2,
//! ```
//!
//! with `p` the candidate's real unknowns. The simulated output is that of the frozen
//! transfer functions, the same whichever coefficient is fixed to 1, so `C` compares orders
//! and normalisations alike (the equation error `E_k` does not: it scales with the fixed
//! coefficient). Since every candidate sees the same `Y_k`, `2F ln(RSS / 2F)` is
//! `4F ln(1 - fit)` plus a constant, `fit` the run's fit metric. Each candidate's residual
//! tests (`ltvid_analysis::residual`) are reported beside it, not used to rank: under the
//! output-error weighting they read above their bound on exact data of the true structure
//! (4.9 for `na = 1, nb = 1`), so a gate on them chose a wrong, larger structure.

use std::time::Instant;

use rayon::prelude::*;

use ltvid_analysis::{Boundary, ResidualTests, fit_on_band, residual_tests};
use ltvid_estimator::LtvEstimate;

use crate::pipeline::PipelineError;
use crate::pipeline::config::structure::Structure;
use crate::pipeline::config::{DetrendMode, ExperimentConfig};
use crate::pipeline::model::candidates::{expand, stepwise, stepwise_starts};
use crate::pipeline::model::choose::criterion_of;
pub use crate::pipeline::model::choose::{Candidate, UNDECIDED_MARGIN};
use crate::pipeline::model::choose::{LEFT_OUT, choose};
use crate::pipeline::model::estimator::estimator;
use crate::pipeline::model::noise::NoisePath;
use crate::pipeline::model::simulate::LoopSimulator;
use crate::pipeline::warning::{Warning, WarningCode};

/// `structure_undecided` is not raised when the runner-up's prediction differs from the
/// chosen one's by less than this share of the chosen one's misfit.
pub const EQUIVALENT_SHARE: f64 = 0.1;

/// A candidate's scores, or its structure and why it failed.
pub type Scored = Result<Candidate, (Structure, String)>;

/// The candidates, scored or failed, and the choice.
#[derive(Debug, Clone, PartialEq)]
pub struct StructureSearch {
    /// Every candidate in the order written: its scores, or why it failed.
    pub candidates: Vec<Scored>,
    /// Index of the chosen candidate.
    pub chosen: usize,
    /// Index of the runner-up (the next in rank), if any scored.
    pub runner_up: Option<usize>,
}

impl StructureSearch {
    /// The chosen candidate's scores.
    pub fn chosen(&self) -> &Candidate {
        self.candidates[self.chosen]
            .as_ref()
            .expect("the chosen candidate scored")
    }

    /// The chosen candidate's simulation and fits, for the analysis.
    pub(crate) fn scored(&self) -> crate::pipeline::model::simulate::ScoredSimulation<'_> {
        let chosen = self.chosen();
        crate::pipeline::model::simulate::ScoredSimulation {
            spectrum: &chosen.simulated_spectrum,
            fit_estimation: chosen.fit_estimation,
            fit_validation: chosen.fit_validation,
        }
    }

    /// `||Yhat_runner - Yhat_chosen|| / ||Yhat_chosen||` over `1 - fit` of the chosen: the
    /// two candidates' predictions differ by this share of the chosen one's misfit (below
    /// [`EQUIVALENT_SHARE`] they are the same model for the data, as `a2` or `b0` fixed
    /// with both constant).
    pub fn runner_up_difference(&self) -> Option<f64> {
        let runner = self.candidates[self.runner_up?].as_ref().ok()?;
        let chosen = self.chosen();
        let (mut diff, mut power) = (0.0, 0.0);
        for (a, b) in chosen
            .simulated_spectrum
            .iter()
            .zip(&runner.simulated_spectrum)
        {
            diff += (a - b).norm_sqr();
            power += a.norm_sqr();
        }
        (power > 0.0).then(|| (diff / power).sqrt() / (1.0 - chosen.fit_estimation))
    }

    /// The runner-up's criterion minus the chosen one's (negative when parsimony chose a
    /// smaller candidate within [`UNDECIDED_MARGIN`], or a rule of the choice left the
    /// runner-up out: [`StructureSearch::runner_up_left_out`]).
    pub fn margin(&self) -> Option<f64> {
        let runner = self.candidates[self.runner_up?].as_ref().ok()?;
        Some(runner.criterion() - self.chosen().criterion())
    }

    /// Why a runner-up with the lower criterion was not chosen (`None` when its criterion
    /// is not lower): the rules of the choice (`docs/method.md`, "Choosing the structure")
    /// it broke and the chosen one kept, or parsimony within [`UNDECIDED_MARGIN`].
    pub fn runner_up_left_out(&self) -> Option<String> {
        let runner = self.candidates[self.runner_up?].as_ref().ok()?;
        let chosen = self.chosen();
        if self.margin()? >= 0.0 {
            return None;
        }
        let mut why: Vec<&str> = LEFT_OUT
            .iter()
            .filter(|(rule, _)| rule(runner) && !rule(chosen))
            .map(|(_, name)| *name)
            .collect();
        if why.is_empty() {
            why.push("parsimony: it has more unknowns, within the margin");
        }
        Some(why.join(", "))
    }
}

/// A candidate's estimate and residual tests, kept so that the chosen one serves the rest
/// of the run as it was scored (it is not fitted again).
pub(crate) struct CandidateFit {
    /// The estimate.
    pub(crate) estimate: LtvEstimate,
    /// Its residual tests on the estimation record.
    pub(crate) residual_tests: ResidualTests,
}

/// A candidate scored (with its fit) or failed.
type Fitted = (Scored, Option<CandidateFit>);

/// Score `structure` on the detrended record.
pub(crate) fn score(
    config: &ExperimentConfig,
    structure: &Structure,
    (u, y, ts): (&[f64], &[f64], f64),
    noise_path: &NoisePath,
    validation: Option<&crate::pipeline::Record>,
) -> Result<(Candidate, CandidateFit), String> {
    let started = Instant::now();
    let candidate_config = config.with_structure(structure);
    let estimate = estimator(&candidate_config, noise_path.feedback.clone())
        .map_err(|e| e.to_string())?
        .fit(u, y, ts)
        .map_err(|e| e.to_string())?;
    let simulator = LoopSimulator::new(&estimate, noise_path.loop_controller.as_ref())
        .map_err(|e| e.to_string())?;
    let simulation = simulator
        .simulate(u, y, Boundary::FromEstimate)
        .map_err(|e| e.to_string())?;
    let fit_estimation = fit_on_band(&estimate, y, &simulation).map_err(|e| e.to_string())?;
    let fit_validation = match validation {
        Some((uv, yv)) => {
            let sim = simulator
                .simulate(uv, yv, Boundary::FitOn(yv))
                .map_err(|e| e.to_string())?;
            Some(fit_on_band(&estimate, yv, &sim).map_err(|e| e.to_string())?)
        }
        None => None,
    };
    let tests = residual_tests(&estimate, u).map_err(|e| e.to_string())?;
    let unknowns = estimate.diagnostics.unknowns;
    let residual_passes = !tests.correlates_with_input() && !tests.has_outlier();
    // Read only where the choice needs it (`choose`: a cancelling pair with a failing test).
    let cancels = (!residual_passes).then(|| structure.nb > 0 && cancelling(&estimate));
    let Some((misfit_term, penalty_term)) = criterion_of(&estimate, fit_estimation) else {
        return Err(format!("the fit {fit_estimation} gives no criterion"));
    };
    let candidate = Candidate {
        structure: structure.clone(),
        unknowns,
        fit_estimation,
        fit_validation,
        input_correlation: (tests.input_correlation, tests.input_correlation_bound),
        residual_passes,
        settled: crate::pipeline::model::choose::passes_settled(&estimate),
        misfit_term,
        penalty_term,
        time_ms: started.elapsed().as_secs_f64() * 1e3,
        simulated_spectrum: simulation.spectrum,
        cancels,
    };
    Ok((
        candidate,
        CandidateFit {
            estimate,
            residual_tests: tests,
        },
    ))
}

/// Times the search reads a candidate's frozen poles and zeros at: a tenth of them with a
/// cancelling pair is what the rule asks, which this many resolve.
const CANCELLATION_GRID: usize = 200;

/// True when the estimate's frozen poles and zeros cancel at [`CANCELLATION_GRID`] times
/// over the record ([`crate::pipeline::model::choose::cancels`]); false when they cannot
/// be computed.
fn cancelling(estimate: &LtvEstimate) -> bool {
    let grid =
        crate::pipeline::config::analysis::evenly_spread(CANCELLATION_GRID, estimate.samples());
    let ts = estimate.sample_time_s();
    let times: Vec<f64> = grid.iter().map(|i| *i as f64 * ts).collect();
    let poles = ltvid_analysis::frozen_poles(estimate, &times);
    let zeros = ltvid_analysis::frozen_zeros(estimate, &times);
    poles
        .ok()
        .zip(zeros.ok())
        .is_some_and(|(p, z)| crate::pipeline::model::choose::cancels(&p, &z))
}

/// Refuse a search whose largest candidate, fitted on as many threads at once as rayon
/// runs, would take more memory than the limit.
fn check_search_memory(
    config: &ExperimentConfig,
    structures: &[Structure],
    (samples, ts): (usize, f64),
) -> Result<(), PipelineError> {
    let mut largest: Option<ltvid_estimator::ProblemSize> = None;
    for structure in structures {
        let size = estimator(
            &config.with_structure(structure),
            ltvid_estimator::Feedback::Open,
        )?
        .problem_size(samples, ts)
        .map_err(|e| PipelineError::Config(format!("[estimator] band_hz: {e}")))?;
        if largest.is_none_or(|l| size.unknowns > l.unknowns) {
            largest = Some(size);
        }
    }
    match largest {
        Some(size) => crate::pipeline::model::limits::check_parallel_peak_memory(
            samples,
            size,
            rayon::current_num_threads().min(structures.len()),
        ),
        None => Ok(()),
    }
}

/// The structure search of `config` on the detrended record, with the chosen candidate's
/// fit; `None` when `[model]` and `input_intersample` give one structure. Errors: a search
/// in large-signal mode (no fit to score), a list that expands to no or too many
/// candidates, and no candidate that scores (the first failure named).
pub(crate) fn structure_search(
    config: &ExperimentConfig,
    (u, y, ts): (&[f64], &[f64], f64),
    noise_path: &NoisePath,
    validation: Option<&crate::pipeline::Record>,
) -> Result<Option<(StructureSearch, CandidateFit)>, PipelineError> {
    let intersample = config.estimator.input_intersample;
    let (structures, starts) = match expand(&config.model.candidates, intersample) {
        Ok(structures) => (structures, None),
        Err(too_many) => match stepwise_starts(&config.model.candidates, intersample) {
            Some(starts) => {
                let largest: Vec<Structure> = starts
                    .iter()
                    .map(|(s, free)| Structure {
                        varying: free.clone(),
                        ..s.clone()
                    })
                    .collect();
                (largest, Some(starts))
            }
            None => return Err(PipelineError::Config(too_many)),
        },
    };
    if structures.len() == 1 && starts.is_none() {
        return Ok(None);
    }
    if config.detrend.mode != DetrendMode::SmallSignal {
        return Err(PipelineError::Config(
            "[model] lists candidate structures, but the search scores the fit of the small signal: set [detrend] mode = \"small_signal\" or give one structure".into(),
        ));
    }
    check_search_memory(config, &structures, (u.len(), ts))?;
    let score_all = |list: &[Structure]| -> Vec<Fitted> {
        // In parallel (rayon's pool: one per core); each fit is mostly serial.
        list.par_iter()
            .map(
                |s| match score(config, s, (u, y, ts), noise_path, validation) {
                    Ok((candidate, fit)) => (Ok(candidate), Some(fit)),
                    Err(e) => (Err((s.clone(), e)), None),
                },
            )
            .collect()
    };
    let (candidates, mut fits): (Vec<Scored>, Vec<Option<CandidateFit>>) = match starts {
        None => score_all(&structures),
        Some(starts) => stepwise(
            &starts,
            &score_all,
            &|(scored, _): &Fitted| scored.as_ref().ok().map(Candidate::criterion),
            UNDECIDED_MARGIN,
        ),
    }
    .into_iter()
    .unzip();
    let scored: Vec<(usize, &Candidate)> = candidates
        .iter()
        .enumerate()
        .filter_map(|(i, c)| c.as_ref().ok().map(|c| (i, c)))
        .collect();
    let Some((chosen, runner_up)) = choose(&scored) else {
        let (structure, why) = candidates[0].as_ref().unwrap_err();
        return Err(PipelineError::Config(format!(
            "no candidate structure could be fitted; the first, {}, failed: {why}",
            structure.label()
        )));
    };
    let fit = fits[chosen].take().expect("a scored candidate has its fit");
    Ok(Some((
        StructureSearch {
            chosen,
            runner_up,
            candidates,
        },
        fit,
    )))
}

/// `structure_undecided`: a runner-up with no more unknowns than the chosen candidate within
/// [`UNDECIDED_MARGIN`] of it (a larger one there lost to parsimony, by design).
pub(crate) fn on_search(search: &StructureSearch) -> Option<Warning> {
    let margin = search.margin()?;
    let runner = search.candidates[search.runner_up?].as_ref().ok()?;
    let equivalent = search
        .runner_up_difference()
        .is_some_and(|share| share < EQUIVALENT_SHARE);
    let undecided = margin.abs() < UNDECIDED_MARGIN
        && runner.unknowns <= search.chosen().unknowns
        && !equivalent;
    undecided.then(|| Warning {
        code: WarningCode::StructureUndecided,
        message: format!(
            "the data cannot decide the structure: {} (chosen) and {} differ by {:.1} in the criterion, below {UNDECIDED_MARGIN}, with {} and {} unknowns; a longer record, more periods or a wider band would decide",
            search.chosen().structure.label(),
            runner.structure.label(),
            margin.abs(),
            search.chosen().unknowns,
            runner.unknowns
        ),
    })
}

/// The search as summary.json's `structure_search`: every candidate with its criterion and
/// parts, fits and residual test, the chosen one and the runner-up with the margin.
pub(crate) fn to_json(search: &StructureSearch) -> serde_json::Value {
    let rows: Vec<serde_json::Value> = search
        .candidates
        .iter()
        .map(|row| match row {
            Ok(c) => serde_json::json!({
                "structure": c.structure.label(),
                "na": c.structure.na,
                "nb": c.structure.nb,
                "fixed": c.structure.fixed_name(),
                "varying": c.structure.varying,
                "intersample": crate::pipeline::config::structure::intersample_name(c.structure.intersample),
                "unknowns": c.unknowns,
                "criterion": c.criterion(),
                "misfit_term": c.misfit_term,
                "penalty_term": c.penalty_term,
                "fit_estimation": c.fit_estimation,
                "fit_validation": c.fit_validation,
                "input_correlation_max": c.input_correlation.0,
                "input_correlation_bound": c.input_correlation.1,
                "residual_tests_pass": c.residual_passes,
                "settled": c.settled,
                "pole_zero_cancellation": c.cancels,
                "time_ms": c.time_ms,
            }),
            Err((structure, why)) => serde_json::json!({
                "structure": structure.label(),
                "error": why,
            }),
        })
        .collect();
    serde_json::json!({
        "criterion": "2F ln(RSS_output_error / 2F) + p ln(2F); among the candidates whose simulated output fits (fit > 0) and that do not both cancel a pole with a zero and fail the residual test, then the settled ones (each rule only while any candidate is left), the fewest unknowns within undecided_below of the lowest",
        "candidates": rows,
        "chosen": search.chosen,
        "runner_up": search.runner_up,
        "margin": search.margin(),
        "runner_up_prediction_difference_over_misfit": search.runner_up_difference(),
        "undecided_below": UNDECIDED_MARGIN,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::model::choose::choose;
    use crate::pipeline::model::choose::tests::candidate;

    /// The summary says why a runner-up with the lower criterion lost: the rule it broke,
    /// or parsimony; nothing when the chosen one's criterion is the lower.
    #[test]
    fn a_runner_up_with_the_lower_criterion_is_explained() {
        let search = |candidates: Vec<Candidate>| {
            let scored: Vec<(usize, &Candidate)> = candidates.iter().enumerate().collect();
            let (chosen, runner_up) = choose(&scored).unwrap();
            StructureSearch {
                candidates: candidates.into_iter().map(Ok).collect(),
                chosen,
                runner_up,
            }
        };
        let unsettled = search(vec![candidate(1, 0.90, true), candidate(2, 0.99, false)]);
        assert_eq!(unsettled.chosen, 0);
        let why = unsettled.runner_up_left_out().unwrap();
        assert_eq!(why, "its reweighting did not settle");
        let diverging = search(vec![candidate(1, 0.5, true), candidate(2, -2.0, true)]);
        assert_eq!(
            diverging.runner_up_left_out(),
            None,
            "the chosen one's is lower"
        );
        let mut close = vec![candidate(1, 0.9, true), candidate(2, 0.9, true)];
        close[1].misfit_term =
            close[0].misfit_term + close[0].penalty_term - close[1].penalty_term - 1.0;
        let parsimony = search(close);
        assert_eq!(parsimony.chosen, 0);
        assert!(
            parsimony
                .runner_up_left_out()
                .unwrap()
                .starts_with("parsimony")
        );
    }
}
