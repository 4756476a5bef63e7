//! The penalised normal equations of the circuit's linear parameters ([`super`]), by blocks.
//!
//! The design `X(s) = [H R S(s)]` has three kinds of columns: the OCV spline's hats `H`
//! (two non-zeros a row), `R0`'s polynomial `R` (dense), both independent of the `ln tau`
//! polynomials `s`, and the stages' columns `S(s)` (`terms` a stage). So `F = [H R]`'s
//! blocks `F'F`, `F'v` are formed once a fit ([`Fixed`]), and an evaluation forms only
//! `S'S`, `S'F` and `S'v` (faer's products, the hats' block by their two non-zeros), never
//! the whole `n x p` design: on the measured cell's two records the design's fresh
//! `n x p` matrix and its product took most of the fit. The result is `X'X` and `X'v` to
//! rounding ([`Record::design`] is the unit tests' oracle).

use faer::linalg::matmul::matmul;
use faer::linalg::matmul::triangular::{BlockStructure, matmul as triangular_matmul};
use faer::{Accum, MatRef, Par};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use super::Record;

/// The blocks of the columns that do not move with `s`: `F = [H R]`.
pub(super) struct Fixed {
    /// `F'F`.
    gram: DMatrix<f64>,
    /// `F'v`.
    projected: DVector<f64>,
    /// `R`, column-major (`n x terms`).
    resistance: Vec<f64>,
}

/// The stages' columns `S(s)`, column-major (`n x stages * terms`), and each stage's
/// decay at each sample.
pub(super) struct StageColumns {
    values: Vec<f64>,
    columns: usize,
    /// `(alpha, alpha Ts / tau)` of stage `k` at sample `i`: `decays[k * n + i]` (the
    /// slope of `alpha` in `ln tau`, for the exact Jacobian).
    decays: Vec<(f64, f64)>,
}

