//! The fitted circuit (`super`'s module docs): its parameters at a point of the
//! scheduling variables and its terminal voltage along a record.

use super::super::static_map::StaticMap;
use crate::error::{AnalysisError, Result, check_finite};

/// A scheduling variable along a record and the second one, when given.
pub type Scheduled<'a> = (&'a [f64], Option<&'a [f64]>);

/// The normalisation of a second scheduling variable of a circuit (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EcmSecond {
    /// Centre of the second variable's range.
    pub centre: f64,
    /// Half of that range.
    pub half_range: f64,
}

impl EcmSecond {
    pub(super) fn over(values: &[f64]) -> Self {
        let (centre, half_range) = crate::lpv::normalisation(values);
        Self { centre, half_range }
    }

    /// `z = (t - centre) / half_range`.
    pub(super) fn scaled(&self, t: f64) -> f64 {
        (t - self.centre) / self.half_range
    }
}

/// A fitted equivalent circuit (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Ecm {
    /// Centre of the polynomials' normalisation of `p`.
    pub centre: f64,
    /// Half range of that normalisation.
    pub half_range: f64,
    /// `R0`'s polynomial, ohm.
    pub r0: Vec<f64>,
    /// Each stage's `R_k` polynomial, ohm.
    pub resistances: Vec<Vec<f64>>,
    /// Each stage's `ln tau_k` polynomial (`tau` in s).
    pub log_time_constants: Vec<Vec<f64>>,
    /// The open-circuit voltage (std 0: not propagated).
    pub ocv: StaticMap,
    /// The OCV's smoothing weight.
    pub lambda: f64,
    /// RMS of `v - v_hat` on the fitted record, V.
    pub residual_rms: f64,
    /// BIC of the fit.
    pub bic: f64,
    /// Function evaluations Levenberg-Marquardt took.
    pub evaluations: usize,
    /// The second scheduling variable's normalisation (`None`: the parameters are of `p`
    /// alone).
    pub second: Option<EcmSecond>,
}

fn polynomial(weights: &[f64], q: f64) -> f64 {
    weights.iter().rev().fold(0.0, |acc, w| acc * q + w)
}

/// A parameter: the polynomial in `q` of the weights, the last one times `z` when
/// `second` (module docs).
pub(super) fn parameter(weights: &[f64], (q, z): (f64, f64), second: bool) -> f64 {
    match (second, weights.split_last()) {
        (true, Some((last, first))) => polynomial(first, q) + last * z,
        _ => polynomial(weights, q),
    }
}

impl Ecm {
    /// `(q, z)` of a point (`t` of `None`, or a circuit of `p` alone: `z = 0`).
    fn scaled(&self, p: f64, t: Option<f64>) -> (f64, f64) {
        let z = match (self.second, t) {
            (Some(second), Some(t)) => second.scaled(t),
            _ => 0.0,
        };
        ((p - self.centre) / self.half_range, z)
    }

    /// `R0(p, T)` (`T` of `None`: at the centre of its range, or a circuit of `p` alone).
    pub fn r0_at(&self, p: f64, t: Option<f64>) -> f64 {
        parameter(&self.r0, self.scaled(p, t), self.second.is_some())
    }

    /// `R_k(p, T)`.
    pub fn resistance_at(&self, stage: usize, p: f64, t: Option<f64>) -> f64 {
        parameter(
            &self.resistances[stage],
            self.scaled(p, t),
            self.second.is_some(),
        )
    }

    /// `tau_k(p)`, s (of `p` alone: `t` is not read).
    pub fn time_constant_at(&self, stage: usize, p: f64, t: Option<f64>) -> f64 {
        let weights = &self.log_time_constants[stage];
        parameter(weights, self.scaled(p, t), false).exp()
    }

    /// The terminal voltage for current `i` along `p` (and the second variable `t`) from
    /// rest (module docs). Errors: unequal lengths, non-finite values.
    pub fn simulate(
        &self,
        i: &[f64],
        (p, t): (&[f64], Option<&[f64]>),
        ts: f64,
    ) -> Result<Vec<f64>> {
        check_finite("current", i)?;
        check_finite("scheduling variable", p)?;
        for other in [Some(p), t].into_iter().flatten() {
            check_finite("scheduling variable", other)?;
            if i.len() != other.len() {
                return Err(AnalysisError::LengthMismatch {
                    what: "current and scheduling variable",
                    left: i.len(),
                    right: other.len(),
                });
            }
        }
        let at = |k: usize| t.map(|t| t[k]);
        let mut v: Vec<f64> = (0..i.len())
            .map(|k| self.ocv.eval(p[k]) - self.r0_at(p[k], at(k)) * i[k])
            .collect();
        for stage in 0..self.resistances.len() {
            let mut state = 0.0;
            for k in 0..i.len() {
                v[k] -= state;
                let alpha = (-ts / self.time_constant_at(stage, p[k], at(k))).exp();
                let resistance = self.resistance_at(stage, p[k], at(k));
                state = alpha * state + resistance * (1.0 - alpha) * i[k];
            }
        }
        check_finite("equivalent-circuit voltage", &v)?;
        Ok(v)
    }
}
