//! Dense algebra of the estimator's `P x P` systems (Cholesky, solves, inverse, symmetric
//! eigenvalues, products), run by faer with explicit sequential parallelism.
//!
//! The estimator already parallelises over columns and bins with rayon; faer's own
//! parallelism (its default takes every thread) nested inside that, on matrices of one or
//! two hundred unknowns, cost more than it gained: the battery bench took 0.50-0.69 s with
//! it and 0.34-0.42 s without (2 cores, `docs/benchmarks.md`). Sequential calls also leave
//! faer's global setting, which belongs to the application, alone.

use faer::diag::Diag;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt;
use faer::linalg::evd::{self, ComputeEigenvectors};
use faer::linalg::solvers::Solve;
use faer::{Accum, Mat, MatRef, Par};

/// The parallelism of every call here.
const PAR: Par = Par::Seq;

/// The lower Cholesky factor `L` of a symmetric positive definite matrix (`H = L L'`).
pub(crate) struct Cholesky {
    l: Mat<f64>,
}

impl Cholesky {
    /// Factor the lower triangle of `h`; `None` when `h` is not positive definite.
    pub(crate) fn new(h: MatRef<'_, f64>) -> Option<Self> {
        let n = h.nrows();
        let mut l = Mat::from_fn(n, n, |i, j| if i >= j { h[(i, j)] } else { 0.0 });
        let mut memory = MemBuffer::new(llt::factor::cholesky_in_place_scratch::<f64>(
            n,
            PAR,
            Default::default(),
        ));
        llt::factor::cholesky_in_place(
            l.as_mut(),
            Default::default(),
            PAR,
            MemStack::new(&mut memory),
            Default::default(),
        )
        .ok()?;
        // The factorisation may leave scratch above the diagonal.
        for j in 1..n {
            for i in 0..j {
                l[(i, j)] = 0.0;
            }
        }
        Some(Self { l })
    }

    /// `L`.
    pub(crate) fn l(&self) -> MatRef<'_, f64> {
        self.l.as_ref()
    }

    /// `H^-1 rhs`.
    pub(crate) fn solve(&self, rhs: &Mat<f64>) -> Mat<f64> {
        let mut x = rhs.clone();
        let mut memory = MemBuffer::new(StackReq::EMPTY);
        llt::solve::solve_in_place(self.l.as_ref(), x.as_mut(), PAR, MemStack::new(&mut memory));
        x
    }

    /// `H^-1` (symmetric).
    pub(crate) fn inverse(&self) -> Mat<f64> {
        let n = self.l.nrows();
        let mut inverse = Mat::<f64>::zeros(n, n);
        let mut memory = MemBuffer::new(llt::inverse::inverse_scratch::<f64>(n, PAR));
        llt::inverse::inverse(
            inverse.as_mut(),
            self.l.as_ref(),
            PAR,
            MemStack::new(&mut memory),
        );
        // faer writes the lower triangle.
        for j in 0..n {
            for i in 0..j {
                inverse[(i, j)] = inverse[(j, i)];
            }
        }
        inverse
    }
}

/// `out += a' b` (faer's product, accumulated into `out`).
pub(crate) fn add_transposed_product(out: &mut Mat<f64>, a: MatRef<'_, f64>, b: MatRef<'_, f64>) {
    faer::linalg::matmul::matmul(out.as_mut(), Accum::Add, a.transpose(), b, 1.0, PAR);
}

/// `out += a' a` on the lower triangle only (the upper is left as it is: copy it over with
/// [`mirror_lower`] once the sums are done); half the products of a full `a' a`.
pub(crate) fn add_lower_gram(out: &mut Mat<f64>, a: MatRef<'_, f64>) {
    use faer::linalg::matmul::triangular::{BlockStructure, matmul};
    matmul(
        out.as_mut(),
        BlockStructure::TriangularLower,
        Accum::Add,
        a.transpose(),
        BlockStructure::Rectangular,
        a,
        BlockStructure::Rectangular,
        1.0,
        PAR,
    );
}

/// The symmetric matrix from its lower triangle.
pub(crate) fn mirror_lower(m: &mut Mat<f64>) {
    for j in 1..m.ncols() {
        for i in 0..j {
            m[(i, j)] = m[(j, i)];
        }
    }
}

/// `a b`.
pub(crate) fn product(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    let mut out = Mat::<f64>::zeros(a.nrows(), b.ncols());
    faer::linalg::matmul::matmul(out.as_mut(), Accum::Replace, a, b, 1.0, PAR);
    out
}

