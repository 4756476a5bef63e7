//! `[model]` and `[estimator] input_intersample` as candidates: the structures a run
//! chooses from (`docs/experiment.md`, "Choosing the structure"). A single value of each
//! key is one structure, as before.

use std::collections::BTreeMap;

use serde::{Deserialize, Deserializer};

use ltvid_estimator::{Coefficient, Intersample};

/// The most candidate structures of one run (orders x normalisations x varying sets x
/// intersample behaviours): each is a fit and a simulation.
pub const MAX_CANDIDATES: usize = 64;

/// One model structure: orders, the coefficient fixed to 1, the varying set, and how the
/// input behaves between samples.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Structure {
    /// Output order.
    pub na: usize,
    /// Input order.
    pub nb: usize,
    /// The coefficient fixed to 1 (`None`: the estimator's default, `b0` for `nb = 0`,
    /// `a<na>` otherwise).
    pub fixed: Option<String>,
    /// The time-varying coefficients.
    pub varying: Vec<String>,
    /// The input's intersample behaviour.
    pub intersample: Intersample,
}

/// The coefficient fixed to 1 of orders `(na, nb)`: `fixed`, or the estimator's default.
fn fixed_or_default(na: usize, nb: usize, fixed: Option<&str>) -> String {
    match fixed {
        Some(f) => f.to_string(),
        None => Coefficient::default_fixed(na, nb).to_string(),
    }
}

/// Every coefficient of orders `(na, nb)` but `fixed_name`, in order: the set that
/// `varying = "all"` lets vary.
pub(crate) fn free_coefficients(na: usize, nb: usize, fixed_name: &str) -> Vec<String> {
    Coefficient::all(na, nb)
        .map(|c| c.to_string())
        .filter(|c| c != fixed_name)
        .collect()
}

impl Structure {
    /// The coefficient fixed to 1, the default resolved.
    pub fn fixed_name(&self) -> String {
        fixed_or_default(self.na, self.nb, self.fixed.as_deref())
    }

    /// One line: `na=2 nb=0 fixed=b0 varying={a0} band_limited`.
    pub fn label(&self) -> String {
        format!(
            "na={} nb={} fixed={} varying={{{}}} {}",
            self.na,
            self.nb,
            self.fixed_name(),
            self.varying.join(","),
            intersample_name(self.intersample)
        )
    }
}

/// `band_limited` or `zoh`.
pub fn intersample_name(intersample: Intersample) -> &'static str {
    intersample.name()
}

/// One value or a list of them.
#[derive(Debug, Clone, PartialEq)]
enum OneOrMany<T> {
    One(T),
    Many(Vec<T>),
}

impl<'de, T: serde::de::DeserializeOwned> Deserialize<'de> for OneOrMany<T> {
    /// A list is read as a list of `T`, anything else as one `T`, so that the error is
    /// that of the element ("invalid type: string \"two\", expected usize").
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        match toml::Value::deserialize(deserializer)? {
            toml::Value::Array(items) => items
                .into_iter()
                .map(|v| T::deserialize(v).map_err(D::Error::custom))
                .collect::<Result<Vec<T>, _>>()
                .map(OneOrMany::Many),
            value => T::deserialize(value)
                .map(OneOrMany::One)
                .map_err(D::Error::custom),
        }
    }
}

impl<T: Clone> OneOrMany<T> {
    fn values(&self) -> Vec<T> {
        match self {
            OneOrMany::One(v) => vec![v.clone()],
            OneOrMany::Many(v) => v.clone(),
        }
    }
}

/// `nb`: a number, a list, or `"na"` (the output order of each candidate).
#[derive(Debug, Clone, PartialEq)]
pub enum InputOrders {
    /// These orders.
    Given(Vec<usize>),
    /// `nb = na`.
    SameAsNa,
}

/// `varying`: one set, a list of sets, `"search"` (every subset of the free coefficients)
/// or `"all"` (every free coefficient).
#[derive(Debug, Clone, PartialEq)]
pub enum VaryingSets {
    /// These sets.
    Given(Vec<Vec<String>>),
    /// Every subset of the coefficients that are not fixed.
    Search,
    /// Every coefficient that is not fixed varies.
    AllFree,
}

/// `[model]` as written: each key one value or a list of candidates.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelCandidates {
    /// Output orders.
    pub na: Vec<usize>,
    /// Input orders.
    pub nb: InputOrders,
    /// Fixed coefficients, `a<na>` standing for the leading one of each order (`None`: the
    /// estimator's default).
    pub fixed: Vec<Option<String>>,
    /// Varying sets.
    pub varying: VaryingSets,
    /// `expect`: the signs the user knows coefficients have (`crate::pipeline::checks`
    /// warns when the estimate has the other one).
    pub expect: BTreeMap<String, ExpectedSign>,
    /// `static_map`: the output's slow part as a function of the scheduling column, for a
    /// model of the whole output (`crate::pipeline::analyse::full_output`); `None` without.
    pub static_map: Option<StaticMapSource>,
}

