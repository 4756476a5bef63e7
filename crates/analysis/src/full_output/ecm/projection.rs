//! The variable-projection problem of the equivalent-circuit fit ([`super`]): the
//! Levenberg-Marquardt crate's residuals and Jacobian over the `ln tau` polynomials.

use levenberg_marquardt::LeastSquaresProblem;
use nalgebra::{DMatrix, DVector, Dyn, Owned};
use rayon::prelude::*;

use super::Record;

/// The variable-projection problem (Golub and Pereyra 1973): the parameters are the
/// `ln tau` polynomials `s`; for each `s` the linear ones are the penalised least squares
/// `c(s) = (X'X + lambda P)^-1 X'v`, and the residuals `[X c - v; sqrt(lambda) D c; b(s)]`,
/// `b` the barrier that keeps each `tau_k(p)` in the range a record can tell apart
/// ([`Record::time_constant_bounds`]) at the ends and the centre of `p`'s range. The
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
        let system = gram(&x) + &self.penalty * self.lambda;
        let c = system.cholesky()?.solve(&x.tr_mul(&v));
        let fitted = &x * &c - v;
        let root = self.lambda.sqrt();
        let rows = record.settings.knots - 2;
        let penalty = (0..rows).map(|j| root * (c[j] - 2.0 * c[j + 1] + c[j + 2]));
        let barrier = barrier(record, s);
        let residuals = DVector::from_iterator(
            fitted.len() + rows + barrier.len(),
            fitted.iter().copied().chain(penalty).chain(barrier),
        );
        residuals
            .iter()
            .all(|r| r.is_finite())
            .then_some((c, residuals))
    }
}

/// `x' x` by faer's blocked product on the lower triangle, mirrored (the tall design's
/// Gram is most of a fit's time: nalgebra's product took 64 % of the measured cell's run).
fn gram(x: &DMatrix<f64>) -> DMatrix<f64> {
    use faer::linalg::matmul::triangular::{BlockStructure, matmul};
    let (rows, cols) = x.shape();
    let view = faer::MatRef::from_column_major_slice(x.as_slice(), rows, cols);
    let mut out = faer::Mat::<f64>::zeros(cols, cols);
    matmul(
        out.as_mut(),
        BlockStructure::TriangularLower,
        faer::Accum::Replace,
        view.transpose(),
        BlockStructure::Rectangular,
        view,
        BlockStructure::Rectangular,
        1.0,
        faer::Par::Seq,
    );
    DMatrix::from_fn(
        cols,
        cols,
        |i, j| if i >= j { out[(i, j)] } else { out[(j, i)] },
    )
}

/// A stage whose `tau` leaves the range a record can tell apart is not a stage: below a
/// few samples it is part of `R0`, beyond a share of the record part of the OCV's slope
/// (measured on US06: without the barrier the third stage went to 3e11 s or 0.7 s, and
/// the held-out error moved between 5.6 and 10.9 mV with the delay's fourth decimal).
/// Each stage's `ln tau` at `q = -1, 0, 1` beyond the bounds costs `BARRIER_V sqrt(N)` per
/// unit: as much as `BARRIER_V` of RMS voltage error over the record.
const BARRIER_V: f64 = 1e-3;

/// The barrier's residuals (zero inside the bounds).
fn barrier(record: &Record, s: &[f64]) -> Vec<f64> {
    let (low, high) = record.time_constant_bounds();
    let (low, high) = (low.ln(), high.ln());
    let terms = record.tau_terms();
    let weight = BARRIER_V * (record.i.len() as f64).sqrt();
    let mut out = Vec::with_capacity(record.settings.stages * 6);
    for stage in 0..record.settings.stages {
        for q in [-1.0, 0.0, 1.0] {
            let features = record.features((q, 0.0));
            let log_tau: f64 = (0..terms).map(|t| s[stage * terms + t] * features[t]).sum();
            out.push(weight * (log_tau - high).max(0.0));
            out.push(weight * (low - log_tau).max(0.0));
        }
    }
    out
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
