//! Products of sparse small matrices with others, with nalgebra's bits: the chain rule's
//! structural zeros (the joint [x; u]'s Jacobians are zero in most rows, the squash's small
//! Jacobians reach a few of them).
//!
//! nalgebra sums each entry of a product over the inner index in ascending order, starting from
//! its first product: with a rounded product and a rounded add (matrices with a dimension of 5 or
//! less, or CPUs without FMA), or with fused multiply-adds (matrixmultiply on CPUs with FMA;
//! [`crate::bits::fused`] tells which). [`mul`] and [`mul_t`] (B transposed) form the same sums
//! in the same order with the same rounding but leave out the terms with a zero factor. Leaving
//! out a term `a·0` or `0·b` does not change a finite sum; only an entry with no non-zero term at
//! all is +0 where nalgebra may give −0. Where matrixmultiply would split the inner dimension
//! into blocks (all dimensions above 5 and more than 256 inner terms), both call nalgebra.

use crate::bits::fused;
use nalgebra::DMatrix;

/// A B for A (m x k), B (k x p), skipping A's zeros and B's zero rows: for A with few non-zeros
/// (or B with zero rows) and many columns p. The same bits as `a * b` (up to the sign of a zero).
pub fn mul(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let (m, k) = a.shape();
    assert_eq!(k, b.nrows(), "small::mul: inner dimensions differ");
    let p = b.ncols();
    if !fused::one_chain(m, k, p) {
        return nalgebra_mul(a, b);
    }
    let fuse = crate::bits::portable::product_fuses(m, k, p);
    let mut c = DMatrix::zeros(m, p);
    if k == 0 || m == 0 || p == 0 {
        return c;
    }
    let bs = b.as_slice();
    // The terms that can contribute: a_il != 0 where row l of B is not all zero (a strided
    // scan of B's row, stopping at its first non-zero, and only for the columns of A with a
    // non-zero: the chain rule's A has few).
    let row_nonzero = |l: usize| bs[l..].iter().step_by(k).any(|v| *v != 0.0);
    // The non-zero terms (l, i, a_il) in ascending l: each entry of a column receives its
    // terms in the order nalgebra adds them; starting from 0 instead of the first term
    // changes only a −0 (and fma(a, b, 0) is the rounded product).
    let terms: Vec<(usize, usize, f64)> = (0..k)
        .filter(|&l| (0..m).any(|i| a[(i, l)] != 0.0) && row_nonzero(l))
        .flat_map(|l| (0..m).map(move |i| (l, i)))
        .filter_map(|(l, i)| (a[(i, l)] != 0.0).then_some((l, i, a[(i, l)])))
        .collect();
    // Term by term along whole rows: the columns are independent, so the additions pipeline
    // (column by column each entry would wait for its previous term).
    let cs = c.as_mut_slice();
    if fuse {
        for &(l, i, ail) in &terms {
            fused::fma_row_term(cs, m, i, bs, k, l, ail);
        }
        return c;
    }
    for &(l, i, ail) in &terms {
        for (cj, bj) in cs.chunks_exact_mut(m).zip(bs.chunks_exact(k)) {
            cj[i] += ail * bj[l];
        }
    }
    c
}

/// nalgebra's own product (a plugin's, inside [`crate::bits::portable::as_plugin`]), out of the hot
/// path.
#[cold]
#[inline(never)]
fn nalgebra_mul(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    crate::bits::portable::mul(a, b)
}

/// (A B)ᵀ (P x m) for A (m x k) and `bt` = Bᵀ (P x k), skipping A's zeros and B's zero rows
/// (Bᵀ's zero columns): the chain rule's products with wide Jacobians kept transposed, so that
/// every term runs along a contiguous column of P. The same bits as `(a * b)ᵀ` (up to the sign
/// of a zero).
pub fn mul_t(a: &DMatrix<f64>, bt: &DMatrix<f64>) -> DMatrix<f64> {
    let (m, k) = a.shape();
    assert_eq!(k, bt.ncols(), "small::mul_t: inner dimensions differ");
    let p = bt.nrows();
    if !fused::one_chain(m, k, p) {
        return nalgebra_mul(a, &bt.transpose()).transpose();
    }
    let fuse = crate::bits::portable::product_fuses(m, k, p);
    let mut out = DMatrix::zeros(p, m);
    if p == 0 {
        return out;
    }
    let bs = bt.as_slice();
    let col = |l: usize| &bs[l * p..(l + 1) * p];
    // Terms can come only from the columns of A with a non-zero whose row of B is not all zero.
    let all_zero = |x: &[f64]| {
        x.chunks(16)
            .all(|c| c.iter().fold(true, |z, v| z & (*v == 0.0)))
    };
    let live: Vec<bool> = (0..k)
        .map(|l| (0..m).any(|i| a[(i, l)] != 0.0) && !all_zero(col(l)))
        .collect();
    for (i, y) in out.as_mut_slice().chunks_exact_mut(p).enumerate() {
        // Row i of A B: Σ_l a_il B[l, :] over the non-zero terms, l ascending, starting from
        // the first of them (a row with none stays +0 where nalgebra may give −0).
        let mut first = true;
        for l in (0..k).filter(|&l| live[l] && a[(i, l)] != 0.0) {
            fused::axpy_term(y, col(l), a[(i, l)], first, fuse);
            first = false;
        }
    }
    out
}