/// Where the static map `h(p)` of `[model] static_map` comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum StaticMapSource {
    /// `"estimate"`: fitted to the record's output less the model's response to the whole
    /// input.
    Estimate,
    /// A CSV path (relative to the experiment file) with the scheduling column's name and
    /// `y`: a curve measured apart (an OCV test).
    Table(std::path::PathBuf),
}

/// A sign a coefficient is known to have (`[model] expect`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExpectedSign {
    /// Above zero (an inertia, a resistance).
    Positive,
    /// Below zero.
    Negative,
}

impl ExpectedSign {
    /// `+1` or `-1`.
    pub fn factor(self) -> f64 {
        match self {
            ExpectedSign::Positive => 1.0,
            ExpectedSign::Negative => -1.0,
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawModel {
    #[serde(default = "default_na")]
    na: OneOrMany<usize>,
    #[serde(default)]
    nb: Option<toml::Value>,
    #[serde(default)]
    varying: Option<toml::Value>,
    #[serde(default)]
    fixed: Option<OneOrMany<String>>,
    #[serde(default)]
    expect: BTreeMap<String, ExpectedSign>,
    #[serde(default)]
    static_map: Option<String>,
}

fn default_na() -> OneOrMany<usize> {
    OneOrMany::One(2)
}

impl<'de> Deserialize<'de> for ModelCandidates {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let raw = RawModel::deserialize(deserializer)?;
        let na = raw.na.values();
        if na.is_empty() {
            return Err(D::Error::custom("na: an empty list"));
        }
        let nb = match raw.nb {
            None => InputOrders::Given(vec![0]),
            Some(toml::Value::String(w)) if w == "na" => InputOrders::SameAsNa,
            Some(value) => {
                let orders = OneOrMany::<usize>::deserialize(value)
                    .map_err(|e| D::Error::custom(format!("nb: {e}; or \"na\"")))?
                    .values();
                if orders.is_empty() {
                    return Err(D::Error::custom("nb: an empty list"));
                }
                InputOrders::Given(orders)
            }
        };
        let varying = match raw.varying {
            None => VaryingSets::Given(vec![Vec::new()]),
            Some(toml::Value::String(w)) if w == "search" => VaryingSets::Search,
            Some(toml::Value::String(w)) if w == "all" => VaryingSets::AllFree,
            // `[]`: no coefficient varies.
            Some(toml::Value::Array(items)) if items.is_empty() => {
                VaryingSets::Given(vec![Vec::new()])
            }
            Some(toml::Value::Array(items)) if items.iter().all(|v| v.is_array()) => {
                let sets = items
                    .into_iter()
                    .map(Vec::<String>::deserialize)
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(|e| D::Error::custom(format!("varying: {e}")))?;
                VaryingSets::Given(sets)
            }
            Some(value) => {
                let set = Vec::<String>::deserialize(value).map_err(|_| {
                    D::Error::custom(
                        "varying: expected a list of coefficients ([\"a0\"]), a list of such lists, \"search\" or \"all\"",
                    )
                })?;
                VaryingSets::Given(vec![set])
            }
        };
        let fixed = match raw.fixed {
            None => vec![None],
            Some(list) if list.values().is_empty() => {
                return Err(D::Error::custom("fixed: an empty list"));
            }
            Some(list) => list.values().into_iter().map(Some).collect(),
        };
        for name in raw.expect.keys() {
            ltvid_estimator::Coefficient::try_from(name.as_str())
                .map_err(|e| D::Error::custom(format!("expect: {e}")))?;
        }
        Ok(Self {
            na,
            nb,
            fixed,
            varying,
            expect: raw.expect,
            static_map: match raw.static_map.as_deref() {
                None => None,
                Some("estimate") => Some(StaticMapSource::Estimate),
                Some("") => {
                    return Err(D::Error::custom(
                        "static_map: \"estimate\" or the path of a CSV, not an empty string",
                    ));
                }
                Some(path) => Some(StaticMapSource::Table(path.into())),
            },
        })
    }
}

/// `input_intersample`: `band_limited` (default), `zoh`, or `auto` (both tried).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IntersampleSetting {
    /// This behaviour.
    Given(Intersample),
    /// Band-limited and held: the criterion decides.
    Auto,
}

impl Default for IntersampleSetting {
    fn default() -> Self {
        IntersampleSetting::Given(Intersample::BandLimited)
    }
}

impl IntersampleSetting {
    pub(crate) fn candidates(self) -> Vec<Intersample> {
        match self {
            IntersampleSetting::Given(i) => vec![i],
            IntersampleSetting::Auto => vec![Intersample::BandLimited, Intersample::Zoh],
        }
    }
}

impl<'de> Deserialize<'de> for IntersampleSetting {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let word = String::deserialize(deserializer)?;
        match word.as_str() {
            "auto" => Ok(IntersampleSetting::Auto),
            "band_limited" => Ok(IntersampleSetting::Given(Intersample::BandLimited)),
            "zoh" => Ok(IntersampleSetting::Given(Intersample::Zoh)),
            other => Err(D::Error::custom(format!(
                "expected \"band_limited\", \"zoh\" or \"auto\", got \"{other}\""
            ))),
        }
    }
}

