//! The variable-projection problem of the equivalent-circuit fit ([`super`]): the
//! Levenberg-Marquardt crate's residuals and Jacobian over the `ln tau` polynomials.

use levenberg_marquardt::LeastSquaresProblem;
use nalgebra::{DMatrix, DVector, Dyn, Owned};
use rayon::prelude::*;

use super::Record;

/// The variable-projection problem (Golub and Pereyra 1973): the parameters are the
/// `ln tau` polynomials `s`; for each `s` the linear ones are the penalised least squares
/// `c(s) = (X'X + lambda P)^-1 X'v`, and the residuals `[X c - v; sqrt(lambda) D c]`. The
/// Jacobian is by forward differences (a few nonlinear parameters).
pub(super) struct Problem<'a> {
    pub(super) record: &'a Record<'a>,
    pub(super) penalty: DMatrix<f64>,
    pub(super) lambda: f64,
    pub(super) s: DVector<f64>,
}

impl Problem<'_> {
    /// `c(s)` and the residuals, `None` when singular or not finite.
    pub(super) fn solve(&self, s: &[f64]) -> Option<(DVector<f64>, DVector<f64>)> {
        let record = self.record;
        let x = record.design(s);
        let v = DVector::from_column_slice(record.v);
        let system = x.tr_mul(&x) + &self.penalty * self.lambda;
        let c = system.cholesky()?.solve(&x.tr_mul(&v));
        let fitted = &x * &c - v;
        let root = self.lambda.sqrt();
        let rows = record.settings.knots - 2;
        let penalty = (0..rows).map(|j| root * (c[j] - 2.0 * c[j + 1] + c[j + 2]));
        let residuals =
            DVector::from_iterator(fitted.len() + rows, fitted.iter().copied().chain(penalty));
        residuals
            .iter()
            .all(|r| r.is_finite())
            .then_some((c, residuals))
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.s.copy_from(x);
    }

    fn params(&self) -> DVector<f64> {
        self.s.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        self.solve(self.s.as_slice()).map(|(_, r)| r)
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let (_, base) = self.solve(self.s.as_slice())?;
        // Forward differences, the columns side by side.
        let columns: Vec<Option<DVector<f64>>> = (0..self.s.len())
            .into_par_iter()
            .map(|column| {
                let step = 1e-6 * (1.0 + self.s[column].abs());
                let mut moved = self.s.clone();
                moved[column] += step;
                let (_, r) = self.solve(moved.as_slice())?;
                Some((r - &base) / step)
            })
            .collect();
        let mut jacobian = DMatrix::zeros(base.len(), self.s.len());
        for (column, values) in columns.into_iter().enumerate() {
            jacobian.set_column(column, &values?);
        }
        Some(jacobian)
    }
}