/// (A B)ᵀ (P x m) for A (m x k) and B (k x P) given by its rows, each a contiguous slice of P
/// entries or `None` for a row of zeros: the chain rule's products whose wide factor is a
/// stack of rows of other Jacobians (kept transposed, so every row is a contiguous column)
/// and zeros, without building the stack. The same bits as `(mul(a, b))ᵀ`, −0 included: each
/// entry starts from +0 and adds its terms in ascending l as [`mul`] does.
pub fn mul_rows(a: &DMatrix<f64>, rows: &[Option<&[f64]>], p: usize) -> DMatrix<f64> {
    let (m, k) = a.shape();
    assert_eq!(k, rows.len(), "small::mul_rows: inner dimensions differ");
    assert!(
        rows.iter().flatten().all(|r| r.len() == p),
        "small::mul_rows: a row of B is not P long"
    );
    if !fused::one_chain(m, k, p) {
        let b = DMatrix::from_fn(k, p, |l, j| rows[l].map_or(0.0, |r| r[j]));
        return nalgebra_mul(a, &b).transpose();
    }
    let fuse = crate::bits::portable::product_fuses(m, k, p);
    let mut out = DMatrix::zeros(p, m);
    if p == 0 {
        return out;
    }
    // As in `mul`: a row of B counts when it has a non-zero entry (−0 counts as zero).
    let live: Vec<Option<&[f64]>> = rows
        .iter()
        .map(|r| r.filter(|r| r.iter().any(|v| *v != 0.0)))
        .collect();
    for (i, y) in out.as_mut_slice().chunks_exact_mut(p).enumerate() {
        for (l, row) in live.iter().enumerate() {
            if let Some(row) = row
                && a[(i, l)] != 0.0
            {
                fused::axpy_term(y, row, a[(i, l)], false, fuse);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// Bits, with −0 read as +0.
    fn bits(x: &DMatrix<f64>) -> Vec<u64> {
        x.iter().map(|v| (v + 0.0).to_bits()).collect()
    }

    #[test]
    fn the_same_bits_as_nalgebra() {
        let mut rng = Rng::new(8);
        // shapes on both sides of nalgebra's limit of 5 in every dimension (fused products
        // where all exceed 5 on a CPU with FMA), and beyond one of matrixmultiply's blocks
        for (m, k, p) in [
            (1, 3, 302),
            (1, 9, 302),
            (3, 9, 40),
            (2, 3, 17),
            (2, 2, 5),
            (4, 1, 9),
            (3, 9, 302),
            (9, 2, 1),
            (6, 9, 302),
            (12, 36, 9),
            (36, 6, 6),
            (7, 300, 8),
        ] {
            let mut a = DMatrix::from_fn(m, k, |_, _| rng.normal());
            let mut b = DMatrix::from_fn(k, p, |_, _| rng.normal());
            // structural zeros: a zero row of B, zero entries of A
            b.row_mut(k / 2).fill(0.0);
            a[(0, k - 1)] = 0.0;
            let want = &a * &b;
            assert!(bits(&mul(&a, &b)) == bits(&want), "mul: m={m} k={k} p={p}");
            // B transposed, with a zero column of Bᵀ and one that A never reaches
            let want_t = (&a * &b).transpose();
            let got_t = mul_t(&a, &b.transpose());
            assert!(bits(&got_t) == bits(&want_t), "mul_t: m={m} k={k} p={p}");
            // B by its rows, the zero row as None; −0 included, the bits of `mul`
            let rows: Vec<Vec<f64>> = (0..k).map(|l| b.row(l).iter().copied().collect()).collect();
            let refs: Vec<Option<&[f64]>> = (0..k)
                .map(|l| (l != k / 2).then_some(&rows[l][..]))
                .collect();
            let got_r = mul_rows(&a, &refs, p);
            let want_r = mul(&a, &b).transpose();
            let raw = |x: &DMatrix<f64>| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert!(raw(&got_r) == raw(&want_r), "mul_rows: m={m} k={k} p={p}");
        }
    }
}