/// The eigenvalues of the symmetric `m` (from its lower triangle), ascending; `None` when
/// the iteration fails.
pub(crate) fn symmetric_eigenvalues(m: MatRef<'_, f64>) -> Option<Vec<f64>> {
    let n = m.nrows();
    let mut values = Diag::<f64>::zeros(n);
    let mut memory = MemBuffer::new(evd::self_adjoint_evd_scratch::<f64>(
        n,
        ComputeEigenvectors::No,
        PAR,
        Default::default(),
    ));
    evd::self_adjoint_evd(
        m,
        values.as_mut(),
        None,
        PAR,
        MemStack::new(&mut memory),
        Default::default(),
    )
    .ok()?;
    Some(values.column_vector().iter().copied().collect())
}

/// `argmin ||A x - b||` by the normal equations of the column-normalised `A` (a handful of
/// unknowns: the controller's fits, tall and thin); `None` when the solution is not
/// finite. Its products use faer's operators, so the application's parallelism setting.
pub(crate) fn column_scaled_least_squares(a: &Mat<f64>, b: &Mat<f64>) -> Option<Vec<f64>> {
    let (rows, unknowns) = (a.nrows(), a.ncols());
    let scale: Vec<f64> = (0..unknowns)
        .map(|c| {
            let s = (0..rows).map(|r| a[(r, c)].powi(2)).sum::<f64>().sqrt();
            if s > 0.0 { 1.0 / s } else { 1.0 }
        })
        .collect();
    let a_scaled = Mat::from_fn(rows, unknowns, |r, c| a[(r, c)] * scale[c]);
    let normal = a_scaled.transpose() * &a_scaled;
    let rhs = a_scaled.transpose() * b;
    let z = normal.partial_piv_lu().solve(&rhs);
    let x: Vec<f64> = (0..unknowns).map(|c| z[(c, 0)] * scale[c]).collect();
    x.iter().all(|v| v.is_finite()).then_some(x)
}

#[cfg(test)]
mod tests {
    //! Against faer's own (globally parallel) routines on a random SPD matrix.

    use super::*;
    use faer::linalg::solvers::{DenseSolveCore, Solve};

    fn spd(n: usize) -> Mat<f64> {
        let a = Mat::from_fn(n + 3, n, |i, j| {
            ((i * 7 + j * 13) % 17) as f64 - 8.0 + (i == j) as u8 as f64
        });
        let mut h = a.transpose() * &a;
        for i in 0..n {
            h[(i, i)] += 0.5;
        }
        h
    }

    #[test]
    fn sequential_routines_match_faers() {
        let h = spd(40);
        let reference = h.llt(faer::Side::Lower).unwrap();
        let ours = Cholesky::new(h.as_ref()).unwrap();
        let rhs = Mat::from_fn(40, 2, |i, j| (i + 3 * j) as f64);
        let gap = |a: &Mat<f64>, b: &Mat<f64>| (a - b).norm_max() / b.norm_max();
        assert!(gap(&ours.l().to_owned(), &reference.L().to_owned()) < 1e-12);
        assert!(gap(&ours.solve(&rhs), &reference.solve(&rhs)) < 1e-10);
        assert!(gap(&ours.inverse(), &reference.inverse()) < 1e-10);
        assert!(gap(&product(h.as_ref(), rhs.as_ref()), &(&h * &rhs)) < 1e-14);
        // The lower-triangle Gram, accumulated twice and mirrored, is the full 2 a' a.
        let tall = Mat::from_fn(300, 40, |i, j| ((i * 5 + j * 11) % 23) as f64 - 11.0);
        let mut gram = Mat::<f64>::zeros(40, 40);
        add_lower_gram(&mut gram, tall.as_ref());
        add_lower_gram(&mut gram, tall.as_ref());
        mirror_lower(&mut gram);
        assert!(gap(&gram, &(tall.transpose() * &tall * 2.0)) < 1e-14);
        let values = symmetric_eigenvalues(h.as_ref()).unwrap();
        let expected = h.self_adjoint_eigenvalues(faer::Side::Lower).unwrap();
        for (a, b) in values.iter().zip(&expected) {
            assert!((a - b).abs() < 1e-9 * expected[39]);
        }
        // Not positive definite.
        let mut indefinite = h.clone();
        indefinite[(5, 5)] = -1.0;
        assert!(Cholesky::new(indefinite.as_ref()).is_none());
    }
}
