//! The candidate structures of a `[model]` search: every combination of the listed
//! orders, normalisations, varying sets and intersample behaviours (`expand`), or, beyond
//! [`MAX_CANDIDATES`], the starts of the stepwise search (`stepwise_starts`) and the search
//! itself (`stepwise`); `docs/experiment.md`, "Choosing the structure".

use ltvid_estimator::{Coefficient, Intersample};

use crate::pipeline::config::structure::{
    InputOrders, IntersampleSetting, MAX_CANDIDATES, ModelCandidates, Structure, VaryingSets,
    free_coefficients,
};

/// Every subset of `free`, the empty set first, smaller sets before larger ones.
fn subsets(free: &[String]) -> Vec<Vec<String>> {
    let mut out: Vec<Vec<String>> = (0..1usize << free.len())
        .map(|mask| {
            free.iter()
                .enumerate()
                .filter(|(i, _)| mask >> i & 1 == 1)
                .map(|(_, c)| c.clone())
                .collect()
        })
        .collect();
    out.sort_by_key(|set| set.len());
    out
}

/// The orders and normalisations of `model` with their free coefficients (the varying set
/// empty, band-limited): a normalisation an order lacks (`b1` with `nb = 0`) is skipped.
fn bases(model: &ModelCandidates) -> Vec<(Structure, Vec<String>)> {
    let mut out = Vec::new();
    for &na in &model.na {
        let nbs = match &model.nb {
            InputOrders::Given(v) => v.clone(),
            InputOrders::SameAsNa => vec![na],
        };
        for nb in nbs {
            for fixed in &model.fixed {
                let structure = Structure {
                    na,
                    nb,
                    fixed: fixed
                        .as_ref()
                        .map(|f| f.replace("a<na>", &Coefficient::a(na).to_string())),
                    varying: Vec::new(),
                    intersample: Intersample::BandLimited,
                };
                let fixed_name = structure.fixed_name();
                if Coefficient::all(na, nb).any(|c| c.to_string() == fixed_name) {
                    out.push((structure, free_coefficients(na, nb, &fixed_name)));
                }
            }
        }
    }
    out
}

/// `varying = "search"`, for when [`expand`] gives more subsets than [`MAX_CANDIDATES`]:
/// the starting structures of a stepwise search, each with the free coefficients it may let
/// vary (every order, normalisation and intersample, the varying set empty). `None` for
/// listed sets, or when no order has the normalisation.
pub fn stepwise_starts(
    model: &ModelCandidates,
    intersample: IntersampleSetting,
) -> Option<Vec<(Structure, Vec<String>)>> {
    if model.varying != VaryingSets::Search {
        return None;
    }
    let starts: Vec<_> = bases(model)
        .into_iter()
        .flat_map(|(structure, free)| {
            intersample
                .candidates()
                .into_iter()
                .map(move |intersample| {
                    (
                        Structure {
                            intersample,
                            ..structure.clone()
                        },
                        free.clone(),
                    )
                })
        })
        .collect();
    (!starts.is_empty()).then_some(starts)
}

/// The candidate structures, in the order written (orders, then normalisations, then
/// varying sets, then intersample). One value per key is one structure, passed on as
/// written (the estimator checks it). Errors: more than [`MAX_CANDIDATES`], or no
/// candidate left (every normalisation or varying set names a coefficient the orders lack).
pub fn expand(
    model: &ModelCandidates,
    intersample: IntersampleSetting,
) -> Result<Vec<Structure>, String> {
    if model.is_single() {
        let (na, nb, fixed, varying) = model.first();
        return Ok(intersample
            .candidates()
            .into_iter()
            .map(|intersample| Structure {
                na,
                nb,
                fixed: fixed.clone(),
                varying: varying.clone(),
                intersample,
            })
            .collect());
    }
    let mut out = Vec::new();
    for (structure, free) in bases(model) {
        let fixed_name = structure.fixed_name();
        let sets = match &model.varying {
            VaryingSets::Given(sets) => sets.clone(),
            VaryingSets::Search => subsets(&free),
            VaryingSets::AllFree => vec![free.clone()],
        };
        for set in sets {
            if set.contains(&fixed_name) || set.iter().any(|c| !free.contains(c)) {
                continue;
            }
            for &intersample in &intersample.candidates() {
                out.push(Structure {
                    varying: set.clone(),
                    intersample,
                    ..structure.clone()
                });
                if out.len() > MAX_CANDIDATES {
                    return Err(format!(
                        "[model] gives more than {MAX_CANDIDATES} candidate structures; list fewer orders, normalisations or varying sets (varying = \"search\" tries every subset of the free coefficients, and goes stepwise beyond {MAX_CANDIDATES})"
                    ));
                }
            }
        }
    }
    if out.is_empty() {
        return Err(
            "[model] gives no candidate structure: every fixed coefficient or varying set names a coefficient the orders lack, or a varying set holds the fixed coefficient".into(),
        );
    }
    Ok(out)
}

