//! The battery engineer's baseline: an equivalent circuit of a series resistance and `n`
//! RC stages, its parameters smooth in the scheduling variable `p` (the state of charge),
//!
//! ```text
//! v(t_i) = h(p_i) - R0(p_i) i_i - sum_k v_k(t_i),
//! v_k(t_{i+1}) = alpha_k,i v_k(t_i) + R_k(p_i) (1 - alpha_k,i) i_i,
//! alpha_k,i = exp(-Ts / tau_k(p_i)),
//! ```
//!
//! (the current `i` discharge positive, held over each sample: the exact discretisation),
//! with `R0`, `R_k` and `ln tau_k` polynomials of degree `d` in `q = (p - centre) /
//! half_range` (ascending powers) and the open-circuit voltage `h` a linear spline on
//! equally spaced knots, penalised by its second differences as the static map
//! ([`super::static_map`]). `v_hat` is linear in the OCV's knots and the resistances'
//! polynomials `c`, so the fit of `||v - v_hat||^2 + lambda ||D c||^2` is by variable
//! projection: Levenberg-Marquardt (the `levenberg-marquardt` crate, MINPACK's algorithm)
//! over the `ln tau` polynomials alone, `c` solved for each. It starts from time constants
//! log-spaced over the record, where GCV chooses `lambda`, then held. `n` is chosen by BIC, `N ln(RSS / N) + P ln N`.
//!
//! A second scheduling variable `T` (a temperature) adds one term to each resistance: with
//! `z = (T - centre_T) / half_range_T`, `R0 = sum_j r_j q^j + r_T z`, and so for `R_k` (the
//! last weight of each resistance's polynomial multiplies `z`; [`EcmSecond`]); the time
//! constants stay of `p` alone (a term in `T` there made the fit on the measured cell's two
//! records 67 s against 45 s, for the nonlinear parameters it adds).

mod circuit;
mod jacobian;
mod normal;
mod projection;

use circuit::parameter;
pub use circuit::{Ecm, EcmSecond, Scheduled};

use levenberg_marquardt::LevenbergMarquardt;
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use projection::Problem;

use super::static_map::{StaticMap, hat, knots_over, penalised_by_gcv, second_difference_penalty};
use crate::error::{AnalysisError, Result, check_finite};

/// The structure of an equivalent-circuit fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EcmSettings {
    /// RC stages.
    pub stages: usize,
    /// Degree of each parameter's polynomial in `p`.
    pub degree: usize,
    /// Knots of the open-circuit voltage's spline.
    pub knots: usize,
}

/// The record and structure of a fit, with the polynomial basis and spline at each sample.
struct Record<'a> {
    centre: f64,
    half_range: f64,
    i: &'a [f64],
    v: &'a [f64],
    ts: f64,
    settings: EcmSettings,
    /// `q^j` at each sample: `powers[k * (d + 1) + j]`.
    powers: Vec<f64>,
    /// The spline's `(left knot, weight)` at each sample.
    hats: Vec<(usize, f64)>,
    knots: Vec<f64>,
    /// The first sample of each record (ascending, from 0), where every stage starts at rest.
    starts: &'a [usize],
    /// The second scheduling variable's normalisation, when given.
    second: Option<EcmSecond>,
}

