//! The LPV model of a run, `a_n = g_n(p)`, as an object that predicts (`lpv.json`;
//! `docs/method.md`, "The LPV model"): each varying coefficient's basis (Fourier in an
//! angle, polynomial otherwise, the order chosen by BIC as the fits of report.md), its
//! weights with their posterior covariance, the constant coefficients with their std, the
//! scheduling variable's definition and the range of `p` the identification covered.
//!
//! The weights are `c = L a` with `L = (F'F)^-1 F'` the least-squares map of the fit and `a`
//! the coefficient's trajectory at the fitted points, so `Cov(c) = L Cov(a) L'` with the
//! posterior covariance of the trajectory, correlated in time
//! (`ltvid_estimator::LtvEstimate::projected_covariance`), not that of independent points.
//! `g(p)` has std `sqrt(f(p)' Cov(c) f(p))`; the fit's residual RMS (the part of `a(t)` that
//! `g` does not follow) is kept beside it.

pub mod polynomials;

use std::path::Path;

use serde::{Deserialize, Serialize};

use ltvid_analysis::{LpvFit, LpvKind, SecondBasis};
use ltvid_estimator::LtvEstimate;

use crate::pipeline::PipelineError;
use crate::pipeline::analyse::lpv_points;
use crate::pipeline::analyse::scheduling::{Scheduling, range_of, second_scheduling, within};
pub use crate::pipeline::analyse::scheduling::{SecondScheduling, SecondTerms};
use crate::pipeline::analysis_err;
use crate::pipeline::config::{ExperimentConfig, SchedulingKind, coefficient_named};
pub use polynomials::{FrozenPolynomials, Point, Trajectories, TrajectoriesAlong};

/// The `format` of `lpv.json` this version writes and reads.
pub const LPV_FORMAT: &str = "ltvid-lpv-1";

/// A constant coefficient.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstantCoefficient {
    /// `a<n>` or `b<m>`.
    pub name: String,
    /// Its estimate (1 for the fixed one).
    pub value: f64,
    /// Its posterior std (0 for the fixed one).
    pub std: f64,
}

/// A varying coefficient `g(p)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VaryingCoefficient {
    /// `a<n>` or `b<m>`.
    pub name: String,
    /// `"fourier"` (`[c_0, c_1, s_1, ...]` of `cos h p`, `sin h p`) or `"polynomial"`
    /// (ascending powers of `(p - centre) / half_range`).
    pub basis: String,
    /// Harmonics or degree.
    pub order: usize,
    /// Polynomial: the centre of the normalisation.
    pub centre: Option<f64>,
    /// Polynomial: the half range of the normalisation.
    pub half_range: Option<f64>,
    /// The weights.
    pub weights: Vec<f64>,
    /// Their posterior covariance.
    pub covariance: Vec<Vec<f64>>,
    /// RMS of the coefficient's trajectory about `g(p)` on the identification record.
    pub residual_rms: f64,
    /// The second scheduling variable's powers (absent: `g` is of `p` alone).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub second: Option<SecondTerms>,
}

impl VaryingCoefficient {
    /// The basis of `g(p)` and its second variable's terms, checked: a known basis with
    /// its normalisation (a polynomial's centre finite, its half range finite and
    /// positive), valid second terms, as many weights as the basis has functions, a square
    /// covariance of that size, every number finite.
    fn bases(&self) -> Result<(LpvKind, Option<SecondBasis>), String> {
        let (kind, functions) = match (self.basis.as_str(), self.centre, self.half_range) {
            ("fourier", None, None) => (LpvKind::Fourier, 2 * self.order + 1),
            ("polynomial", Some(centre), Some(half))
                if centre.is_finite() && half.is_finite() && half > 0.0 =>
            {
                let kind = LpvKind::Polynomial {
                    centre_bits: centre.to_bits(),
                    half_range_bits: half.to_bits(),
                };
                (kind, self.order + 1)
            }
            ("polynomial", _, _) => {
                return Err(
                    "a polynomial needs a finite `centre` and a positive `half_range`".into(),
                );
            }
            ("fourier", _, _) => {
                return Err("a Fourier basis has no `centre` or `half_range`".into());
            }
            (other, _, _) => {
                return Err(format!(
                    "basis {other:?} is neither \"fourier\" nor \"polynomial\""
                ));
            }
        };
        let second = self.second.as_ref().map(SecondTerms::basis).transpose()?;
        let functions = second.map_or(functions, |s| s.functions(functions));
        if self.weights.len() != functions {
            return Err(format!(
                "{} weights for a {} of order {} ({functions} functions)",
                self.weights.len(),
                self.basis,
                self.order
            ));
        }
        if self.covariance.len() != functions
            || self.covariance.iter().any(|r| r.len() != functions)
        {
            return Err(format!("the covariance is not {functions} x {functions}"));
        }
        let numbers = self.weights.iter().chain(self.covariance.iter().flatten());
        if numbers.chain([&self.residual_rms]).any(|v| !v.is_finite()) {
            return Err("a weight, covariance or residual_rms is not finite".into());
        }
        Ok((kind, second))
    }

