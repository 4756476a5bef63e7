//! The variable-projection problem of the equivalent-circuit fit ([`super`]): the
//! Levenberg-Marquardt crate's residuals and Jacobian over the `ln tau` polynomials.

use std::cell::RefCell;

use levenberg_marquardt::LeastSquaresProblem;
use nalgebra::{Cholesky, DMatrix, DVector, Dyn, Owned};

use super::Record;
use super::normal::{Fixed, StageColumns};

/// The variable-projection problem (Golub and Pereyra 1973): the parameters are the
/// `ln tau` polynomials `s`; for each `s` the linear ones are the penalised least squares
/// `c(s) = (X'X + lambda P)^-1 X'v`, and the residuals `[X c - v; sqrt(lambda) D c; b(s)]`,
/// `b` the barrier that keeps each `tau_k(p)` in the range a record can tell apart
/// ([`Record::time_constant_bounds`]) at the ends and the centre of `p`'s range. The
/// Jacobian is exact (`jacobian.rs`).
pub(super) struct Problem<'a> {
    pub(super) record: &'a Record<'a>,
    /// The normal equations' blocks that do not move with `s` ([`super::normal`]).
    pub(super) fixed: Fixed,
    pub(super) penalty: DMatrix<f64>,
    pub(super) lambda: f64,
    pub(super) s: DVector<f64>,
    /// The last point's solve: the crate asks for the Jacobian at the point whose residuals
    /// it evaluated last, which then need not be solved again (the same numbers).
    pub(super) last: RefCell<Option<Solved>>,
}

/// The solve at one point `s`: the stages' columns, the penalised normal equations'
/// factor, the linear parameters and the fit's residual `X c - v`.
pub(super) struct Solved {
    pub(super) s: Vec<f64>,
    pub(super) stages: StageColumns,
    pub(super) cholesky: Cholesky<f64, Dyn>,
    pub(super) c: DVector<f64>,
    pub(super) fit: Vec<f64>,
}

impl<'a> Problem<'a> {
    /// The problem at the start `s` with the smoothing weight `lambda`.
    pub(super) fn new(
        record: &'a Record<'a>,
        (fixed, penalty): (Fixed, DMatrix<f64>),
        lambda: f64,
        s: DVector<f64>,
    ) -> Self {
        Self {
            record,
            fixed,
            penalty,
            lambda,
            s,
            last: RefCell::new(None),
        }
    }

    /// The solve at `s` ([`Solved`]), `None` when singular.
    pub(super) fn solved(&self, s: &[f64]) -> Option<Solved> {
        let record = self.record;
        let stages = record.stage_columns(s);
        let (gram, projected) = record.normal_equations(&self.fixed, &stages);
        let cholesky = (gram + &self.penalty * self.lambda).cholesky()?;
        let c = cholesky.solve(&projected);
        let fit = record.misfit(&self.fixed, &stages, &c);
        Some(Solved {
            s: s.to_vec(),
            stages,
            cholesky,
            c,
            fit,
        })
    }

    /// `c(s)` and the residuals, `None` when singular or not finite; the solve is kept
    /// for the Jacobian at `s`.
    pub(super) fn solve(&self, s: &[f64]) -> Option<(DVector<f64>, DVector<f64>)> {
        let record = self.record;
        let solved = self.solved(s)?;
        let c = solved.c.clone();
        let root = self.lambda.sqrt();
        let rows = record.settings.knots - 2;
        let penalty = (0..rows).map(|j| root * (c[j] - 2.0 * c[j + 1] + c[j + 2]));
        let barrier = barrier(record, s);
        let residuals = DVector::from_iterator(
            solved.fit.len() + rows + barrier.len(),
            solved.fit.iter().copied().chain(penalty).chain(barrier),
        );
        *self.last.borrow_mut() = Some(solved);
        residuals
            .iter()
            .all(|r| r.is_finite())
            .then_some((c, residuals))
    }
}

/// A stage whose `tau` leaves the range a record can tell apart is not a stage: below a
/// few samples it is part of `R0`, beyond a share of the record part of the OCV's slope
/// (measured on US06: without the barrier the third stage went to 3e11 s or 0.7 s, and
/// the held-out error moved between 5.6 and 10.9 mV with the delay's fourth decimal).
/// Each stage's `ln tau` at `q = -1, 0, 1` beyond the bounds costs `BARRIER_V sqrt(N)` per
/// unit: as much as `BARRIER_V` of RMS voltage error over the record.
const BARRIER_V: f64 = 1e-3;