impl Record<'_> {
    /// The fixed blocks ([`Fixed`]).
    pub(super) fn fixed(&self) -> Fixed {
        let (n, terms, knots) = (self.i.len(), self.terms(), self.settings.knots);
        let width = knots + terms;
        let mut resistance = vec![0.0; n * terms];
        for t in 0..terms {
            for k in 0..n {
                resistance[t * n + k] = -self.power(k, t) * self.i[k];
            }
        }
        let mut gram = DMatrix::zeros(width, width);
        let mut projected = DVector::zeros(width);
        for k in 0..n {
            let (j, w) = self.hats[k];
            let hat = [(j, 1.0 - w), (j + 1, w)];
            for (a, wa) in hat {
                projected[a] += wa * self.v[k];
                for (b, wb) in hat {
                    gram[(a, b)] += wa * wb;
                }
                for t in 0..terms {
                    let value = wa * resistance[t * n + k];
                    gram[(a, knots + t)] += value;
                    gram[(knots + t, a)] += value;
                }
            }
        }
        let r = MatRef::from_column_major_slice(&resistance, n, terms);
        let v = MatRef::from_column_major_slice(self.v, n, 1);
        let mut rr = faer::Mat::<f64>::zeros(terms, terms);
        matmul(rr.as_mut(), Accum::Replace, r.transpose(), r, 1.0, Par::Seq);
        let mut rv = faer::Mat::<f64>::zeros(terms, 1);
        matmul(rv.as_mut(), Accum::Replace, r.transpose(), v, 1.0, Par::Seq);
        for a in 0..terms {
            projected[knots + a] = rv[(a, 0)];
            for b in 0..terms {
                gram[(knots + a, knots + b)] = rr[(a, b)];
            }
        }
        Fixed {
            gram,
            projected,
            resistance,
        }
    }

    /// The stages' columns for the `ln tau` polynomials `s`: stage `k`'s column `t` is
    /// minus its voltage's term `t` before the sample's update (as [`Record::design`]).
    pub(super) fn stage_columns(&self, s: &[f64]) -> StageColumns {
        let (n, terms, tau_terms) = (self.i.len(), self.terms(), self.tau_terms());
        let columns = self.settings.stages * terms;
        let mut values = vec![0.0; n * columns];
        let mut decays = vec![(0.0, 0.0); n * self.settings.stages];
        // Each stage's recursion is its own: side by side (the cores a lone fit leaves idle).
        values
            .par_chunks_mut(terms * n)
            .zip(decays.par_chunks_mut(n))
            .enumerate()
            .for_each(|(stage, (values, decays))| {
                let mut states = vec![0.0; terms];
                for k in 0..n {
                    if self.starts.binary_search(&k).is_ok() {
                        states.fill(0.0);
                    }
                    let log_tau: f64 = (0..tau_terms)
                        .map(|t| s[stage * tau_terms + t] * self.power(k, t))
                        .sum();
                    let tau = log_tau.exp();
                    let alpha = (-self.ts / tau).exp();
                    decays[k] = (alpha, alpha * self.ts / tau);
                    for (t, state) in states.iter_mut().enumerate() {
                        values[t * n + k] = -*state;
                        *state = alpha * *state + self.power(k, t) * (1.0 - alpha) * self.i[k];
                    }
                }
            });
        StageColumns {
            values,
            columns,
            decays,
        }
    }

    /// `X'X` and `X'v` of the design `[H R S]` (module docs).
    pub(super) fn normal_equations(
        &self,
        fixed: &Fixed,
        stages: &StageColumns,
    ) -> (DMatrix<f64>, DVector<f64>) {
        let (n, terms, knots) = (self.i.len(), self.terms(), self.settings.knots);
        let (width, columns) = (knots + terms, stages.columns);
        let p = width + columns;
        let s = MatRef::from_column_major_slice(&stages.values, n, columns);
        let r = MatRef::from_column_major_slice(&fixed.resistance, n, terms);
        let v = MatRef::from_column_major_slice(self.v, n, 1);
        let mut gram = DMatrix::zeros(p, p);
        gram.view_mut((0, 0), (width, width)).copy_from(&fixed.gram);
        let mut projected = DVector::zeros(p);
        projected.rows_mut(0, width).copy_from(&fixed.projected);
        let mut ss = faer::Mat::<f64>::zeros(columns, columns);
        triangular_matmul(
            ss.as_mut(),
            BlockStructure::TriangularLower,
            Accum::Replace,
            s.transpose(),
            BlockStructure::Rectangular,
            s,
            BlockStructure::Rectangular,
            1.0,
            Par::Seq,
        );
        let mut sr = faer::Mat::<f64>::zeros(columns, terms);
        matmul(sr.as_mut(), Accum::Replace, s.transpose(), r, 1.0, Par::Seq);
        let mut sv = faer::Mat::<f64>::zeros(columns, 1);
        matmul(sv.as_mut(), Accum::Replace, s.transpose(), v, 1.0, Par::Seq);
        for a in 0..columns {
            let column = &stages.values[a * n..(a + 1) * n];
            let mut hats = vec![0.0; knots];
            for (k, value) in column.iter().enumerate() {
                let (j, w) = self.hats[k];
                hats[j] += (1.0 - w) * value;
                hats[j + 1] += w * value;
            }
            let row = width + a;
            for (j, value) in hats.into_iter().enumerate() {
                gram[(row, j)] = value;
                gram[(j, row)] = value;
            }
            for t in 0..terms {
                gram[(row, knots + t)] = sr[(a, t)];
                gram[(knots + t, row)] = sr[(a, t)];
            }
            for b in 0..=a {
                gram[(row, width + b)] = ss[(a, b)];
                gram[(width + b, row)] = ss[(a, b)];
            }
            projected[row] = sv[(a, 0)];
        }
        (gram, projected)
    }

    /// `X c - v` for the linear parameters `c`.
    pub(super) fn misfit(
        &self,
        fixed: &Fixed,
        stages: &StageColumns,
        c: &DVector<f64>,
    ) -> Vec<f64> {
        let product = self.product(
            fixed,
            stages,
            MatRef::from_column_major_slice(c.as_slice(), c.len(), 1),
        );
        product
            .col(0)
            .iter()
            .zip(self.v)
            .map(|(x, v)| x - v)
            .collect()
    }

    /// `X C` for a matrix `C` of linear parameters (a column each).
    pub(super) fn product(
        &self,
        fixed: &Fixed,
        stages: &StageColumns,
        c: MatRef<'_, f64>,
    ) -> faer::Mat<f64> {
        let (n, terms, knots) = (self.i.len(), self.terms(), self.settings.knots);
        let r = MatRef::from_column_major_slice(&fixed.resistance, n, terms);
        let s = MatRef::from_column_major_slice(&stages.values, n, stages.columns);
        let mut out = faer::Mat::<f64>::zeros(n, c.ncols());
        matmul(
            out.as_mut(),
            Accum::Replace,
            r,
            c.subrows(knots, terms),
            1.0,
            Par::Seq,
        );
        let weights = c.subrows(knots + terms, stages.columns);
        matmul(out.as_mut(), Accum::Add, s, weights, 1.0, Par::Seq);
        for col in 0..c.ncols() {
            for (k, o) in out.col_mut(col).iter_mut().enumerate() {
                let (j, w) = self.hats[k];
                *o += (1.0 - w) * c[(j, col)] + w * c[(j + 1, col)];
            }
        }
        out
    }

    /// `X' W` for a matrix `W` of the record's length (a column each).
    pub(super) fn transposed_product(
        &self,
        fixed: &Fixed,
        stages: &StageColumns,
        w: MatRef<'_, f64>,
    ) -> DMatrix<f64> {
        let (n, terms, knots) = (self.i.len(), self.terms(), self.settings.knots);
        let r = MatRef::from_column_major_slice(&fixed.resistance, n, terms);
        let s = MatRef::from_column_major_slice(&stages.values, n, stages.columns);
        let mut out = DMatrix::zeros(knots + terms + stages.columns, w.ncols());
        let mut rw = faer::Mat::<f64>::zeros(terms, w.ncols());
        matmul(rw.as_mut(), Accum::Replace, r.transpose(), w, 1.0, Par::Seq);
        let mut sw = faer::Mat::<f64>::zeros(stages.columns, w.ncols());
        matmul(sw.as_mut(), Accum::Replace, s.transpose(), w, 1.0, Par::Seq);
        for col in 0..w.ncols() {
            for (k, value) in w.col(col).iter().enumerate() {
                let (j, weight) = self.hats[k];
                out[(j, col)] += (1.0 - weight) * value;
                out[(j + 1, col)] += weight * value;
            }
            for t in 0..terms {
                out[(knots + t, col)] = rw[(t, col)];
            }
            for a in 0..stages.columns {
                out[(knots + terms + a, col)] = sw[(a, col)];
            }
        }
        out
    }
}