impl ModelCandidates {
    /// True when every key holds one value (no search).
    pub fn is_single(&self) -> bool {
        self.na.len() == 1
            && matches!(&self.nb, InputOrders::Given(v) if v.len() == 1)
            && self.fixed.len() == 1
            && matches!(&self.varying, VaryingSets::Given(v) if v.len() == 1)
    }

    /// One structure: one value per key, `varying = "all"` included (which
    /// [`Self::is_single`] leaves to the search's expansion).
    pub fn is_one_structure(&self) -> bool {
        self.na.len() == 1
            && matches!(&self.nb, InputOrders::Given(v) if v.len() == 1)
            && self.fixed.len() == 1
            && match &self.varying {
                VaryingSets::Given(v) => v.len() == 1,
                VaryingSets::AllFree => true,
                VaryingSets::Search => false,
            }
    }

    /// The first candidate as written (the only one when [`Self::is_single`]).
    pub fn first(&self) -> (usize, usize, Option<String>, Vec<String>) {
        let na = self.na[0];
        let nb = match &self.nb {
            InputOrders::Given(v) => v[0],
            InputOrders::SameAsNa => na,
        };
        let fixed = self.fixed[0]
            .as_ref()
            .map(|f| f.replace("a<na>", &Coefficient::a(na).to_string()));
        let varying = match &self.varying {
            VaryingSets::Given(v) => v[0].clone(),
            // The search's first subset is the empty one.
            VaryingSets::Search => Vec::new(),
            // Every coefficient but the fixed one (as the search's `expand` gives it).
            VaryingSets::AllFree => {
                free_coefficients(na, nb, &fixed_or_default(na, nb, fixed.as_deref()))
            }
        };
        (na, nb, fixed, varying)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bad_key_names_the_key_and_what_it_takes() {
        let err = |text: &str| {
            toml::from_str::<ModelCandidates>(text)
                .unwrap_err()
                .to_string()
        };
        assert!(
            err("na = \"two\"").contains("invalid type: string \"two\""),
            "{}",
            err("na = \"two\"")
        );
        assert!(
            err("nb = \"many\"").contains("nb: "),
            "{}",
            err("nb = \"many\"")
        );
        assert!(err("varying = 3").contains("varying: expected a list of coefficients"));
        assert!(err("varying = \"some\"").contains("\"search\" or \"all\""));
        assert!(err("fixed = []").contains("fixed: an empty list"));
        let empty = toml::from_str::<ModelCandidates>("varying = []").unwrap();
        assert!(empty.is_single());
    }

    /// `varying = "all"` with one value per key is one structure in which every
    /// coefficient but the fixed one varies (it once gave no varying coefficient at all:
    /// an LTI fit, silently).
    #[test]
    fn varying_all_with_one_structure_lets_every_free_coefficient_vary() {
        let first = |text: &str| toml::from_str::<ModelCandidates>(text).unwrap().first();
        let names = |v: &[&str]| v.iter().map(|c| c.to_string()).collect::<Vec<_>>();
        // The default normalisation of nb >= 1 is the leading a<na>.
        assert_eq!(
            first("na = 2\nnb = 1\nvarying = \"all\""),
            (2, 1, None, names(&["a0", "a1", "b0", "b1"]))
        );
        assert_eq!(
            first("na = 2\nnb = 1\nfixed = \"b0\"\nvarying = \"all\"").3,
            names(&["a0", "a1", "a2", "b1"])
        );
        assert_eq!(
            first("na = 3\nnb = \"na\"\nfixed = \"a<na>\"\nvarying = \"all\"").3,
            names(&["a0", "a1", "a2", "b0", "b1", "b2", "b3"])
        );
    }
}
