//! Dense symmetric positive-definite linear algebra for the GP (faer: blocked, vectorised,
//! parallel), with jitter escalation when a kernel matrix is numerically singular.

use faer::linalg::solvers::{DenseSolveCore, Llt, Solve};
use faer::{MatRef, Side};
use pilco_gauss::{DMatrix, DVector, GaussError};

/// A Cholesky factorisation A = L Lᵀ.
pub struct Chol {
    llt: Llt<f64>,
    n: usize,
}

/// Factorise the symmetric matrix `a`, adding `base · 10^k` (k = 0..7) to its diagonal until it
/// succeeds. Returns the factor and the jitter that was needed (0 if none).
pub fn chol(what: &str, a: &DMatrix<f64>, base: f64) -> Result<(Chol, f64), GaussError> {
    let n = a.nrows();
    let view = MatRef::from_column_major_slice(a.as_slice(), n, n);
    if let Ok(llt) = view.llt(Side::Lower) {
        return Ok((Chol { llt, n }, 0.0));
    }
    let mut jitter = base;
    let mut b = a.clone();
    for _ in 0..8 {
        for i in 0..n {
            b[(i, i)] = a[(i, i)] + jitter;
        }
        if let Ok(llt) = MatRef::from_column_major_slice(b.as_slice(), n, n).llt(Side::Lower) {
            return Ok((Chol { llt, n }, jitter));
        }
        jitter *= 10.0;
    }
    Err(GaussError::NotPositiveDefinite {
        what: what.into(),
        detail: format!(
            "not factorisable even with jitter {:.1e} on the diagonal",
            jitter / 10.0
        ),
    })
}

impl Chol {
    /// A⁻¹ b.
    pub fn solve(&self, b: &DVector<f64>) -> DVector<f64> {
        let rhs = MatRef::from_column_major_slice(b.as_slice(), self.n, 1);
        let x = self.llt.solve(rhs);
        DVector::from_fn(self.n, |i, _| x[(i, 0)])
    }

    /// A⁻¹ B for a matrix B.
    pub fn solve_mat(&self, b: &DMatrix<f64>) -> DMatrix<f64> {
        let rhs = MatRef::from_column_major_slice(b.as_slice(), self.n, b.ncols());
        let x = self.llt.solve(rhs);
        DMatrix::from_fn(self.n, b.ncols(), |i, j| x[(i, j)])
    }

    /// A⁻¹ (symmetrised).
    pub fn inverse(&self) -> DMatrix<f64> {
        let inv = self.llt.inverse();
        let mut out = DMatrix::from_fn(self.n, self.n, |i, j| inv[(i, j)]);
        for i in 0..self.n {
            for j in 0..i {
                let v = 0.5 * (out[(i, j)] + out[(j, i)]);
                out[(i, j)] = v;
                out[(j, i)] = v;
            }
        }
        out
    }

    /// A⁻¹ with only its lower triangle (i >= j) filled in, the rest 0: for consumers that read
    /// one triangle of a symmetric matrix (the likelihood's gradient). The same entries as
    /// [`Chol::inverse`] there.
    pub fn inverse_lower(&self) -> DMatrix<f64> {
        let inv = self.llt.inverse();
        let n = self.n;
        let mut out = DMatrix::zeros(n, n);
        for j in 0..n {
            let src = inv.col(j);
            let dst = &mut out.as_mut_slice()[j * n..(j + 1) * n];
            for i in j..n {
                // the symmetrised entry of `inverse`, bit for bit
                dst[i] = 0.5 * (src[i] + inv[(j, i)]);
            }
        }
        out
    }

    /// The lower-triangular factor L.
    pub fn l(&self) -> DMatrix<f64> {
        let l = self.llt.L();
        DMatrix::from_fn(self.n, self.n, |i, j| if i >= j { l[(i, j)] } else { 0.0 })
    }

    /// log det A.
    pub fn log_det(&self) -> f64 {
        let l = self.llt.L();
        (0..self.n).map(|i| 2.0 * l[(i, i)].ln()).sum()
    }
}