/// The barrier's slopes in the `ln tau` weights: a row per [`barrier`] residual.
pub(super) fn barrier_jacobian(record: &Record, s: &[f64]) -> DMatrix<f64> {
    let (low, high) = record.time_constant_bounds();
    let (low, high) = (low.ln(), high.ln());
    let terms = record.tau_terms();
    let weight = BARRIER_V * (record.i.len() as f64).sqrt();
    let mut out = DMatrix::zeros(record.settings.stages * 6, s.len());
    for stage in 0..record.settings.stages {
        for (m, q) in [-1.0, 0.0, 1.0].into_iter().enumerate() {
            let features = record.features((q, 0.0));
            let log_tau: f64 = (0..terms).map(|t| s[stage * terms + t] * features[t]).sum();
            let row = stage * 6 + 2 * m;
            for t in 0..terms {
                if log_tau > high {
                    out[(row, stage * terms + t)] = weight * features[t];
                }
                if low > log_tau {
                    out[(row + 1, stage * terms + t)] = -weight * features[t];
                }
            }
        }
    }
    out
}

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
        self.exact_jacobian()
    }
}

impl Problem<'_> {
    /// The Jacobian by central differences: the oracle of [`Problem::exact_jacobian`] (a
    /// step of 2e-4: measured on the test's record, the rounding of the solves dominates
    /// below it and the `h^2` truncation above, both about 1e-6 of a column there).
    #[cfg(test)]
    fn central_differences(&self) -> Option<DMatrix<f64>> {
        let residuals = |s: &DVector<f64>| self.solve(s.as_slice()).map(|(_, r)| r);
        let size = residuals(&self.s)?.len();
        let mut jacobian = DMatrix::zeros(size, self.s.len());
        for column in 0..self.s.len() {
            let step = 2e-4 * (1.0 + self.s[column].abs());
            let (mut up, mut down) = (self.s.clone(), self.s.clone());
            up[column] += step;
            down[column] -= step;
            let slope = (residuals(&up)? - residuals(&down)?) / (2.0 * step);
            jacobian.set_column(column, &slope);
        }
        Some(jacobian)
    }
}

#[cfg(test)]
mod tests {
    use super::super::{EcmSettings, Record};
    use super::Problem;
    use crate::full_output::static_map::second_difference_penalty;
    use nalgebra::{DMatrix, DVector};

    /// The exact Jacobian against central differences, on two records (the stages reset
    /// at the second's start), a second variable, and a stage beyond the barrier's bound.
    #[test]
    fn the_exact_jacobian_is_the_central_differences() {
        let n = 1200;
        let ts = 0.5;
        let i: Vec<f64> = (0..n)
            .map(|k| 2.0 + 3.0 * ((k / 7) as f64 * 0.9).sin())
            .collect();
        let v: Vec<f64> = (0..n)
            .map(|k| 3.7 - 0.01 * i[k] + 1e-4 * k as f64 + 1e-3 * (k as f64 * 0.05).sin())
            .collect();
        let p: Vec<f64> = (0..n).map(|k| 0.9 - 0.6 * k as f64 / n as f64).collect();
        let temperature: Vec<f64> = (0..n).map(|k| 25.0 + (k as f64 * 0.01).cos()).collect();
        let settings = EcmSettings {
            stages: 3,
            degree: 2,
            knots: 12,
        };
        let starts = [0, 500];
        let record =
            Record::new((&i, &v, (&p, Some(&temperature)), ts), settings, &starts).unwrap();
        let linear = record.linear();
        // Time constants of 3 s, 20 s and (beyond the bound of a third of 700 s) 400 s.
        let s = DVector::from_vec(vec![
            3f64.ln(),
            0.2,
            -0.1,
            20f64.ln(),
            -0.3,
            0.1,
            400f64.ln(),
            0.1,
            0.05,
        ]);
        let problem = Problem::new(
            &record,
            (
                record.fixed(),
                second_difference_penalty(settings.knots, linear),
            ),
            0.3,
            s,
        );
        let exact = problem.exact_jacobian().unwrap();
        // After the residuals at the point, its kept solve gives the same Jacobian to the
        // bit.
        problem.solve(problem.s.as_slice()).unwrap();
        let same_bits = |other: &DMatrix<f64>| {
            exact.shape() == other.shape()
                && exact
                    .iter()
                    .zip(other.iter())
                    .all(|(a, b)| a.to_bits() == b.to_bits())
        };
        assert!(same_bits(&problem.exact_jacobian().unwrap()));
        let naive = problem.central_differences().unwrap();
        // The differences' residuals at other points leave a solve of another `s`, which
        // the Jacobian at `s` does not take.
        assert!(same_bits(&problem.exact_jacobian().unwrap()));
        assert_eq!(exact.shape(), naive.shape());
        for j in 0..exact.ncols() {
            let scale = naive.column(j).norm();
            let error = (exact.column(j) - naive.column(j)).norm();
            assert!(error <= 1e-5 * scale, "column {j}: {error} of {scale}");
        }
        let barrier = exact.rows(n + settings.knots - 2, 18);
        assert!(barrier.amax() > 0.0, "the third stage is beyond the bound");
    }
}
