//! Products of a small matrix with a wide one (the parameter Jacobians: a few rows times
//! hundreds of parameter columns), written for speed and for the same bits as nalgebra.
//!
//! nalgebra multiplies matrices with a dimension of 5 or less column by column, each entry
//! summed over the inner index in ascending order starting from its first product
//! (`c_ij = (a_i0 b_0j + a_i1 b_1j) + …`). [`mul`] forms the same sums in the same order but
//! leaves out the terms whose factor from `a`, or whose whole row of `b`, is zero — structural
//! zeros of the chain rule (the joint [x; u]'s Jacobians are zero in most rows). Leaving out a
//! term `a·0` or `0·b` does not change a finite sum; only an entry with no non-zero term at
//! all is +0 where nalgebra may give −0.

use nalgebra::DMatrix;

/// A B for A (m x k), B (k x p). When m <= 5 or k <= 5 (or p <= 5) the same bits as `a * b`
/// (up to the sign of a zero); beyond, where nalgebra hands over to a blocked gemm, the same
/// sums in ascending order, equal up to rounding.
pub fn mul(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let (m, k) = a.shape();
    assert_eq!(k, b.nrows(), "small::mul: inner dimensions differ");
    let p = b.ncols();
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
    // changes only a −0.
    let terms: Vec<(usize, usize, f64)> = (0..k)
        .filter(|&l| (0..m).any(|i| a[(i, l)] != 0.0) && row_nonzero(l))
        .flat_map(|l| (0..m).map(move |i| (l, i)))
        .filter_map(|(l, i)| (a[(i, l)] != 0.0).then_some((l, i, a[(i, l)])))
        .collect();
    // Term by term along whole rows: the columns are independent, so the additions pipeline
    // (column by column each entry would wait for its previous term).
    let cs = c.as_mut_slice();
    for &(l, i, ail) in &terms {
        for (cj, bj) in cs.chunks_exact_mut(m).zip(bs.chunks_exact(k)) {
            cj[i] += ail * bj[l];
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn the_same_bits_as_nalgebra() {
        let mut rng = Rng::new(8);
        for (m, k, p) in [
            (1, 3, 302),
            (1, 9, 302),
            (3, 9, 40),
            (2, 3, 17),
            (2, 2, 5),
            (4, 1, 9),
            (3, 9, 302),
            (9, 2, 1),
        ] {
            let mut a = DMatrix::from_fn(m, k, |_, _| rng.normal());
            let mut b = DMatrix::from_fn(k, p, |_, _| rng.normal());
            // structural zeros: a zero row of B, zero entries of A
            b.row_mut(k / 2).fill(0.0);
            a[(0, k - 1)] = 0.0;
            let want = &a * &b;
            let got = mul(&a, &b);
            // bits, with −0 read as +0
            let bits = |x: &DMatrix<f64>| x.iter().map(|v| (v + 0.0).to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&got), bits(&want), "m={m} k={k} p={p}");
        }
    }
}