impl Record<'_> {
    /// Weights of each parameter: the polynomial's, and one for the second variable.
    fn terms(&self) -> usize {
        self.settings.degree + 1 + usize::from(self.second.is_some())
    }

    /// A parameter's basis at the scaled point `(q, z)`.
    fn features(&self, (q, z): (f64, f64)) -> Vec<f64> {
        let powers = (0..=self.settings.degree).map(|j| q.powi(j as i32));
        powers.chain(self.second.map(|_| z)).collect()
    }

    fn power(&self, k: usize, j: usize) -> f64 {
        self.powers[k * self.terms() + j]
    }

    /// Weights of each `ln tau` polynomial: of `p` alone (module docs).
    fn tau_terms(&self) -> usize {
        self.settings.degree + 1
    }

    /// The linear parameters: the OCV's knots, `R0`'s and each `R_k`'s polynomial.
    fn linear(&self) -> usize {
        self.settings.knots + self.terms() * (1 + self.settings.stages)
    }

    /// The time constants a record tells apart from `R0` and the OCV's slope: `[2 Ts, T /
    /// 3]`, `T` the longest record's duration.
    fn time_constant_bounds(&self) -> (f64, f64) {
        let ends = self.starts.iter().skip(1).copied().chain([self.i.len()]);
        let longest = self
            .starts
            .iter()
            .zip(ends)
            .map(|(a, b)| b - a)
            .max()
            .unwrap_or(self.i.len());
        (2.0 * self.ts, longest as f64 * self.ts / 3.0)
    }

    /// All parameters, the `ln tau_k` polynomials included.
    fn parameters(&self) -> usize {
        self.linear() + self.tau_terms() * self.settings.stages
    }

    /// The design matrix `X(s)` of the linear parameters for the `ln tau` polynomials `s`
    /// (stage after stage): `v_hat = X c`. The fit forms its normal equations by blocks
    /// ([`normal`]); this whole matrix is their tests' oracle.
    #[cfg(test)]
    fn design(&self, s: &[f64]) -> DMatrix<f64> {
        let (n, terms, knots) = (self.i.len(), self.terms(), self.settings.knots);
        let mut x = DMatrix::zeros(n, self.linear());
        let mut states = vec![0.0; self.settings.stages * terms];
        for k in 0..n {
            if self.starts.binary_search(&k).is_ok() {
                states.fill(0.0);
            }
            let (j, w) = self.hats[k];
            x[(k, j)] = 1.0 - w;
            x[(k, j + 1)] = w;
            for t in 0..terms {
                x[(k, knots + t)] = -self.power(k, t) * self.i[k];
            }
            for stage in 0..self.settings.stages {
                let tau_terms = self.tau_terms();
                let log_tau: f64 = (0..tau_terms)
                    .map(|t| s[stage * tau_terms + t] * self.power(k, t))
                    .sum();
                let alpha = (-self.ts / log_tau.exp()).exp();
                for t in 0..terms {
                    let state = &mut states[stage * terms + t];
                    x[(k, knots + terms * (1 + stage) + t)] = -*state;
                    *state = alpha * *state + self.power(k, t) * (1.0 - alpha) * self.i[k];
                }
            }
        }
        x
    }
}

