//! Products with the squash's selection matrices (`squash::gsat`'s P = [I; 3I], [I I], [I 3I]
//! and their Kronecker products): few non-zeros per row and column, every one of them ≥ 1 and
//! every other entry +0. nalgebra multiplies them densely; [`Select::left`] and
//! [`Select::right`] visit only the non-zeros and give **nalgebra's bits, −0 included**:
//!
//! * nalgebra sums each entry over the inner index l in ascending order from its first product
//!   (`crate::bits::small`). Leaving out the terms with a +0 coefficient changes no sum that ends
//!   non-zero: once a partial sum is non-zero, adding ±0 leaves it as it is.
//! * An entry that ends zero is −0 in nalgebra's sum exactly when every term is −0. A term
//!   `0·x` or `c·x` (c ≥ 1) has the sign of x and underflows never, so with a zero result that
//!   is when every x it reads is sign-negative (the whole column of X for S X, the whole row
//!   for X S): one flag per column or row.
//! * X with a non-finite entry (where `0·∞` is NaN) goes to nalgebra, and so does a product that
//!   nalgebra hands to matrixmultiply with fused multiply-adds or blocked sums
//!   ([`crate::bits::fused`]; natively only, for large squashes).

use crate::bits::fused;
use nalgebra::DMatrix;

/// A selection matrix S (rows x cols) by its non-zeros.
#[derive(Clone, Debug)]
pub struct Select {
    rows: usize,
    cols: usize,
    /// Per row i: (l, S_il) for the non-zeros, l ascending.
    by_row: Vec<Vec<(usize, f64)>>,
    /// Per column j: (l, S_lj) for the non-zeros, l ascending.
    by_col: Vec<Vec<(usize, f64)>>,
    dense: DMatrix<f64>,
}

impl Select {
    /// S from its entries: each +0 or at least 1 (panics otherwise: a programming error).
    pub fn new(dense: DMatrix<f64>) -> Self {
        assert!(
            dense
                .iter()
                .all(|v| (*v == 0.0 && v.is_sign_positive()) || (v.is_finite() && *v >= 1.0)),
            "select: entries must be +0 or finite and at least 1"
        );
        let (rows, cols) = dense.shape();
        let by_row = (0..rows)
            .map(|i| (0..cols).filter_map(|l| nz(dense[(i, l)], l)).collect())
            .collect();
        let by_col = (0..cols)
            .map(|j| (0..rows).filter_map(|l| nz(dense[(l, j)], l)).collect())
            .collect();
        Select {
            rows,
            cols,
            by_row,
            by_col,
            dense,
        }
    }

    /// The dense matrix.
    pub fn dense(&self) -> &DMatrix<f64> {
        &self.dense
    }

    /// S ⊗ T (nalgebra's `kronecker`; products of entries ≥ 1 stay ≥ 1).
    pub fn kron(&self, t: &Select) -> Select {
        Select::new(self.dense.kronecker(&t.dense))
    }

    /// Sᵀ.
    pub fn transpose(&self) -> Select {
        Select::new(self.dense.transpose())
    }

    /// S X, with the bits of `S * X`.
    pub fn left(&self, x: &DMatrix<f64>) -> DMatrix<f64> {
        assert_eq!(
            self.cols,
            x.nrows(),
            "select: S X with mismatched dimensions"
        );
        let (k, p) = x.shape();
        let xs = x.as_slice();
        if !sparse_bits(self.rows, k, p) || !xs.iter().all(|v| v.is_finite()) {
            return crate::bits::portable::mul(&self.dense, x);
        }
        let mut out = DMatrix::zeros(self.rows, p);
        for (xj, oj) in xs
            .chunks_exact(k)
            .zip(out.as_mut_slice().chunks_exact_mut(self.rows))
        {
            let neg = xj.iter().all(|v| v.is_sign_negative());
            for (o, terms) in oj.iter_mut().zip(&self.by_row) {
                *o = sum(terms.iter().map(|&(l, c)| c * xj[l]), neg);
            }
        }
        out
    }

