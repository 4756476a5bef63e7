//! The frozen polynomials `A(s) = sum a_n s^n`, `B(s) = sum b_m s^m` of an LPV model
//! ([`super`]) at many scheduling points: each varying coefficient's fit built
//! and checked once ([`FrozenPolynomials`]), where [`LpvModel::polynomials_at`] builds them
//! at every call. The whole output simulates a record of 10^5 samples once per one-sigma
//! direction of each coefficient's weights; its coefficients along the record are
//! [`FrozenPolynomials::trajectories`], each direction's moving one coefficient alone.
//! Every value is `LpvFit::eval_at`'s arithmetic, so the same to the bit as
//! `polynomials_at`.

use ltvid_analysis::LpvFit;

use super::LpvModel;
use crate::pipeline::PipelineError;

/// A scheduling point: `p` and the second variable's `q`, when the model has one.
pub type Point = (f64, Option<f64>);

/// `(a, b)`: each coefficient's value at each point, `a[n][k]`, `b[m][k]`.
pub type Trajectories = (Vec<Vec<f64>>, Vec<Vec<f64>>);

/// Where a coefficient goes in `(A, B)`: the denominator's (`a`) or the numerator's (`b`)
/// slot of its order; `None` beyond the model's orders (ignored, as
/// [`LpvModel::polynomials_at`] always did).
type Slot = Option<(bool, usize)>;

/// An LPV model's frozen polynomials, its fits checked once (module docs).
pub struct FrozenPolynomials {
    orders: [usize; 2],
    /// The constants: their slots and values.
    constants: Vec<(Slot, f64)>,
    /// The varying coefficients, in the model's order: their slots and fits.
    varying: Vec<(Slot, LpvFit)>,
}

impl FrozenPolynomials {
    /// `model`'s polynomials. Errors: a coefficient name that is not `a<n>` or `b<m>`, a
    /// varying coefficient whose basis does not check.
    pub fn of(model: &LpvModel) -> Result<Self, PipelineError> {
        let [na, nb] = model.orders;
        let slot = |name: &str| -> Result<Slot, PipelineError> {
            let order: usize = name.get(1..).and_then(|o| o.parse().ok()).ok_or_else(|| {
                PipelineError::Config(format!("LPV model: coefficient name {name:?}"))
            })?;
            let denominator = name.starts_with('a');
            let highest = if denominator { na } else { nb };
            Ok((order <= highest).then_some((denominator, order)))
        };
        let constants = model
            .constants
            .iter()
            .map(|c| Ok((slot(&c.name)?, c.value)))
            .collect::<Result<_, PipelineError>>()?;
        let varying = model
            .varying
            .iter()
            .map(|v| {
                let fit = v.fit().map_err(|why| {
                    PipelineError::Config(format!("LPV model, varying {}: {why}", v.name))
                })?;
                Ok((slot(&v.name)?, fit))
            })
            .collect::<Result<_, PipelineError>>()?;
        Ok(Self {
            orders: model.orders,
            constants,
            varying,
        })
    }

    /// `(A, B)`'s ascending coefficients at `point` (extrapolated as the bases are): the
    /// constants, then the varying coefficients, a later one of a slot replacing an
    /// earlier.
    pub fn at(&self, point: Point) -> (Vec<f64>, Vec<f64>) {
        let [na, nb] = self.orders;
        let (mut a, mut b) = (vec![0.0; na + 1], vec![0.0; nb + 1]);
        let mut put = |slot: Slot, value: f64| match slot {
            Some((true, order)) => a[order] = value,
            Some((false, order)) => b[order] = value,
            None => {}
        };
        for (slot, value) in &self.constants {
            put(*slot, *value);
        }
        for (slot, fit) in &self.varying {
            put(*slot, fit.eval_at(point.0, point.1));
        }
        (a, b)
    }

    /// The coefficients at each of `points` ([`Self::at`] at each), with what gives them
    /// with a direction added to one varying coefficient's weights: each point's basis
    /// functions, read once for all directions.
    pub fn trajectories(&self, points: &[Point]) -> TrajectoriesAlong {
        let [na, nb] = self.orders;
        let rows = |order: usize| vec![vec![0.0; points.len()]; order + 1];
        let mut base = (rows(na), rows(nb));
        for (k, point) in points.iter().enumerate() {
            let (a, b) = self.at(*point);
            a.iter().enumerate().for_each(|(n, v)| base.0[n][k] = *v);
            b.iter().enumerate().for_each(|(m, v)| base.1[m][k] = *v);
        }
        let varying = self
            .varying
            .iter()
            .enumerate()
            .map(|(index, (slot, fit))| {
                // A slot that a later coefficient fills again does not move with this one.
                let replaced = self.varying[index + 1..]
                    .iter()
                    .any(|(later, _)| later == slot);
                Moving {
                    slot: slot.filter(|_| !replaced),
                    weights: fit.coefficients.clone(),
                    features: points
                        .iter()
                        .flat_map(|p| fit.features_at(p.0, p.1))
                        .collect(),
                }
            })
            .collect();
        TrajectoriesAlong { base, varying }
    }
}

/// One varying coefficient along the points: its slot (`None` when it moves nothing), its
/// weights and its basis functions at each point.
struct Moving {
    slot: Slot,
    weights: Vec<f64>,
    /// The basis functions at each point, point after point (as many a point as weights).
    features: Vec<f64>,
}