impl<'a> Record<'a> {
    /// The record with the basis at each sample; errors: a `p` that does not vary, no
    /// stage, fewer than 20 samples a parameter.
    fn new(
        (i, v, (p, t), ts): (&'a [f64], &'a [f64], Scheduled<'_>, f64),
        settings: EcmSettings,
        starts: &'a [usize],
    ) -> Result<Self> {
        let knots = knots_over(p, settings.knots)?;
        let (lo, hi) = (knots[0], knots[knots.len() - 1]);
        let (centre, half_range) = (0.5 * (lo + hi), 0.5 * (hi - lo));
        let mut record = Record {
            centre,
            half_range,
            i,
            v,
            ts,
            settings,
            powers: Vec::new(),
            hats: p.iter().map(|v| hat(&knots, *v)).collect(),
            knots,
            starts,
            second: t.map(EcmSecond::over),
        };
        let z = |k: usize| match (record.second, t) {
            (Some(second), Some(t)) => second.scaled(t[k]),
            _ => 0.0,
        };
        record.powers = (0..p.len())
            .flat_map(|k| record.features(((p[k] - centre) / half_range, z(k))))
            .collect();
        if settings.stages == 0 || i.len() < 20 * record.parameters() {
            return Err(AnalysisError::FitFailed {
                what: "equivalent circuit",
                reason: format!(
                    "{} samples for {} stages and {} parameters (at least one stage, 20 samples a parameter)",
                    i.len(),
                    settings.stages,
                    record.parameters()
                ),
            });
        }
        Ok(record)
    }
}

/// The start: time constants constant in `p` and log-spaced over `[10 Ts, record / 5]`,
/// and the OCV's smoothing weight chosen there by GCV.
fn start(
    record: &Record,
    fixed: &normal::Fixed,
    penalty: &DMatrix<f64>,
) -> Result<(DVector<f64>, f64)> {
    let (n, terms, stages) = (record.i.len(), record.tau_terms(), record.settings.stages);
    let (shortest, longest) = (10.0 * record.ts, n as f64 * record.ts / 5.0);
    let mut s = DVector::zeros(stages * terms);
    for stage in 0..stages {
        let share = if stages == 1 {
            0.5
        } else {
            stage as f64 / (stages - 1) as f64
        };
        s[stage * terms] = (shortest * (longest / shortest).powf(share)).ln();
    }
    let stage_columns = record.stage_columns(s.as_slice());
    let (gram, projected) = record.normal_equations(fixed, &stage_columns);
    let v = DVector::from_column_slice(record.v);
    let fit = penalised_by_gcv(&gram, &projected, v.dot(&v), n, penalty)?;
    Ok((s, fit.lambda))
}

/// One record of a fit: current, voltage, scheduling variable and the second one (every
/// record of a fit has one, or none does).
pub type EcmRecord<'a> = (&'a [f64], &'a [f64], &'a [f64], Option<&'a [f64]>);

/// Fit an equivalent circuit of `settings`' structure to voltage `v` under current `i`
/// along `p` (module docs). Errors: unequal lengths, non-finite values, a `p` that does not
/// vary, a record shorter than 20 samples per parameter, no stage, a fit that fails.
pub fn fit_ecm(i: &[f64], v: &[f64], p: &[f64], ts: f64, settings: EcmSettings) -> Result<Ecm> {
    fit_ecm_on_records(&[(i, v, p, None)], ts, settings)
}

/// [`fit_ecm`] on several records of one cell at once: one circuit, each record starting
/// from rest (the stages' voltages reset at its first sample), the residuals of all
/// records summed. Errors: those of [`fit_ecm`] on the records joined, and no record.
pub fn fit_ecm_on_records(records: &[EcmRecord], ts: f64, settings: EcmSettings) -> Result<Ecm> {
    let mut starts = Vec::with_capacity(records.len());
    let (mut i, mut v, mut p, mut t) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let seconds = records.iter().filter(|r| r.3.is_some()).count();
    if seconds != 0 && seconds != records.len() {
        return Err(AnalysisError::FitFailed {
            what: "equivalent circuit",
            reason: "some records have a second scheduling variable and some do not".into(),
        });
    }
    for (ri, rv, rp, rt) in records {
        let mut signals = vec![
            ("current", ri),
            ("voltage", rv),
            ("scheduling variable", rp),
        ];
        signals.extend(rt.as_ref().map(|t| ("second scheduling variable", t)));
        for (what, x) in signals {
            check_finite(what, x)?;
            if x.len() != ri.len() {
                return Err(AnalysisError::LengthMismatch {
                    what: "current, voltage and scheduling variable",
                    left: x.len(),
                    right: ri.len(),
                });
            }
        }
        starts.push(i.len());
        i.extend_from_slice(ri);
        v.extend_from_slice(rv);
        p.extend_from_slice(rp);
        t.extend_from_slice(rt.unwrap_or_default());
    }
    if records.is_empty() {
        return Err(AnalysisError::FitFailed {
            what: "equivalent circuit",
            reason: "no record".into(),
        });
    }
    let t = (seconds > 0).then_some(&t[..]);
    fit_joined((&i, &v, (&p, t), ts), settings, &starts)
}

/// Levenberg-Marquardt's tolerances on the relative reduction of the sum of squares and
/// on the relative step: MINPACK's default, the square root of the machine epsilon. The
/// crate's own default (30 epsilon) took 2.3 times the evaluations on the measured cell's
/// two records (191 against 83 for two stages) for a change below 1e-4 mV of the
/// circuit's RMS error (docs/benchmarks.md).
const TOLERANCE: f64 = 1.49012e-8;

/// The fit of the records joined, `starts` their first samples.
fn fit_joined(
    (i, v, scheduling, ts): (&[f64], &[f64], Scheduled<'_>, f64),
    settings: EcmSettings,
    starts: &[usize],
) -> Result<Ecm> {
    let record = Record::new((i, v, scheduling, ts), settings, starts)?;
    let (centre, half_range, terms) = (record.centre, record.half_range, record.terms());
    let tau = record.tau_terms();
    let penalty = second_difference_penalty(settings.knots, record.linear());
    let fixed = record.fixed();
    let (s0, lambda) = start(&record, &fixed, &penalty)?;
    let problem = Problem::new(&record, (fixed, penalty), lambda, s0);
    let (problem, report) = LevenbergMarquardt::new()
        .with_ftol(TOLERANCE)
        .with_xtol(TOLERANCE)
        .with_patience(30)
        .minimize(problem);
    let failed = |reason: String| AnalysisError::FitFailed {
        what: "equivalent circuit",
        reason,
    };
    if report.termination.was_usage_issue() {
        return Err(failed(format!(
            "Levenberg-Marquardt: {:?}",
            report.termination
        )));
    }
    let (c, residuals) = problem
        .solve(problem.s.as_slice())
        .ok_or_else(|| failed("singular or not finite at the solution".into()))?;
    let rss: f64 = residuals.rows(0, i.len()).norm_squared();
    let n = i.len() as f64;
    if let Some(stage) = negative_stage(&record, c.as_slice()) {
        return Err(failed(format!(
            "stage {} has a negative resistance in the range of the scheduling variable",
            stage + 1
        )));
    }
    let knots_count = settings.knots;
    let slice = |from: &[f64], offset: usize| from[offset..offset + terms].to_vec();
    Ok(Ecm {
        centre,
        half_range,
        r0: slice(c.as_slice(), knots_count),
        resistances: (0..settings.stages)
            .map(|k| slice(c.as_slice(), knots_count + terms * (1 + k)))
            .collect(),
        log_time_constants: (0..settings.stages)
            .map(|k| problem.s.as_slice()[k * tau..(k + 1) * tau].to_vec())
            .collect(),
        ocv: StaticMap::new(
            record.knots.clone(),
            c.as_slice()[..knots_count].to_vec(),
            vec![0.0; knots_count],
        )?,
        lambda,
        residual_rms: (rss / n).sqrt(),
        bic: n * (rss / n).ln() + record.parameters() as f64 * n.ln(),
        evaluations: report.number_of_evaluations,
        second: record.second,
    })
}

/// The first stage whose resistance is negative somewhere in the range (at 21 points of
/// `q`, and at `z = -1, 0, 1` with a second variable), for the linear parameters `c`. A
/// stage of negative resistance is no circuit: two such stages cancel each other to follow
/// the noise (measured on US06), and predict nothing.
fn negative_stage(record: &Record, c: &[f64]) -> Option<usize> {
    let (knots, terms) = (record.settings.knots, record.terms());
    let zs: &[f64] = if record.second.is_some() {
        &[-1.0, 0.0, 1.0]
    } else {
        &[0.0]
    };
    (0..record.settings.stages).find(|k| {
        let weights = &c[knots + terms * (1 + k)..knots + terms * (2 + k)];
        (0..=20).any(|j| {
            let q = -1.0 + 0.1 * j as f64;
            zs.iter()
                .any(|z| parameter(weights, (q, *z), record.second.is_some()) < 0.0)
        })
    })
}

/// The circuit [`fit_ecm_by_bic`] chose, with what it compared: each fitted stage count's
/// BIC and each refused one's reason.
#[derive(Debug, Clone, PartialEq)]
pub struct EcmChoice {
    /// The circuit of least BIC.
    pub ecm: Ecm,
    /// `(stages, BIC)` of each circuit fitted.
    pub criteria: Vec<(usize, f64)>,
    /// `(stages, reason)` of each stage count whose fit failed or was refused (a negative
    /// resistance in the range, a singular or non-finite solution; [`AnalysisError::reason`]).
    pub refused: Vec<(usize, String)>,
}

/// [`fit_ecm`] for `1..=max_stages` stages, the one of least BIC ([`EcmChoice`]); a fit
/// that fails is kept as refused, with its reason (the error is the first stage count's
/// when none succeeds).
pub fn fit_ecm_by_bic(
    i: &[f64],
    v: &[f64],
    p: &[f64],
    ts: f64,
    structure: (usize, usize, usize),
) -> Result<EcmChoice> {
    fit_ecm_by_bic_on_records(&[(i, v, p, None)], ts, structure)
}

/// [`fit_ecm_by_bic`] on several records at once ([`fit_ecm_on_records`]).
pub fn fit_ecm_by_bic_on_records(
    records: &[EcmRecord],
    ts: f64,
    (max_stages, degree, knots): (usize, usize, usize),
) -> Result<EcmChoice> {
    // The stage counts are fitted side by side (one per core).
    let fits: Vec<Result<Ecm>> = (1..=max_stages.max(1))
        .into_par_iter()
        .map(|stages| {
            fit_ecm_on_records(
                records,
                ts,
                EcmSettings {
                    stages,
                    degree,
                    knots,
                },
            )
        })
        .collect();
    let mut best: Option<Ecm> = None;
    let mut first_error = None;
    let (mut criteria, mut refused) = (Vec::new(), Vec::new());
    for (k, fit) in fits.into_iter().enumerate() {
        match fit {
            Ok(ecm) => {
                criteria.push((k + 1, ecm.bic));
                if best.as_ref().is_none_or(|b| ecm.bic < b.bic) {
                    best = Some(ecm);
                }
            }
            Err(error) => {
                refused.push((k + 1, error.reason()));
                first_error.get_or_insert(error);
            }
        }
    }
    match (best, first_error) {
        (Some(ecm), _) => Ok(EcmChoice {
            ecm,
            criteria,
            refused,
        }),
        (None, Some(error)) => Err(error),
        (None, None) => unreachable!("at least one stage count is tried"),
    }
}
