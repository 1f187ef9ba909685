//! Column-major layout helpers: symmetric splitting of covariance derivatives, Kronecker
//! products and the checks every block runs on its Gaussian input.

use crate::error::{GaussError, check_finite};
use nalgebra::{DMatrix, DVector};

/// Column k of a column-major matrix as a slice (a column's rows are contiguous).
#[inline(always)]
pub fn column(m: &DMatrix<f64>, k: usize) -> &[f64] {
    let n = m.nrows();
    &m.as_slice()[k * n..(k + 1) * n]
}

/// 0-based position of entry (i, j) of a matrix with `rows` rows in its column-major vector.
#[inline]
pub fn vec_index(i: usize, j: usize, rows: usize) -> usize {
    i + j * rows
}

/// Make the D² columns of `jac` symmetric-split: column (a,b) and (b,a) both become their mean.
pub fn sym_cols(jac: &mut DMatrix<f64>, d: usize) {
    debug_assert_eq!(jac.ncols(), d * d);
    for a in 0..d {
        for b in (a + 1)..d {
            let (ab, ba) = (vec_index(a, b, d), vec_index(b, a, d));
            for r in 0..jac.nrows() {
                let v = 0.5 * (jac[(r, ab)] + jac[(r, ba)]);
                jac[(r, ab)] = v;
                jac[(r, ba)] = v;
            }
        }
    }
}

/// Make the E² rows of `jac` symmetric: row (i,j) and (j,i) both become their mean.
pub fn sym_rows(jac: &mut DMatrix<f64>, e: usize) {
    debug_assert_eq!(jac.nrows(), e * e);
    for i in 0..e {
        for j in (i + 1)..e {
            let (ij, ji) = (vec_index(i, j, e), vec_index(j, i, e));
            for c in 0..jac.ncols() {
                let v = 0.5 * (jac[(ij, c)] + jac[(ji, c)]);
                jac[(ij, c)] = v;
                jac[(ji, c)] = v;
            }
        }
    }
}

/// (A + A')/2.
pub fn symmetrize(a: &DMatrix<f64>) -> DMatrix<f64> {
    (a + a.transpose()) * 0.5
}

/// Kronecker product A ⊗ B.
pub fn kron(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    a.kronecker(b)
}

/// A matrix from a column-major slice.
pub fn mat(rows: usize, cols: usize, data: &[f64]) -> DMatrix<f64> {
    DMatrix::from_column_slice(rows, cols, data)
}

/// Validate a Gaussian input of dimension `d` given as slices; returns (m, s) with s
/// symmetrised. `what` names the argument in errors (e.g. `policy input`).
pub fn gaussian_input(
    what: &str,
    m: &[f64],
    s: &[f64],
    d: usize,
) -> Result<(DVector<f64>, DMatrix<f64>), GaussError> {
    if m.len() != d {
        return Err(GaussError::Dimension {
            what: format!("{what} mean"),
            expected: d.to_string(),
            got: m.len().to_string(),
        });
    }
    if s.len() != d * d {
        return Err(GaussError::Dimension {
            what: format!("{what} covariance"),
            expected: format!("{d}x{d} = {}", d * d),
            got: s.len().to_string(),
        });
    }
    check_finite(&format!("{what} mean"), m)?;
    check_finite(&format!("{what} covariance"), s)?;
    let s = symmetrize(&mat(d, d, s));
    for i in 0..d {
        if s[(i, i)] < 0.0 {
            return Err(GaussError::Invalid {
                what: format!("{what} covariance"),
                reason: format!("diagonal entry {i} is negative ({})", s[(i, i)]),
            });
        }
    }
    Ok((DVector::from_column_slice(m), s))
}

/// Matrix of all-zero rows and the given columns; a shorthand for Jacobian blocks.
pub fn zeros(rows: usize, cols: usize) -> DMatrix<f64> {
    DMatrix::zeros(rows, cols)
}
