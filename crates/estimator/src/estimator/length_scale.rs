//! The length-scale search of a fit ([`super`]): each candidate's basis checked for size,
//! its columns built, and the best by the evidence of its least-squares problem.

use rayon::prelude::*;

use crate::basis::HilbertSe;
use crate::error::{EstimatorError, Result};
use crate::problem::Problem;
use crate::settings::Settings;
use crate::solve::Normal;
use crate::spectra::Spectra;

/// The most column entries (bins x unknowns, summed over the length scales) for which
/// the length scales' problems are built side by side: 2^22 complex entries, 64 MiB; a
/// larger record builds them one after another, so that its peak memory stays one
/// problem's.
const PARALLEL_CANDIDATE_ENTRIES: usize = 1 << 22;

/// The length scales' bases of a record ([`Settings::checked_bases`]).
pub(super) struct CheckedBases {
    /// The bases before the first refused.
    pub bases: Vec<HilbertSe>,
    /// The first refused basis's error.
    pub refused: Option<EstimatorError>,
    /// Several length scales, so each basis is scored by its evidence.
    pub scored: bool,
    /// The bases are small enough to be built side by side.
    pub side_by_side: bool,
}

impl Settings {
    /// The record checked, its spectra, and the basis and columns of the best length
    /// scale: what [`Settings::fit`] and [`Settings::log_evidence`] share.
    pub(super) fn prepared(
        &self,
        u: &[f64],
        y: &[f64],
        ts: f64,
    ) -> Result<(Spectra, HilbertSe, Problem)> {
        self.validate(u, y, ts)?;
        let (spectra, checked) = self.checked_bases(y.len(), ts)?;
        let best = self.best_length_scale(
            (&spectra, u, y),
            checked.bases,
            checked.scored,
            checked.side_by_side,
        )?;
        if let Some(e) = checked.refused {
            return Err(e);
        }
        let (_, basis, problem) = best.expect("at least one length scale");
        Ok((spectra, basis, problem))
    }

    /// The spectra of a record of `n` samples and its length scales' bases, each checked
    /// for size in order: the bases before the first that fails, and its error.
    pub(super) fn checked_bases(&self, n: usize, ts: f64) -> Result<(Spectra, CheckedBases)> {
        let record_s = n as f64 * ts;
        let spectra = Spectra::new(n, ts, self.band_hz, self.intersample)?;
        let bins = spectra.bins.len();
        let candidates = self.length_scale_candidates(record_s);
        // Each length scale's size check in order; the candidates before the first that
        // fails are built (side by side when small), then taken in order, so the error
        // and the choice are those of one candidate after another.
        let mut bases = Vec::new();
        let mut refused = None;
        for l in candidates.iter().copied() {
            let basis = self.basis_for(record_s, l);
            match self.check_basis_size(&basis, l, bins) {
                Ok(()) => bases.push(basis),
                Err(e) => {
                    refused = Some(e);
                    break;
                }
            }
        }
        let columns: usize = bases.iter().map(|b| self.unknown_count(b)).sum();
        let side_by_side = bases.len() > 1 && columns * bins <= PARALLEL_CANDIDATE_ENTRIES;
        Ok((
            spectra,
            CheckedBases {
                bases,
                refused,
                scored: candidates.len() > 1,
                side_by_side,
            },
        ))
    }

    /// The best of the checked bases by the evidence of its least-squares problem (each
    /// `scored` when there are several length scales), taken in their order (the first of
    /// equal evidences, and the first error); built `side_by_side` in parallel, else one
    /// after another, keeping only the best so far. Both give the same numbers.
    pub(super) fn best_length_scale(
        &self,
        (spectra, u, y): (&Spectra, &[f64], &[f64]),
        checked: Vec<HilbertSe>,
        scored: bool,
        side_by_side: bool,
    ) -> Result<Option<(f64, HilbertSe, Problem)>> {
        self.best_of(
            spectra,
            checked,
            (scored, side_by_side),
            &|basis: HilbertSe| {
                let problem = self.problem(spectra, u, y, &basis);
                (basis, problem)
            },
        )
    }

    /// [`Settings::best_length_scale`] of the candidates, each built into its basis and
    /// problem by `build`.
    pub(super) fn best_of<C: Send>(
        &self,
        spectra: &Spectra,
        candidates: Vec<C>,
        (scored, side_by_side): (bool, bool),
        build: &(dyn Fn(C) -> (HilbertSe, Problem) + Sync),
    ) -> Result<Option<(f64, HilbertSe, Problem)>> {
        let ones = vec![1.0; spectra.bins.len()];
        let scored_build = |candidate: C| -> Result<(f64, HilbertSe, Problem)> {
            let (basis, problem) = build(candidate);
            let evidence = if scored {
                let normal = Normal::new(&problem.columns, &problem.rhs, &ones)?;
                self.tune(&problem, &normal, None, None)?.log_evidence
            } else {
                0.0
            };
            Ok((evidence, basis, problem))
        };
        let mut best: Option<(f64, HilbertSe, Problem)> = None;
        let mut keep = |candidate: Result<(f64, HilbertSe, Problem)>| -> Result<()> {
            let candidate = candidate?;
            if best.as_ref().is_none_or(|b| candidate.0 > b.0) {
                best = Some(candidate);
            }
            Ok(())
        };
        if side_by_side {
            let built: Vec<_> = candidates.into_par_iter().map(scored_build).collect();
            built.into_iter().try_for_each(&mut keep)?;
        } else {
            candidates
                .into_iter()
                .try_for_each(|candidate| keep(scored_build(candidate)))?;
        }
        Ok(best)
    }

    /// A basis of length scale `l` that leaves fewer equations (`2 bins`) than unknowns
    /// is refused before its columns are built: a tiny length scale means a huge basis
    /// (5e4 FFTs and > 1 GB for 0.01 s on the pendulum).
    fn check_basis_size(&self, basis: &HilbertSe, l: f64, bins: usize) -> Result<()> {
        let p = self.unknown_count(basis);
        if 2 * bins >= p {
            return Ok(());
        }
        if self.structure.has_varying() || self.smooth_term {
            return Err(EstimatorError::BasisTooLarge {
                length_scale_s: l,
                basis_count: basis.len(),
                equations: 2 * bins,
                unknowns: p,
            });
        }
        Err(EstimatorError::TooFewEquations {
            bins,
            equations: 2 * bins,
            unknowns: p,
        })
    }
}