    /// The fit `g(p)` of these weights, its bases checked ([`Self::bases`]).
    pub(crate) fn fit(&self) -> Result<LpvFit, String> {
        let (kind, second) = self.bases()?;
        Ok(LpvFit {
            kind,
            order: self.order,
            coefficients: self.weights.clone(),
            residual_rms: self.residual_rms,
            criterion: Vec::new(),
            second,
        })
    }
}

/// The LPV model of a run (the content of `lpv.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LpvModel {
    /// [`LPV_FORMAT`].
    pub format: String,
    /// The experiment it was identified on.
    pub experiment: String,
    /// The scheduling variable: `"output_trend"` (the detrended output's slow part),
    /// `"output"`, or `"column <name>"` of a CSV.
    pub scheduling: String,
    /// `"angle"` or `"linear"`.
    pub scheduling_kind: String,
    /// The range of `p` the identification record covered.
    pub range: [f64; 2],
    /// The second scheduling variable `q` (absent: one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub second_scheduling: Option<SecondScheduling>,
    /// Output and input orders.
    pub orders: [usize; 2],
    /// The fixed coefficient.
    pub fixed: String,
    /// The constant coefficients, the fixed one included.
    pub constants: Vec<ConstantCoefficient>,
    /// The varying coefficients.
    pub varying: Vec<VaryingCoefficient>,
    /// The delay of the input the model takes, s (`[data] delay_s`; absent: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delay_s: Option<f64>,
    /// The static map `h(p)` of a model of the whole output (`[model] static_map`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub static_map: Option<crate::pipeline::analyse::tables::StaticMapTable>,
    /// The equivalent-circuit baseline fitted on the same record (`[baseline] ecm`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ecm: Option<crate::pipeline::analyse::tables::EcmTable>,
    /// The std of the identification record's own scheduling error, `[p, q]` (its
    /// `[data] scheduling_std`; absent: none declared): the maps were fitted at points off
    /// by it, and `predict` adds it to the predicted record's in quadrature.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scheduling_std: Option<[f64; 2]>,
}

impl LpvModel {
    /// Read `lpv.json`; errors name the file and what is wrong in it.
    pub fn read(path: &Path) -> Result<Self, PipelineError> {
        let text = std::fs::read_to_string(path).map_err(|source| PipelineError::File {
            action: "read",
            path: path.to_path_buf(),
            source,
        })?;
        let model: Self = serde_json::from_str(&text).map_err(|source| PipelineError::Json {
            path: path.to_path_buf(),
            source,
        })?;
        if model.format != LPV_FORMAT {
            return Err(PipelineError::Config(format!(
                "{}: format {:?}, this version reads {LPV_FORMAT:?}",
                path.display(),
                model.format
            )));
        }
        model
            .check()
            .map_err(|why| PipelineError::Config(format!("{}: {why}", path.display())))?;
        Ok(model)
    }

