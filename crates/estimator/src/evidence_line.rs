//! The evidence along one group's prior precision, the others held: the coordinate steps
//! of the evidence search (`tuning.rs`) in `O(m^3)` per point instead of a Cholesky of the
//! whole `P x P` normal matrix (`m` the group's unknowns).
//!
//! Order the unknowns as the rest `R` and the group `S`, and write
//! `A = G0 + diag r` with the group's precisions left out (`r_S = 0`). The group's prior
//! adds `lambda C` on `S` (`C = diag(c_e)`, `c_e = 1 / u_e` the unit-std prior precision of
//! basis function `e`), so with the Schur complement `Sigma = A_SS - A_SR A_RR^-1 A_RS`
//! (the group's data information given the rest) and `h = g_S - A_SR A_RR^-1 g_R`,
//!
//! ```text
//! ln det (A + lambda C) = ln det A_RR + ln det (Sigma + lambda C),
//! b0 - g' x(lambda)     = b0 - g_R' A_RR^-1 g_R - h' (Sigma + lambda C)^-1 h,
//! ```
//!
//! the block forms of the determinant and of `g' H^-1 g`: one factorisation of `A_RR` per
//! coordinate step, then only the `m x m` `Sigma + lambda C` per point. Everything is in
//! the Jacobi-scaled coordinates of `A` (as `solve.rs` scales the whole matrix), and the
//! `m x m` system is scaled again per point. The evidence of a point is `solve.rs`'s
//! (`Normal::log_evidence_of`), the noise precision profiled; the direct solve of the whole
//! matrix is the oracle (`the_line_equals_the_direct_evidence`).

use faer::Mat;

use crate::dense::Cholesky;
use crate::solve::Normal;

/// The evidence of one group's prior precision with the others held (see the module docs).
pub(crate) struct GroupLine<'a> {
    normal: &'a Normal,
    /// The relative precisions with the group's at 0 (the group's indices are `group`).
    held: Vec<f64>,
    /// The group's unknowns and their unit-std precisions `c_e`.
    group: Vec<usize>,
    unit_precision: Vec<f64>,
    /// `D_S Sigma D_S` (`m x m`), `D_S h` and the group's scale `d_S`.
    schur: Mat<f64>,
    projected: Vec<f64>,
    scale: Vec<f64>,
    /// `ln det A_RR` and `b0 - g_R' A_RR^-1 g_R` (unscaled).
    rest_log_det: f64,
    rest_cost: f64,
}

impl<'a> GroupLine<'a> {
    /// The line of the unknowns `group` (with unit-std precisions `unit_precision`) through
    /// `relative_precision` (whose entries on `group` are replaced along the line). `None`
    /// when the rest's matrix `A_RR` is not positive definite (the caller then solves each
    /// point whole).
    pub(crate) fn new(
        normal: &'a Normal,
        relative_precision: &[f64],
        group: &[usize],
        unit_precision: &[f64],
    ) -> Option<Self> {
        let p = relative_precision.len();
        let mut held = relative_precision.to_vec();
        for e in group {
            held[*e] = 0.0;
        }
        let in_group: Vec<bool> = (0..p).map(|e| group.contains(&e)).collect();
        let rest: Vec<usize> = (0..p).filter(|e| !in_group[*e]).collect();
        let a = |i: usize, j: usize| normal.g0[(i, j)] + if i == j { held[i] } else { 0.0 };
        let d: Vec<f64> = (0..p).map(|i| 1.0 / a(i, i).sqrt()).collect();
        if d.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return None;
        }
        let scaled = |i: usize, j: usize| d[i] * a(i, j) * d[j];
        let (r, m) = (rest.len(), group.len());
        let a_rr = Mat::from_fn(r, r, |i, j| scaled(rest[i], rest[j]));
        let factor = Cholesky::new(a_rr.as_ref())?;
        // W = L^-1 [A_RS, D_R g_R]: the group's columns and the right-hand side at once.
        let mut w = Mat::from_fn(r, m + 1, |i, j| match j < m {
            true => scaled(rest[i], group[j]),
            false => d[rest[i]] * normal.rhs[rest[i]],
        });
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(
            factor.l(),
            w.as_mut(),
            faer::Par::Seq,
        );
        let dot = |x: usize, y: usize| (0..r).map(|k| w[(k, x)] * w[(k, y)]).sum::<f64>();
        let schur = Mat::from_fn(m, m, |i, j| scaled(group[i], group[j]) - dot(i, j));
        let projected = (0..m)
            .map(|i| d[group[i]] * normal.rhs[group[i]] - dot(i, m))
            .collect();
        let l = factor.l();
        let rest_log_det = (0..r)
            .map(|i| 2.0 * l[(i, i)].ln() - 2.0 * d[rest[i]].ln())
            .sum();
        Some(Self {
            normal,
            held,
            group: group.to_vec(),
            unit_precision: unit_precision.to_vec(),
            schur,
            projected,
            scale: group.iter().map(|e| d[*e]).collect(),
            rest_log_det,
            rest_cost: normal.b0 - dot(m, m),
        })
    }

    /// The log evidence (noise precision profiled) at the group's precision `lambda`
    /// (`r_e = lambda c_e` on the group); `None` where `Sigma + lambda C` is not positive
    /// definite, as the whole solve would fail there.
    pub(crate) fn log_evidence(&self, lambda: f64) -> Option<f64> {
        let m = self.group.len();
        let diagonal = |i: usize| {
            let s = self.scale[i];
            self.schur[(i, i)] + lambda * self.unit_precision[i] * s * s
        };
        let e: Vec<f64> = (0..m).map(|i| 1.0 / diagonal(i).sqrt()).collect();
        if e.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return None;
        }
        let system = Mat::from_fn(m, m, |i, j| {
            e[i] * if i == j {
                diagonal(i)
            } else {
                self.schur[(i, j)]
            } * e[j]
        });
        let factor = Cholesky::new(system.as_ref())?;
        let rhs = Mat::from_fn(m, 1, |i, _| e[i] * self.projected[i]);
        let z = factor.solve(&rhs);
        let quadratic: f64 = (0..m).map(|i| rhs[(i, 0)] * z[(i, 0)]).sum();
        let l = factor.l();
        let log_det = self.rest_log_det
            + (0..m)
                .map(|i| 2.0 * l[(i, i)].ln() - 2.0 * e[i].ln() - 2.0 * self.scale[i].ln())
                .sum::<f64>();
        let cost = self.rest_cost - quadratic;
        let mut relative_precision = self.held.clone();
        for (e, c) in self.group.iter().zip(&self.unit_precision) {
            relative_precision[*e] = lambda * c;
        }
        let omega = self.normal.profiled_omega_of(cost, &relative_precision);
        let value = self
            .normal
            .log_evidence_of(log_det, cost, &relative_precision, omega);
        value.is_finite().then_some(value)
    }
}