impl StageColumns {
    /// Column `column` (stage after stage, `terms` each).
    pub(super) fn column(&self, column: usize) -> &[f64] {
        let n = self.values.len() / self.columns.max(1);
        &self.values[column * n..(column + 1) * n]
    }

    /// Stage `stage`'s `(alpha, alpha Ts / tau)` at each sample.
    pub(super) fn decays(&self, stage: usize) -> &[(f64, f64)] {
        let n = self.values.len() / self.columns.max(1);
        &self.decays[stage * n..(stage + 1) * n]
    }
}

#[cfg(test)]
mod tests {
    use super::super::{EcmSettings, Record};

    /// The blocks against the whole design's `X'X`, `X'v` and `X c - v` (the naive oracle),
    /// on two records (the stages reset at the second's start) and a second variable.
    #[test]
    fn the_blocks_are_the_whole_designs_normal_equations() {
        let n = 900;
        let i: Vec<f64> = (0..n)
            .map(|k| 2.0 + (k as f64 * 0.37).sin() * 3.0)
            .collect();
        let v: Vec<f64> = (0..n)
            .map(|k| 3.7 - 0.01 * i[k] + 1e-4 * k as f64)
            .collect();
        let p: Vec<f64> = (0..n).map(|k| 0.9 - 0.6 * k as f64 / n as f64).collect();
        let temperature: Vec<f64> = (0..n).map(|k| 25.0 + (k as f64 * 0.01).cos()).collect();
        let settings = EcmSettings {
            stages: 3,
            degree: 2,
            knots: 12,
        };
        let starts = [0, 400];
        let record =
            Record::new((&i, &v, (&p, Some(&temperature)), 0.5), settings, &starts).unwrap();
        let s: Vec<f64> = (0..9)
            .map(|j| [1.0, 0.2, -0.1][j % 3] + j as f64 * 0.4)
            .collect();
        let x = record.design(&s);
        let fixed = record.fixed();
        let stages = record.stage_columns(&s);
        let (gram, projected) = record.normal_equations(&fixed, &stages);
        let vector = nalgebra::DVector::from_column_slice(&v);
        let (naive_gram, naive_projected) = (x.tr_mul(&x), x.tr_mul(&vector));
        let scale = naive_gram.amax();
        assert!((&gram - &naive_gram).amax() <= 1e-12 * scale);
        assert!((&projected - &naive_projected).amax() <= 1e-12 * naive_projected.amax());
        let c = nalgebra::DVector::from_fn(gram.nrows(), |j, _| 0.1 * (j as f64).cos());
        let naive = &x * &c - &vector;
        let misfit = record.misfit(&fixed, &stages, &c);
        let worst = misfit
            .iter()
            .zip(naive.iter())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst <= 1e-12 * naive.amax(), "{worst}");
    }
}