    /// The model is one this version can evaluate: a known scheduling kind, a finite
    /// range, finite constants and each varying coefficient's basis checked
    /// (`VaryingCoefficient::kind`); the message names the coefficient.
    pub fn check(&self) -> Result<(), String> {
        if !matches!(self.scheduling_kind.as_str(), "angle" | "linear") {
            return Err(format!(
                "scheduling_kind {:?} is neither \"angle\" nor \"linear\"",
                self.scheduling_kind
            ));
        }
        let [lo, hi] = self.range;
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return Err(format!("range [{lo}, {hi}] is not a finite interval"));
        }
        if let Some(SecondScheduling {
            range: [lo, hi], ..
        }) = &self.second_scheduling
            && !(lo.is_finite() && hi.is_finite() && lo <= hi)
        {
            return Err(format!(
                "second_scheduling: range [{lo}, {hi}] is not a finite interval"
            ));
        }
        if self.second_scheduling.is_none()
            && let Some(v) = self.varying.iter().find(|v| v.second.is_some())
        {
            return Err(format!(
                "varying {} has terms in a second scheduling variable, but the model names none (second_scheduling)",
                v.name
            ));
        }
        for c in &self.constants {
            if !(c.value.is_finite() && c.std.is_finite()) {
                return Err(format!("constant {}: value or std not finite", c.name));
            }
        }
        for v in &self.varying {
            v.bases()
                .map_err(|why| format!("varying {}: {why}", v.name))?;
        }
        if let Some(map) = &self.static_map {
            map.map()?;
        }
        if let Some(ecm) = &self.ecm {
            ecm.check()?;
        }
        if self.delay_s.is_some_and(|d| !d.is_finite()) {
            return Err("delay_s is not finite".into());
        }
        if let Some(std) = self.scheduling_std.filter(|s| !s.iter().all(|v| *v >= 0.0)) {
            return Err(format!("scheduling_std {std:?} is not a pair of stds >= 0"));
        }
        Ok(())
    }

    /// `lpv.json`'s text.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("plain numbers and strings serialise")
    }

    /// `p` lies in the identified range, with a margin of 1e-9 of the range (at least
    /// 1e-9) for the rounding of a value read back at its edge: the one range test of
    /// predictions.
    pub fn covers(&self, p: f64) -> bool {
        within(self.range, p)
    }

    /// `(p, q)` lies in the identified ranges (`q` of `None`, or a model of one variable:
    /// `p` alone is tested, as [`Self::covers`]).
    pub fn covers_point(&self, p: f64, q: Option<f64>) -> bool {
        let second = match (&self.second_scheduling, q) {
            (Some(second), Some(q)) => within(second.range, q),
            _ => true,
        };
        self.covers(p) && second
    }

    /// Every coefficient at scheduling value `p` (and `q` of a second variable; `None`:
    /// at the centre of its range): `(name, value, std)`, constants then varying. Refused
    /// outside the identified range unless `allow_extrapolation`.
    pub fn coefficients_at(
        &self,
        (p, q): (f64, Option<f64>),
        allow_extrapolation: bool,
    ) -> Result<Vec<(String, f64, f64)>, PipelineError> {
        if !(allow_extrapolation || self.covers_point(p, q)) {
            let (name, value, [lo, hi]) = match &self.second_scheduling {
                Some(second) if self.covers(p) => {
                    (second.scheduling.as_str(), q.unwrap_or(0.0), second.range)
                }
                _ => ("the scheduling variable", p, self.range),
            };
            return Err(PipelineError::Config(format!(
                "{name} {value} is outside the range [{lo}, {hi}] the LPV model of {} was identified on (`predict --allow-extrapolation` predicts there anyway, marked)",
                self.experiment
            )));
        }
        let mut out: Vec<(String, f64, f64)> = self
            .constants
            .iter()
            .map(|c| (c.name.clone(), c.value, c.std))
            .collect();
        for v in &self.varying {
            let fit = v.fit().map_err(|why| {
                PipelineError::Config(format!("LPV model, varying {}: {why}", v.name))
            })?;
            let (value, std) = (fit.eval_at(p, q), fit.std_at_point(p, q, &v.covariance));
            out.push((v.name.clone(), value, std));
        }
        Ok(out)
    }

    /// `(A, B)`'s ascending coefficients at `(p, q)` (extrapolated as the bases are): the
    /// frozen model `sum a_n s^n`, `sum b_m s^m` there ([`FrozenPolynomials`] at many
    /// points).
    pub fn polynomials_at(
        &self,
        point: (f64, Option<f64>),
    ) -> Result<(Vec<f64>, Vec<f64>), PipelineError> {
        Ok(FrozenPolynomials::of(self)?.at(point))
    }
}

