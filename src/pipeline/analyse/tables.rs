//! The tables `lpv.json` keeps for a model of the whole output (`[model] static_map`) and
//! for the equivalent-circuit baseline (`[baseline] ecm`), with their checks on reading.

use serde::{Deserialize, Serialize};

use ltvid_analysis::full_output::ecm::{Ecm, EcmSecond};
use ltvid_analysis::full_output::static_map::StaticMap;

/// The static map as `lpv.json` keeps it: a table, linear between its knots.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StaticMapTable {
    /// `"estimated"` or the CSV it was read from.
    pub source: String,
    /// Knots of the scheduling variable, increasing.
    pub p: Vec<f64>,
    /// `h` there, in the output's units.
    pub y: Vec<f64>,
    /// Its std (0 for a table given without one).
    pub std: Vec<f64>,
}

impl StaticMapTable {
    /// The map, checked (increasing knots, finite values).
    pub fn map(&self) -> Result<StaticMap, String> {
        StaticMap::new(self.p.clone(), self.y.clone(), self.std.clone())
            .map_err(|e| format!("static_map: {e}"))
    }

    /// The source of an estimated map (fitted after the estimate to `y - y_d`).
    pub const ESTIMATED: &'static str = "estimated";

    /// The run took its small signal from `y - h(p)`: a map given as a table (an estimated
    /// one was fitted after the estimate, with nothing taken from `y` before).
    pub fn taken_from_the_output(&self) -> bool {
        self.source != Self::ESTIMATED
    }

    /// The table of `map`, from `source`.
    pub fn of(map: &StaticMap, source: String) -> Self {
        Self {
            source,
            p: map.p.clone(),
            y: map.y.clone(),
            std: map.std.clone(),
        }
    }
}

/// The equivalent circuit as `lpv.json` keeps it (`crate::pipeline::baselines::ecm`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EcmTable {
    /// Centre of the polynomials' normalisation of `p`.
    pub centre: f64,
    /// Half range of the normalisation.
    pub half_range: f64,
    /// `R0`'s polynomial (ascending powers of `(p - centre) / half_range`), ohm.
    pub r0: Vec<f64>,
    /// Each RC stage's resistance polynomial, ohm.
    pub resistances: Vec<Vec<f64>>,
    /// Each stage's `ln tau` polynomial (`tau` in s).
    pub log_time_constants: Vec<Vec<f64>>,
    /// The circuit's own open-circuit voltage, fitted with it.
    pub ocv: StaticMapTable,
    /// RMS of its voltage error on the identification record.
    pub residual_rms: f64,
    /// `(stages, BIC)` of each circuit tried.
    pub criteria: Vec<(usize, f64)>,
    /// The second scheduling variable's normalisation: each resistance polynomial's last
    /// weight multiplies `(T - centre) / half_range` (absent: a circuit of `p` alone).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub second: Option<EcmSecondTable>,
    /// The circuits tried and refused before this one was kept (absent in the files of
    /// earlier versions: nothing recorded).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub refused: Vec<RefusedCircuit>,
}

/// A circuit [`EcmTable`]'s fit tried and refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RefusedCircuit {
    /// Its RC stages (`None`: every count tried, the reason the first's).
    pub stages: Option<usize>,
    /// The degree of its parameters' polynomials in the scheduling variable.
    pub degree: usize,
    /// Why: the fit's error (a negative resistance in the range, a singular solution).
    pub reason: String,
}

/// [`EcmTable::second`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EcmSecondTable {
    /// Centre of the second variable's range.
    pub centre: f64,
    /// Half of that range.
    pub half_range: f64,
}