/// The forward stepwise search over the varying sets (`varying = "search"` beyond
/// [`crate::pipeline::config::structure::MAX_CANDIDATES`] subsets): from each start (an order, normalisation
/// and intersample with nothing varying), the free coefficient whose variation lowers the
/// criterion most is added while it lowers it by more than `margin` (the search's
/// `UNDECIDED_MARGIN`); then each start with every free coefficient varying. `score_all`
/// scores a list of structures (one result each, in order), `criterion` reads a result's
/// criterion (`None`: it failed). Every result is returned, in the order scored.
pub(crate) fn stepwise<T>(
    starts: &[(Structure, Vec<String>)],
    score_all: &dyn Fn(&[Structure]) -> Vec<T>,
    criterion: &dyn Fn(&T) -> Option<f64>,
    margin: f64,
) -> Vec<T> {
    let (mut all, mut tried) = (Vec::new(), Vec::new());
    let first: Vec<Structure> = starts.iter().map(|(s, _)| s.clone()).collect();
    let scored = score_all(&first);
    for (((_, free), structure), start) in starts.iter().zip(first).zip(scored) {
        let mut current = criterion(&start).map(|c| (structure.clone(), c));
        tried.push(structure);
        all.push(start);
        while let Some((best, best_criterion)) = current.take() {
            let additions: Vec<Structure> = free
                .iter()
                .filter(|c| !best.varying.contains(c))
                .map(|c| {
                    let mut varying = best.varying.clone();
                    varying.push(c.clone());
                    varying.sort();
                    Structure {
                        varying,
                        ..best.clone()
                    }
                })
                .collect();
            let step = score_all(&additions);
            current = additions
                .iter()
                .zip(&step)
                .filter_map(|(s, result)| criterion(result).map(|c| (s, c)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .filter(|(_, c)| *c < best_criterion - margin)
                .map(|(s, c)| (s.clone(), c));
            tried.extend(additions);
            all.extend(step);
        }
    }
    // Every free coefficient varying, from each start, when the steps did not get there: a
    // greedy path stops where adding one coefficient does not pay, adding several may.
    let full: Vec<Structure> = starts
        .iter()
        .map(|(s, free)| {
            let mut varying = free.clone();
            varying.sort();
            Structure {
                varying,
                ..s.clone()
            }
        })
        .filter(|s| !tried.contains(s))
        .collect();
    all.extend(score_all(&full));
    all
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> ModelCandidates {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn a_single_structure_is_one_candidate() {
        let model = parse("na = 2\nvarying = [\"a0\"]\n");
        let all = expand(&model, IntersampleSetting::default()).unwrap();
        assert_eq!(all.len(), 1);
        assert_eq!(
            all[0].label(),
            "na=2 nb=0 fixed=b0 varying={a0} band_limited"
        );
    }

    #[test]
    fn lists_and_search_multiply_out() {
        // nb = na: na = 1 has 3 free coefficients (8 subsets), na = 2 has 5 (32), each for
        // two fixed choices: 80, over the limit.
        let model =
            parse("na = [1, 2]\nnb = \"na\"\nfixed = [\"a<na>\", \"b0\"]\nvarying = \"search\"\n");
        let all = expand(&model, IntersampleSetting::Given(Intersample::BandLimited));
        assert!(all.unwrap_err().contains("more than 64"));
        let model = parse("na = [1, 2]\nfixed = [\"a<na>\", \"b0\"]\nvarying = \"search\"\n");
        let all = expand(&model, IntersampleSetting::Auto).unwrap();
        // na = 1 (a0, a1, b0): 2 free -> 4 subsets per fixed coefficient; na = 2 (a0, a1,
        // a2, b0): 3 free -> 8; two fixed choices each, two intersamples.
        assert_eq!(all.len(), (2 * 4 + 2 * 8) * 2);
        assert!(all.iter().all(|s| !s.varying.contains(&s.fixed_name())));
        assert_eq!(all[0].label(), "na=1 nb=0 fixed=a1 varying={} band_limited");
        assert_eq!(all[1].label(), "na=1 nb=0 fixed=a1 varying={} zoh");
    }

    #[test]
    fn a_search_without_a_usable_candidate_is_refused() {
        let model = parse("na = [1, 2]\nfixed = \"b1\"\n");
        assert!(
            expand(&model, IntersampleSetting::default())
                .unwrap_err()
                .contains("no candidate")
        );
    }

    #[test]
    fn a_search_beyond_the_limit_starts_stepwise_from_every_order() {
        let model = parse("na = [1, 2, 3]\nnb = [0, 1]\nvarying = \"search\"\n");
        assert!(expand(&model, IntersampleSetting::default()).is_err());
        let starts = stepwise_starts(&model, IntersampleSetting::Auto).unwrap();
        assert_eq!(starts.len(), 6 * 2);
        let (first, free) = &starts[0];
        assert_eq!(first.label(), "na=1 nb=0 fixed=b0 varying={} band_limited");
        assert_eq!(free, &["a0", "a1"]);
        // Lists of sets never go stepwise: they are the user's candidates.
        let listed = parse("na = [1, 2, 3]\nvarying = [[], [\"a0\"]]\n");
        assert!(stepwise_starts(&listed, IntersampleSetting::default()).is_none());
    }
}