/// The coefficients along a set of points, and each varying coefficient's basis functions
/// there ([`FrozenPolynomials::trajectories`]).
pub struct TrajectoriesAlong {
    base: Trajectories,
    varying: Vec<Moving>,
}

impl TrajectoriesAlong {
    /// The coefficients at each point.
    pub fn base(&self) -> &Trajectories {
        &self.base
    }

    /// The coefficients at each point with `direction` added to varying coefficient
    /// `index`'s weights: its slot moves, the others are the base's.
    pub fn shifted(&self, index: usize, direction: &[f64]) -> Trajectories {
        let mut out = self.base.clone();
        let moving = &self.varying[index];
        let Some((denominator, order)) = moving.slot else {
            return out;
        };
        let mut weights = moving.weights.clone();
        weights.iter_mut().zip(direction).for_each(|(w, d)| *w += d);
        let row = if denominator {
            &mut out.0[order]
        } else {
            &mut out.1[order]
        };
        let functions = moving.weights.len().max(1);
        for (value, features) in row.iter_mut().zip(moving.features.chunks(functions)) {
            *value = features.iter().zip(&weights).map(|(f, c)| f * c).sum();
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::analyse::lpv_model::{
        ConstantCoefficient, LPV_FORMAT, VaryingCoefficient,
    };

    fn polynomial(name: &str, weights: Vec<f64>) -> VaryingCoefficient {
        let n = weights.len();
        VaryingCoefficient {
            name: name.into(),
            basis: "polynomial".into(),
            order: n - 1,
            centre: Some(0.5),
            half_range: Some(0.4),
            weights,
            covariance: vec![vec![0.0; n]; n],
            residual_rms: 0.0,
            second: None,
        }
    }

    /// A cell-like model: `a1` fixed, `a0`, `b0`, `b1` polynomials in the state of charge.
    fn model() -> LpvModel {
        LpvModel {
            format: LPV_FORMAT.into(),
            experiment: "a test".into(),
            scheduling: "column soc".into(),
            scheduling_kind: "linear".into(),
            range: [0.1, 0.9],
            second_scheduling: None,
            orders: [1, 1],
            fixed: "a1".into(),
            constants: vec![ConstantCoefficient {
                name: "a1".into(),
                value: 1.0,
                std: 0.0,
            }],
            varying: vec![
                polynomial("a0", vec![0.03, -0.01, 0.004]),
                polynomial("b0", vec![-0.002, 0.0007, 0.0003, -0.0001]),
                polynomial("b1", vec![-0.02, 0.003]),
            ],
            delay_s: None,
            static_map: None,
            ecm: None,
            scheduling_std: None,
        }
    }

    /// `(A, B)` by each coefficient's own fit, through `coefficients_at`: the oracle.
    fn by_coefficients(model: &LpvModel, point: Point) -> (Vec<f64>, Vec<f64>) {
        let (mut a, mut b) = (vec![0.0; 2], vec![0.0; 2]);
        for (name, value, _) in model.coefficients_at(point, true).unwrap() {
            let order: usize = name[1..].parse().unwrap();
            match name.starts_with('a') {
                true => a[order] = value,
                false => b[order] = value,
            }
        }
        (a, b)
    }

    fn bits(x: &[f64]) -> Vec<u64> {
        x.iter().map(|v| v.to_bits()).collect()
    }

    /// The polynomials at points in and beyond the range, and along them with a direction
    /// added to each varying coefficient's weights, are each coefficient's own fit's to
    /// the bit.
    #[test]
    fn the_polynomials_and_their_shifts_are_each_coefficients_fits() {
        let model = model();
        let frozen = FrozenPolynomials::of(&model).unwrap();
        let points: Vec<Point> = (0..41).map(|k| (0.02 * k as f64 + 0.05, None)).collect();
        let along = frozen.trajectories(&points);
        for (k, point) in points.iter().enumerate() {
            let (a, b) = frozen.at(*point);
            let (a_oracle, b_oracle) = by_coefficients(&model, *point);
            assert_eq!(bits(&a), bits(&a_oracle), "A at {point:?}");
            assert_eq!(bits(&b), bits(&b_oracle), "B at {point:?}");
            assert_eq!(along.base().0[0][k].to_bits(), a[0].to_bits());
            assert_eq!(along.base().1[1][k].to_bits(), b[1].to_bits());
        }
        for index in 0..model.varying.len() {
            let direction: Vec<f64> = (0..model.varying[index].weights.len())
                .map(|j| 1e-3 * (j as f64 + 1.0) * if j % 2 == 0 { 1.0 } else { -1.0 })
                .collect();
            let mut moved = model.clone();
            moved.varying[index]
                .weights
                .iter_mut()
                .zip(&direction)
                .for_each(|(w, d)| *w += d);
            let shifted = along.shifted(index, &direction);
            for (k, point) in points.iter().enumerate() {
                let (a, b) = by_coefficients(&moved, *point);
                for n in 0..2 {
                    assert_eq!(shifted.0[n][k].to_bits(), a[n].to_bits(), "a{n}, {index}");
                    assert_eq!(shifted.1[n][k].to_bits(), b[n].to_bits(), "b{n}, {index}");
                }
            }
        }
    }

    /// A name that is no coefficient's is refused by name.
    #[test]
    fn a_coefficient_name_that_is_none_is_refused() {
        let mut model = model();
        model.constants[0].name = "a".into();
        let error = FrozenPolynomials::of(&model).err().unwrap().to_string();
        assert!(error.contains("coefficient name"), "{error}");
    }
}