/// The LPV model of a run with varying coefficients (`None` without any): the fits of
/// `lpv` (made on [`lpv_points`]) with their weights' posterior covariance.
pub(crate) fn lpv_model(
    config: &ExperimentConfig,
    estimate: &LtvEstimate,
    lpv: &[(String, LpvFit)],
    (trends, scheduling, ts): (&crate::pipeline::data::load::Trends, Scheduling<'_>, f64),
) -> Result<Option<LpvModel>, PipelineError> {
    if lpv.is_empty() {
        return Ok(None);
    }
    let points = lpv_points(config, trends, scheduling);
    let (p, step) = (&points.p, points.step);
    let times: Vec<f64> = (0..p.len()).map(|k| (k * step) as f64 * ts).collect();
    let mut varying = Vec::new();
    for (name, fit) in lpv {
        let projection = fit
            .projection_at(p, points.q.as_deref())
            .map_err(analysis_err)?;
        let covariance = estimate
            .projected_covariance(coefficient_named(name)?, &times, &projection)
            .map_err(analysis_err)?;
        varying.push(VaryingCoefficient::of(name, fit, covariance));
    }
    let mut constants = Vec::new();
    for c in estimate.coefficients() {
        if estimate.is_varying(c).map_err(analysis_err)? {
            continue;
        }
        constants.push(ConstantCoefficient {
            value: estimate.coefficient(c, 0.0).map_err(analysis_err)?,
            std: estimate.coefficient_std(c, 0.0).map_err(analysis_err)?,
            name: c.to_string(),
        });
    }
    let mut model = LpvModel::of(
        config,
        estimate,
        (points.definition.clone(), range_of(p)),
        (constants, varying),
    );
    model.second_scheduling = second_scheduling(config, points.q.as_deref());
    Ok(Some(model))
}

impl VaryingCoefficient {
    /// The coefficient `name` of the LPV fit `fit`, its weights' posterior `covariance`.
    pub(crate) fn of(name: &str, fit: &LpvFit, covariance: Vec<Vec<f64>>) -> Self {
        let (basis, centre, half_range) = match fit.kind {
            LpvKind::Fourier => ("fourier", None, None),
            LpvKind::Polynomial {
                centre_bits,
                half_range_bits,
            } => (
                "polynomial",
                Some(f64::from_bits(centre_bits)),
                Some(f64::from_bits(half_range_bits)),
            ),
        };
        Self {
            name: name.to_string(),
            basis: basis.into(),
            order: fit.order,
            centre,
            half_range,
            weights: fit.coefficients.clone(),
            covariance,
            residual_rms: fit.residual_rms,
            second: fit.second.map(|s| SecondTerms {
                centre: s.centre,
                half_range: s.half_range,
                degree: s.degree,
                tensor: s.tensor,
            }),
        }
    }
}

impl LpvModel {
    /// The model of `config`'s experiment with `estimate`'s structure, scheduled on
    /// `definition` over `range`, of these coefficients; no delay, map or circuit yet.
    pub(crate) fn of(
        config: &ExperimentConfig,
        estimate: &LtvEstimate,
        (definition, range): (String, [f64; 2]),
        (constants, varying): (Vec<ConstantCoefficient>, Vec<VaryingCoefficient>),
    ) -> Self {
        let (na, nb) = estimate.orders();
        LpvModel {
            format: LPV_FORMAT.into(),
            experiment: config.name.clone(),
            scheduling: definition,
            scheduling_kind: match config.scheduling_kind() {
                SchedulingKind::Angle => "angle".into(),
                SchedulingKind::Linear => "linear".into(),
            },
            range,
            second_scheduling: None,
            orders: [na, nb],
            fixed: estimate.fixed().to_string(),
            constants,
            varying,
            delay_s: None,
            static_map: None,
            ecm: None,
            scheduling_std: config.data.as_ref().and_then(|d| d.scheduling_stds()),
        }
    }
}
