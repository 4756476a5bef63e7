//! The exact Jacobian of the variable-projection residuals ([`super::projection`]).
//!
//! With `G = X'X + lambda P`, `c = G^-1 X'v` and the fit's residual `r = X c - v`, a move
//! of one `ln tau` weight `s_j` changes only its stage's columns of `X`, by `dX_j`, and
//! (Golub and Pereyra 1973, differentiating `G c = X'v`)
//!
//! ```text
//! dc_j = -G^-1 (dX_j' r + X' dX_j c),
//! dr_j = dX_j c + X dc_j,   d(sqrt(lambda) D c)_j = sqrt(lambda) D dc_j,
//! ```
//!
//! the barrier's rows by their slopes. `dX_j` follows from the stages' recursion: with
//! `x_t` stage `k`'s term-`t` voltage, `alpha = exp(-Ts / tau)` and `ln tau = sum_a s_a
//! q^a`, `d alpha / d s_a = alpha (Ts / tau) q^a`, so
//!
//! ```text
//! d x_t(i+1) / d s_a = (d alpha_i / d s_a) (x_t(i) - q_i^t i_i) + alpha_i d x_t(i) / d s_a,
//! ```
//!
//! from zero at each record's start: one recursion per weight and term, where the forward
//! differences it replaces cost a whole solve per weight (`docs/benchmarks.md`, "The
//! measured cell's speed"). Central differences are its oracle
//! (`the_exact_jacobian_is_the_central_differences`, in `projection.rs`).

use faer::MatRef;
use nalgebra::DMatrix;
use rayon::prelude::*;

use super::Record;
use super::normal::StageColumns;
use super::projection::{Problem, barrier_jacobian};

impl Problem<'_> {
    /// The Jacobian of [`Problem::solve`]'s residuals at `self.s` (module docs); `None`
    /// when singular.
    pub(super) fn exact_jacobian(&self) -> Option<DMatrix<f64>> {
        let record = self.record;
        let s = self.s.as_slice();
        let (n, terms, tau_terms) = (record.i.len(), record.terms(), record.tau_terms());
        let (knots, stage_count) = (record.settings.knots, record.settings.stages);
        let (width, parameters) = (knots + terms, s.len());
        // The solve at `s`: the one kept from its residuals, else made here.
        let kept = self.last.borrow_mut().take().filter(|last| last.s == s);
        let solved = match kept {
            Some(solved) => solved,
            None => self.solved(s)?,
        };
        let (stages, cholesky, c, fit) = (&solved.stages, &solved.cholesky, &solved.c, &solved.fit);
        // `dX_j c` for every weight `j` (column-major, `n x parameters`), and `dX_j' r`
        // (its stage's `terms` columns).
        let mut moved = vec![0.0; n * parameters];
        let mut along_fit = vec![0.0; parameters * terms];
        // Each stage's recursion is its own (side by side: a fit of several stages that
        // runs alone, its other stage counts done, uses the idle cores).
        moved
            .par_chunks_mut(tau_terms * n)
            .zip(along_fit.par_chunks_mut(tau_terms * terms))
            .enumerate()
            .take(stage_count)
            .for_each(|(stage, (moved, along_fit))| {
                let weights = &c.as_slice()[width + stage * terms..width + (stage + 1) * terms];
                stage_slopes(record, (stage, stages, weights, fit), moved, along_fit);
            });
        let moved_matrix = MatRef::from_column_major_slice(&moved, n, parameters);
        let mut rhs = record.transposed_product(&self.fixed, stages, moved_matrix);
        for j in 0..parameters {
            let stage = j / tau_terms;
            for t in 0..terms {
                rhs[(width + stage * terms + t, j)] += along_fit[j * terms + t];
            }
        }
        let dc = -cholesky.solve(&rhs);
        let dc_matrix = MatRef::from_column_major_slice(dc.as_slice(), dc.nrows(), parameters);
        let x_dc = record.product(&self.fixed, stages, dc_matrix);
        let barrier = barrier_jacobian(record, s);
        let penalty_rows = knots - 2;
        let mut jacobian = DMatrix::zeros(n + penalty_rows + barrier.nrows(), parameters);
        let root = self.lambda.sqrt();
        for j in 0..parameters {
            let mut column = jacobian.column_mut(j);
            let values = moved[j * n..(j + 1) * n].iter().zip(x_dc.col(j).iter());
            for (out, (a, b)) in column.iter_mut().zip(values) {
                *out = a + b;
            }
            for r in 0..penalty_rows {
                column[n + r] = root * (dc[(r, j)] - 2.0 * dc[(r + 1, j)] + dc[(r + 2, j)]);
            }
            for r in 0..barrier.nrows() {
                column[n + penalty_rows + r] = barrier[(r, j)];
            }
        }
        Some(jacobian)
    }
}

/// For each `ln tau` weight `a` of `stage`: `dX_a c` into `moved` (the record's length
/// a weight) and `dX_a' r` into `along_fit` (the stage's `terms` columns a weight), by
/// the recursion of the module docs.
fn stage_slopes(
    record: &Record,
    (stage, stages, weights, fit): (usize, &StageColumns, &[f64], &[f64]),
    moved: &mut [f64],
    along_fit: &mut [f64],
) {
    let (n, terms, tau_terms) = (record.i.len(), record.terms(), record.tau_terms());
    let columns: Vec<&[f64]> = (0..terms)
        .map(|t| stages.column(stage * terms + t))
        .collect();
    let decays = stages.decays(stage);
    // `slopes[a * terms + t] = d x_t / d s_a` before the sample's update.
    let mut slopes = vec![0.0; tau_terms * terms];
    let mut powers = vec![0.0; terms];
    for k in 0..n {
        if record.starts.binary_search(&k).is_ok() {
            slopes.fill(0.0);
        }
        for (t, power) in powers.iter_mut().enumerate() {
            *power = record.power(k, t);
        }
        for a in 0..tau_terms {
            let mut value = 0.0;
            for t in 0..terms {
                // The column is minus the voltage, its slope minus the voltage's.
                let slope = -slopes[a * terms + t];
                value += weights[t] * slope;
                along_fit[a * terms + t] += slope * fit[k];
            }
            moved[a * n + k] = value;
        }
        let (alpha, rate) = decays[k];
        for a in 0..tau_terms {
            let d_alpha = rate * powers[a];
            for (t, column) in columns.iter().enumerate() {
                let state = -column[k];
                let slope = &mut slopes[a * terms + t];
                *slope = d_alpha * (state - powers[t] * record.i[k]) + alpha * *slope;
            }
        }
    }
}
