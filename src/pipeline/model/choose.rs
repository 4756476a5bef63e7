//! The choice among a structure search's scored candidates (`docs/method.md`, "Choosing
//! the structure").

use ltvid_estimator::LtvEstimate;

use crate::pipeline::config::structure::Structure;

/// `structure_undecided` when the runner-up's criterion is within this of the chosen one's
/// (a difference of 10 in BIC is "very strong" evidence on Kass and Raftery's scale).
pub const UNDECIDED_MARGIN: f64 = 10.0;

/// `pole_zero_cancellation`: a zero within this many posterior std of a pole (or within
/// [`CANCELLATION_RELATIVE`] of its magnitude).
pub const CANCELLATION_STD: f64 = 2.0;
/// See [`CANCELLATION_STD`].
pub const CANCELLATION_RELATIVE: f64 = 1e-2;
/// `pole_zero_cancellation` needs a cancelling pair at this fraction of the grid's times at
/// least: a pair that meets inside its bands at a few times only (a battery's interlaced
/// diffusion poles and zeros near the record's ends, where the bands widen) is not an
/// order too high.
pub const CANCELLATION_FRACTION: f64 = 0.1;

/// True when `poles` and `zeros` cancel at [`CANCELLATION_FRACTION`] of the times or more
/// (what `pole_zero_cancellation` warns of).
pub(crate) fn cancels(
    poles: &ltvid_analysis::PoleTracks,
    zeros: &[Vec<num_complex::Complex64>],
) -> bool {
    poles
        .cancelling(zeros, (CANCELLATION_STD, CANCELLATION_RELATIVE))
        .1
        >= CANCELLATION_FRACTION
}

/// One candidate's scores.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// The structure.
    pub structure: Structure,
    /// Real unknowns `p`.
    pub unknowns: usize,
    /// The fit on the estimation record.
    pub fit_estimation: f64,
    /// The fit on the validation record (simulated experiments).
    pub fit_validation: Option<f64>,
    /// `max |rho|` of the residual's cross-correlation with past inputs, and its bound.
    pub input_correlation: (f64, f64),
    /// True when both residual tests pass.
    pub residual_passes: bool,
    /// True when the estimator's reweighting passes converged (IWLS, and GTLS when it
    /// ran): the criterion is that of the estimator's fixed point, not of wherever the
    /// passes stopped. Unsettled candidates are ranked only when none settled.
    pub settled: bool,
    /// `2F ln(RSS / 2F)` (up to the constant shared by the candidates).
    pub misfit_term: f64,
    /// `p ln(2F)`.
    pub penalty_term: f64,
    /// True when a frozen pole and zero cancel at a tenth of the times or more
    /// (`cancels`); read only when the residual test fails (`None` otherwise). With the
    /// residual test failing, a cancelling candidate is left out while any other is
    /// (`choose`).
    pub cancels: Option<bool>,
    /// Fit and simulation time, ms.
    pub time_ms: f64,
    /// The simulated output `Yhat_k` on the band bins (to compare candidates' predictions).
    pub simulated_spectrum: Vec<num_complex::Complex64>,
}

impl Candidate {
    /// `C = misfit + penalty`.
    pub fn criterion(&self) -> f64 {
        self.misfit_term + self.penalty_term
    }
}

/// The criterion `2F ln(RSS / 2F) + p ln(2F)` of `estimate` (`super::search`'s docs), as
/// `(misfit, penalty)` with the misfit `4F ln(1 - fit)`, for its
/// simulated output's `fit` on the band (`None` when `1 - fit` is not positive and finite).
pub(crate) fn criterion_of(estimate: &LtvEstimate, fit: f64) -> Option<(f64, f64)> {
    let equations = 2.0 * estimate.diagnostics.bins.len() as f64;
    let relative_error = 1.0 - fit;
    (relative_error > 0.0 && relative_error.is_finite()).then(|| {
        (
            2.0 * equations * relative_error.ln(),
            estimate.diagnostics.unknowns as f64 * equations.ln(),
        )
    })
}

