//! A second scheduling variable's terms in an LPV fit (`super`'s module docs).

/// A second scheduling variable's part of an LPV fit (module docs): powers `z^j`,
/// `j = 1..=degree` (added) or `j = 0..=degree` times each function of `p` (tensor), with
/// `z = (q - centre) / half_range`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SecondBasis {
    /// Centre of the normalisation of `q`.
    pub centre: f64,
    /// Half range of that normalisation.
    pub half_range: f64,
    /// The highest power of `z` (at least 1).
    pub degree: usize,
    /// Products with every function of `p` (`true`) or added powers (`false`).
    pub tensor: bool,
}

impl SecondBasis {
    /// The basis of `q`'s powers up to `degree`, normalised to the range of `q`.
    pub fn over(q: &[f64], degree: usize, tensor: bool) -> Self {
        let (centre, half_range) = super::normalisation(q);
        Self {
            centre,
            half_range,
            degree,
            tensor,
        }
    }

    /// Functions of a fit whose basis in `p` has `first` of them.
    pub fn functions(&self, first: usize) -> usize {
        if self.tensor {
            first * (self.degree + 1)
        } else {
            first + self.degree
        }
    }

    /// The features at `q` (`None`: at the centre) given those of `p`.
    pub(super) fn extend(&self, first: Vec<f64>, q: Option<f64>) -> Vec<f64> {
        let z = q.map_or(0.0, |q| (q - self.centre) / self.half_range);
        let powers = (0..=self.degree).map(|j| z.powi(j as i32));
        if self.tensor {
            let powers: Vec<f64> = powers.collect();
            first
                .iter()
                .flat_map(|f| powers.iter().map(move |w| f * w))
                .collect()
        } else {
            first.into_iter().chain(powers.skip(1)).collect()
        }
    }
}

/// Which second bases [`super::fit_with_second`] chooses among.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SecondBases {
    /// Added powers only.
    Additive,
    /// Tensor products only.
    Tensor,
    /// Both, the criterion choosing.
    Either,
}

/// `None` (of `p` alone), then every second basis over `q` up to `max_degree` of `bases`.
pub(super) fn second_bases(
    q: &[f64],
    max_degree: usize,
    bases: SecondBases,
) -> Vec<Option<SecondBasis>> {
    let tensors: &[bool] = match bases {
        SecondBases::Additive => &[false],
        SecondBases::Tensor => &[true],
        SecondBases::Either => &[false, true],
    };
    let mut seconds = vec![None];
    if !q.is_empty() {
        for degree in 1..=max_degree {
            for tensor in tensors {
                seconds.push(Some(SecondBasis::over(q, degree, *tensor)));
            }
        }
    }
    seconds
}

#[cfg(test)]
mod tests {
    use super::super::{fit_polynomial, fit_with_second};
    use super::SecondBases;

    #[test]
    fn a_second_variable_is_found_added_or_as_a_product() {
        // p and q correlated as a state of charge and a temperature in one discharge.
        let p: Vec<f64> = (0..1500).map(|i| 0.9 - 0.7 * i as f64 / 1500.0).collect();
        let q: Vec<f64> = (0..1500)
            .map(|i| 25.0 + 4.0 * (i as f64 / 1500.0).sqrt() + 0.5 * (i as f64 / 40.0).sin())
            .collect();
        let added = |p: f64, q: f64| 0.02 + 0.01 * p - 0.0008 * (q - 27.0);
        let a: Vec<f64> = p.iter().zip(&q).map(|(p, q)| added(*p, *q)).collect();
        let fit = fit_with_second((&p, &q), &a, (false, SecondBases::Either), (4, 2)).unwrap();
        let second = fit.second.expect("a second variable");
        assert!(!second.tensor, "{second:?}");
        assert_eq!((fit.order, second.degree), (1, 1));
        assert!((fit.eval_at(0.5, Some(28.0)) - added(0.5, 28.0)).abs() < 1e-12);
        // Without q, the fit of p alone cannot follow it.
        let alone = fit_polynomial(&p, &a, 4).unwrap();
        assert!(alone.residual_rms > 1e3 * fit.residual_rms.max(1e-15));
        // A product of the two is taken as one.
        let product = |p: f64, q: f64| (1.0 + p) * (1.0 + 0.05 * (q - 27.0));
        let a: Vec<f64> = p.iter().zip(&q).map(|(p, q)| product(*p, *q)).collect();
        let fit = fit_with_second((&p, &q), &a, (false, SecondBases::Either), (4, 2)).unwrap();
        assert!(fit.second.unwrap().tensor);
        let added = fit_with_second((&p, &q), &a, (false, SecondBases::Additive), (4, 2));
        assert!(!added.unwrap().second.unwrap().tensor);
        assert!((fit.eval_at(0.3, Some(26.0)) - product(0.3, 26.0)).abs() < 1e-10);
        // The projection of a two-variable fit reproduces its weights.
        let projection = fit.projection_at(&p, Some(&q)).unwrap();
        for (row, c) in projection.iter().zip(&fit.coefficients) {
            let weight: f64 = row.iter().zip(&a).map(|(w, v)| w * v).sum();
            assert!(
                (weight - c).abs() < 1e-8 * (1.0 + c.abs()),
                "{weight} against {c}"
            );
        }
        // A q that does not matter is left out.
        let a: Vec<f64> = p.iter().map(|p| 1.0 + p * p).collect();
        assert!(
            fit_with_second((&p, &q), &a, (false, SecondBases::Either), (4, 2))
                .unwrap()
                .second
                .is_none()
        );
        assert!(fit_with_second((&p, &q[..10]), &a, (false, SecondBases::Either), (4, 2)).is_err());
    }
}