impl EcmTable {
    /// The circuit, checked: as many time-constant polynomials as resistance ones, each
    /// resistance of `R0`'s length and each time constant of one less with a second
    /// variable (a time constant is of `p` alone), a positive half range, finite numbers, a
    /// valid OCV table.
    pub fn circuit(&self) -> Result<Ecm, String> {
        let terms = self.r0.len();
        let tau_terms = terms.saturating_sub(usize::from(self.second.is_some()));
        let shapes = self.resistances.len() == self.log_time_constants.len()
            && !self.resistances.is_empty()
            && self.resistances.iter().all(|w| w.len() == terms)
            && self.log_time_constants.iter().all(|w| w.len() == tau_terms);
        if !shapes || tau_terms == 0 {
            return Err("ecm: r0, resistances and log_time_constants do not match".into());
        }
        let numbers = self.r0.iter().chain(self.resistances.iter().flatten());
        let numbers = numbers.chain(self.log_time_constants.iter().flatten());
        if numbers
            .chain([&self.centre, &self.half_range])
            .any(|v| !v.is_finite())
            || self.half_range <= 0.0
            || self.second.is_some_and(|s| {
                !(s.centre.is_finite() && s.half_range.is_finite() && s.half_range > 0.0)
            })
            || (self.second.is_some() && terms < 2)
        {
            return Err("ecm: a weight is not finite or the half range is not positive".into());
        }
        Ok(Ecm {
            centre: self.centre,
            half_range: self.half_range,
            r0: self.r0.clone(),
            resistances: self.resistances.clone(),
            log_time_constants: self.log_time_constants.clone(),
            ocv: self.ocv.map().map_err(|e| format!("ecm {e}"))?,
            lambda: 0.0,
            residual_rms: self.residual_rms,
            bic: 0.0,
            evaluations: 0,
            second: self.second.map(|s| EcmSecond {
                centre: s.centre,
                half_range: s.half_range,
            }),
        })
    }

    /// [`Self::circuit`]'s checks.
    pub fn check(&self) -> Result<(), String> {
        self.circuit().map(|_| ())
    }

    /// The degree of the parameters' polynomials in the scheduling variable.
    pub fn degree(&self) -> usize {
        self.r0
            .len()
            .saturating_sub(1 + usize::from(self.second.is_some()))
    }

    /// report.md's sentence on the circuit: its stages and degree, the criteria compared
    /// and the circuits refused, with their reasons.
    pub fn describe(&self, scheduling: &str, second: Option<&str>) -> String {
        let stages = self.resistances.len();
        let degree = |degree: usize| match degree {
            0 => "constant".to_string(),
            1 => "linear".to_string(),
            2 => "quadratic".to_string(),
            d => format!("of degree {d}"),
        };
        let second = match (self.second, second) {
            (Some(_), Some(name)) => format!(", each resistance plus a term linear in {name}"),
            (Some(_), None) => ", each resistance plus a term linear in the second variable".into(),
            (None, _) => String::new(),
        };
        let criteria: Vec<String> = self
            .criteria
            .iter()
            .map(|(n, bic)| format!("{n}: {bic:.1}"))
            .collect();
        let mut s = format!(
            "The equivalent circuit kept: R0 + {stages} RC stage{}, its parameters {} in {scheduling}{second}; the BIC of each stage count fitted: {}.",
            if stages == 1 { "" } else { "s" },
            degree(self.degree()),
            criteria.join(", ")
        );
        if !self.refused.is_empty() {
            let refused: Vec<String> = self
                .refused
                .iter()
                .map(|r| {
                    let count = r
                        .stages
                        .map_or("every stage count".to_string(), |n| format!("{n} stages"));
                    format!("{count}, {} ({})", degree(r.degree), r.reason)
                })
                .collect();
            s.push_str(&format!(" Refused: {}.", refused.join("; ")));
        }
        s
    }

    /// The table of a fitted circuit, the criteria of those tried and those refused.
    pub fn of(ecm: &Ecm, criteria: Vec<(usize, f64)>, refused: Vec<RefusedCircuit>) -> Self {
        Self {
            centre: ecm.centre,
            half_range: ecm.half_range,
            r0: ecm.r0.clone(),
            resistances: ecm.resistances.clone(),
            log_time_constants: ecm.log_time_constants.clone(),
            ocv: StaticMapTable::of(&ecm.ocv, "fitted with the circuit".into()),
            residual_rms: ecm.residual_rms,
            criteria,
            second: ecm.second.map(|s| EcmSecondTable {
                centre: s.centre,
                half_range: s.half_range,
            }),
            refused,
        }
    }
}