/// The choice among the scored candidates `(index, scores)`: `(chosen, runner-up)`, both
/// among those whose simulated output fits the record better than none (`fit > 0`; all
/// when none does), and there among the settled ones when any settled
/// ([`Candidate::settled`]; the runner-up is then an unsettled one only when no other
/// settled).
///
/// An unsettled candidate's estimate is the last of passes that were still moving, and
/// rounding-level changes move it (on the PyBaMM cell at 40 dB an order-4 candidate's
/// worst-SOC error went from 3.7 % to 9.7 % with a change that left the log evidences
/// equal to 1e-13), so ranking it would make the choice a matter of rounding. Passes that
/// do not settle are themselves a sign of an ill-determined structure (a near pole-zero
/// cancellation, a coefficient group the evidence keeps switching on and off).
///
/// Every candidate within [`UNDECIDED_MARGIN`] of the lowest criterion explains the data
/// as well; the one with the fewest unknowns is chosen (then the lowest criterion):
/// parsimony, because a coefficient the data cannot tell from zero still lowers the output
/// error of a deterministic misfit a little (the pendulum's `a3`, 8.5e-6 +- 3.1e-5, lowers
/// the criterion by 3.7). The runner-up is the best other candidate by the criterion.
pub(crate) fn choose(scored: &[(usize, &Candidate)]) -> Option<(usize, Option<usize>)> {
    let [(diverges, _), (cancels_and_fails, _), (unsettled, _)] = LEFT_OUT;
    let bounded = unless_none_left(scored, |c| !diverges(c));
    let all = unless_none_left(&bounded, |c| !cancels_and_fails(c));
    let scored = unless_none_left(&all, |c| !unsettled(c));
    let (all, scored) = (&all[..], &scored[..]);
    let best = scored
        .iter()
        .map(|(_, c)| c.criterion())
        .fold(f64::INFINITY, f64::min);
    let chosen = scored
        .iter()
        .filter(|(_, c)| c.criterion() <= best + UNDECIDED_MARGIN)
        .min_by(|a, b| {
            (a.1.unknowns, a.1.criterion())
                .partial_cmp(&(b.1.unknowns, b.1.criterion()))
                .unwrap_or(std::cmp::Ordering::Equal)
        })?
        .0;
    let next_best = |pool: &[(usize, &Candidate)]| {
        pool.iter()
            .filter(|(i, _)| *i != chosen)
            .min_by(|a, b| {
                a.1.criterion()
                    .partial_cmp(&b.1.criterion())
                    .unwrap_or(std::cmp::Ordering::Equal)
            })
            .map(|(i, _)| *i)
    };
    // The next in rank: the best other settled candidate, else the best other of all.
    let runner_up = next_best(scored).or_else(|| next_best(all));
    Some((chosen, runner_up))
}

/// A rule of [`choose`]: true for a candidate it leaves out.
pub(crate) type Rule = fn(&Candidate) -> bool;

/// The rules of [`choose`], in the order it applies them: what leaves a candidate out
/// while any other is left, and how the search's summary names it
/// (`StructureSearch::runner_up_left_out`).
pub(crate) const LEFT_OUT: [(Rule, &str); 3] = [
    (diverges, "its simulated output diverges (fit <= 0)"),
    (
        cancels_and_fails,
        "its poles and zeros cancel while its residual test fails",
    ),
    (unsettled, "its reweighting did not settle"),
];

/// A simulated output worse than none (fit <= 0, or none): no model of the record,
/// whatever its residual test says.
fn diverges(c: &Candidate) -> bool {
    c.fit_estimation.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
}

/// Poles and zeros that cancel while the residual still correlates with the input: the
/// extra order does not buy the dynamics the record lacks, it follows the misfit (on the
/// measured cell a slow pair that ruins the prediction of HWFET). A candidate that cancels
/// and passes the test is kept: a distributed system's poles and zeros interlace (the
/// PyBaMM cell's best model, order 4, has pairs as close as the warning's criterion).
fn cancels_and_fails(c: &Candidate) -> bool {
    !c.residual_passes && c.cancels == Some(true)
}

/// Reweighting passes that did not settle (the docs of [`choose`]).
fn unsettled(c: &Candidate) -> bool {
    !c.settled
}