    /// X S, with the bits of `X * S`.
    pub fn right(&self, x: &DMatrix<f64>) -> DMatrix<f64> {
        assert_eq!(
            x.ncols(),
            self.rows,
            "select: X S with mismatched dimensions"
        );
        let (m, k) = x.shape();
        let xs = x.as_slice();
        if !sparse_bits(m, k, self.cols) || !xs.iter().all(|v| v.is_finite()) {
            return crate::bits::portable::mul(x, &self.dense);
        }
        let neg: Vec<bool> = (0..m)
            .map(|i| (0..k).all(|l| xs[i + l * m].is_sign_negative()))
            .collect();
        let mut out = DMatrix::zeros(m, self.cols);
        for (oj, terms) in out.as_mut_slice().chunks_exact_mut(m).zip(&self.by_col) {
            for (i, o) in oj.iter_mut().enumerate() {
                *o = sum(terms.iter().map(|&(l, c)| xs[i + l * m] * c), neg[i]);
            }
        }
        out
    }
}

/// Whether nalgebra sums an (m x k)(k x p) product as one chain of rounded terms, which the
/// sparse sums reproduce.
fn sparse_bits(m: usize, k: usize, p: usize) -> bool {
    k > 0 && fused::one_chain(m, k, p) && !crate::bits::portable::product_fuses(m, k, p)
}

fn nz(v: f64, l: usize) -> Option<(usize, f64)> {
    (v != 0.0).then_some((l, v))
}

/// The terms summed in order from the first (`t + s`, as nalgebra adds); a zero sum is −0
/// when every term of the dense sum is (`all_neg`), +0 otherwise.
#[inline]
fn sum(mut terms: impl Iterator<Item = f64>, all_neg: bool) -> f64 {
    let s = match terms.next() {
        Some(first) => terms.fold(first, |s, t| t + s),
        None => 0.0,
    };
    if s != 0.0 {
        s
    } else if all_neg {
        -0.0
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn raw(x: &DMatrix<f64>) -> Vec<u64> {
        x.iter().map(|v| v.to_bits()).collect()
    }

    /// gsat's matrices for d inputs and ni squashed entries.
    fn matrices(d: usize, ni: usize) -> Vec<Select> {
        let p = Select::new(DMatrix::from_fn(2 * d, d, |r, c| {
            [0.0, 1.0, 3.0][(r == c) as usize + 2 * (r == c + d) as usize]
        }));
        let p2 = Select::new(DMatrix::from_fn(ni, 2 * ni, |r, c| {
            if c == r || c == r + ni { 1.0 } else { 0.0 }
        }));
        let qm = Select::new(DMatrix::from_fn(d, 2 * d, |r, c| {
            [0.0, 1.0, 3.0][(c == r) as usize + 2 * (c == r + d) as usize]
        }));
        vec![
            p.kron(&p),
            p2.kron(&p2),
            p2.kron(&qm),
            p2.transpose(),
            p,
            p2,
            qm,
        ]
    }

    #[test]
    fn the_bits_of_nalgebra_with_signed_zeros() {
        let mut rng = Rng::new(31);
        let vals = [
            0.0,
            -0.0,
            -0.0,
            1.5,
            -1.5,
            -2.25,
            3.0,
            2.0f64.powi(-1074),
            -1e-300,
        ];
        for (d, ni) in [(3, 1), (4, 2), (6, 1), (2, 2)] {
            for s in matrices(d, ni) {
                for cols in [1, 4, 9] {
                    for _ in 0..40 {
                        // mostly zeros, many of them −0, some columns and rows all sign-negative
                        let mut pick = || {
                            let u = rng.next_u64();
                            if u % 3 == 0 {
                                vals[(u / 3 % vals.len() as u64) as usize]
                            } else {
                                -0.0
                            }
                        };
                        let x = DMatrix::from_fn(s.dense().ncols(), cols, |_, _| pick());
                        assert_eq!(
                            raw(&s.left(&x)),
                            raw(&(s.dense() * &x)),
                            "S X, d={d} ni={ni}"
                        );
                        let y = DMatrix::from_fn(cols, s.dense().nrows(), |_, _| pick());
                        assert_eq!(
                            raw(&s.right(&y)),
                            raw(&(&y * s.dense())),
                            "X S, d={d} ni={ni}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn non_finite_entries_give_nalgebras_nan() {
        let s = &matrices(2, 1)[4];
        // P = [I; 3I] (4 x 2): row 0 of P X reads x_10 with a +0 coefficient, NaN by nalgebra
        let mut x = DMatrix::zeros(2, 2);
        x[(1, 0)] = f64::INFINITY;
        let want = s.dense() * &x;
        assert!(want[(0, 0)].is_nan());
        assert_eq!(raw(&s.left(&x)), raw(&want));
    }
}