/// The candidates of `pool` that `keep`, or all of `pool` when none does: each rule of
/// [`choose`] leaves a candidate out while any other is left.
fn unless_none_left<'a>(
    pool: &[(usize, &'a Candidate)],
    keep: impl Fn(&Candidate) -> bool,
) -> Vec<(usize, &'a Candidate)> {
    let kept: Vec<(usize, &Candidate)> = pool.iter().filter(|(_, c)| keep(c)).copied().collect();
    if kept.is_empty() { pool.to_vec() } else { kept }
}

/// True when the estimate's IWLS passes converged (or none were asked for) and, when the
/// errors-in-variables passes ran, they converged too. A looser line (a last change of
/// `1e-4`, ten times the tolerance) was measured and not kept: it let the PyBaMM cell's
/// order 4 at 40 dB, seed 2, back into the ranking (max error 9.7 % against the goal's 8 %).
pub(crate) fn passes_settled(estimate: &ltvid_estimator::LtvEstimate) -> bool {
    let d = &estimate.diagnostics;
    let gtls = !d.method.errors_in_variables() || d.gtls_passes == 0 || d.gtls_converged;
    d.converged && gtls
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use ltvid_estimator::Intersample;

    pub(crate) fn candidate(na: usize, fit: f64, settled: bool) -> Candidate {
        Candidate {
            structure: Structure {
                na,
                nb: na,
                fixed: None,
                varying: Vec::new(),
                intersample: Intersample::BandLimited,
            },
            unknowns: 4 * na,
            fit_estimation: fit,
            fit_validation: None,
            input_correlation: (0.0, 3.15),
            residual_passes: true,
            settled,
            misfit_term: 4000.0 * (1.0 - fit).abs().ln(),
            penalty_term: 4.0 * na as f64 * 8.0,
            time_ms: 0.0,
            simulated_spectrum: Vec::new(),
            cancels: None,
        }
    }

    /// A diverging candidate (fit below zero) is never chosen while a bounded one exists,
    /// even when it alone settled; among the bounded, the settled rule holds.
    #[test]
    fn a_candidate_whose_simulation_diverges_is_left_out() {
        let candidates = [
            candidate(1, -14.6, true),
            candidate(2, 0.93, false),
            candidate(3, 0.95, false),
        ];
        let scored: Vec<(usize, &Candidate)> = candidates.iter().enumerate().collect();
        let (chosen, runner_up) = choose(&scored).unwrap();
        assert_eq!((chosen, runner_up), (2, Some(1)));
        let settled = [candidate(1, 0.90, true), candidate(2, 0.95, false)];
        let scored: Vec<(usize, &Candidate)> = settled.iter().enumerate().collect();
        assert_eq!(choose(&scored).unwrap().0, 0);
        let diverging = [candidate(1, -3.0, true), candidate(2, -1.0, true)];
        let scored: Vec<(usize, &Candidate)> = diverging.iter().enumerate().collect();
        assert_eq!(choose(&scored).unwrap().0, 1);
    }

    /// A candidate whose poles and zeros cancel and whose residual test fails is never
    /// chosen while another is, even with a far better criterion and alone settled; when
    /// all cancel, the rules below choose among them.
    #[test]
    fn a_candidate_that_cancels_and_fails_its_residual_test_is_left_out() {
        let mut candidates = [
            candidate(1, 0.90, false),
            candidate(2, 0.99, true),
            candidate(3, 0.995, true),
        ];
        for c in &mut candidates {
            c.residual_passes = false;
        }
        candidates[1].cancels = Some(true);
        candidates[2].cancels = Some(true);
        let scored: Vec<(usize, &Candidate)> = candidates.iter().enumerate().collect();
        assert_eq!(choose(&scored).unwrap(), (0, None));
        // Cancelling with a residual test that passes: kept (a distributed system).
        candidates[2].residual_passes = true;
        let scored: Vec<(usize, &Candidate)> = candidates.iter().enumerate().collect();
        assert_eq!(choose(&scored).unwrap().0, 2);
        candidates[2].residual_passes = false;
        candidates[0].cancels = Some(true);
        let scored: Vec<(usize, &Candidate)> = candidates.iter().enumerate().collect();
        assert_eq!(choose(&scored).unwrap().0, 2);
    }
}
