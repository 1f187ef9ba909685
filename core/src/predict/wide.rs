//! The joint's chain rule along its wide dimension, the P policy parameters (pilco
//! `propagated.m`, `fillIn`), in transposed layout: a Jacobian's row over P (strided in the
//! column-major F² x P matrices) is a contiguous column of its transpose, so every product below
//! runs its terms along whole contiguous columns.
//!
//! * [`pilco_gauss::bits::small::mul_t`]: (A B)ᵀ from A (m x k) and Bᵀ (P x k).
//! * [`dq_t`]: the cross covariance q = S_ji C (|j| x |k|) without its Kronecker matrices:
//!   vec(q) = (I_k ⊗ S_ji) vec(C), so `dq = (I_k ⊗ S_ji) dC + (Cᵀ ⊗ I_j) d vec(S_ji)`. The two
//!   factors are mostly zeros ((I_k ⊗ S_ji) has |k||j| x |k||i| entries of which |k||j||i| can be
//!   non-zero, (Cᵀ ⊗ I_j) |k||j| x |i||j| of which |k||j||i|); only those terms are formed.
//!
//! **The bits of nalgebra's products.** Each entry's terms are added in the order nalgebra's
//! product (of the explicit matrices) adds them, ascending inner index, with the same rounding:
//! nalgebra hands products whose rows, inner dimension and columns all exceed 5 to
//! matrixmultiply, whose kernels fuse each multiply-add on CPUs with FMA; smaller products it
//! sums with a rounded product and a rounded add ([`pilco_gauss::bits::fused`] asks nalgebra once
//! which of the two its big products do here). A term whose Kronecker entry is a structural zero
//! adds `0·x`, which changes no finite sum, so the results are nalgebra's bits up to the sign of
//! an exact zero (tests below).
//!
//! Layouts: column-major throughout; vec(S_ji) rows `a + c|j|` (a in j, c in i), vec(q) rows
//! `a + b|j|` (b in k), C is |i| x |k|.

use pilco_gauss::DMatrix;
use pilco_gauss::bits::fused::{ONE_BLOCK, axpy_term};
use pilco_gauss::bits::portable::product_fuses as fused;
use pilco_gauss::layout::column as col;

/// `(I_k ⊗ S_ji) dC + (Cᵀ ⊗ I_j) dS`, transposed (P x |k||j|), from `dct` = dCᵀ (P x |k||i|) and
/// `dst` = dSᵀ, the rows of d vec(S_ji) (P x |i||j|; None: they are all zero, as for the
/// policy's own parameters). None where a product is beyond one of matrixmultiply's blocks:
/// the caller then multiplies the explicit matrices.
pub fn dq_t(
    sji: &DMatrix<f64>,
    c: &DMatrix<f64>,
    dct: &DMatrix<f64>,
    dst: Option<&DMatrix<f64>>,
) -> Option<DMatrix<f64>> {
    let (nj, ni) = sji.shape();
    let nk = c.ncols();
    let p = dct.nrows();
    debug_assert_eq!(c.nrows(), ni);
    debug_assert_eq!(dct.ncols(), nk * ni);
    let rows = nk * nj;
    if nk * ni > ONE_BLOCK || ni * nj > ONE_BLOCK {
        return None;
    }
    let (f1, f2) = (fused(rows, nk * ni, p), fused(rows, ni * nj, p));
    let mut out = DMatrix::zeros(p, rows);
    let mut second = vec![0.0; p];
    for b in 0..nk {
        for a in 0..nj {
            let y = &mut out.as_mut_slice()[(a + b * nj) * p..(a + b * nj + 1) * p];
            // (I ⊗ S_ji) dC: row a + b|j| sums S_ji[a, c] dC[c + b|i|] over c ascending.
            for cc in 0..ni {
                axpy_term(y, col(dct, cc + b * ni), sji[(a, cc)], cc == 0, f1);
            }
            if let Some(dst) = dst {
                // (Cᵀ ⊗ I_j) dS: row a + b|j| sums C[e, b] dS[a + e|j|] over e ascending.
                for e in 0..ni {
                    axpy_term(&mut second, col(dst, a + e * nj), c[(e, b)], e == 0, f2);
                }
                for (o, s) in y.iter_mut().zip(&second) {
                    *o += *s;
                }
            }
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use pilco_gauss::rng::Rng;

    /// The explicit Kronecker products, as the joint formed them before.
    fn reference(
        sji: &DMatrix<f64>,
        c: &DMatrix<f64>,
        dc: &DMatrix<f64>,
        ds: Option<&DMatrix<f64>>,
    ) -> DMatrix<f64> {
        let (nj, _) = sji.shape();
        let nk = c.ncols();
        let ss = DMatrix::<f64>::identity(nk, nk).kronecker(sji);
        let cc = c.transpose().kronecker(&DMatrix::<f64>::identity(nj, nj));
        match ds {
            Some(ds) => &ss * dc + &cc * ds,
            None => &ss * dc,
        }
    }

    #[test]
    fn the_bits_of_the_explicit_kronecker_products() {
        let mut rng = Rng::new(5);
        // (|k|, |i|, |j|, P): the double integrator's two fill-ins, the cart-pole's, and shapes
        // on both sides of nalgebra's limit of 5 in every dimension.
        for (nk, ni, nj, p) in [
            (1, 2, 2, 302),
            (2, 3, 3, 302),
            (2, 3, 3, 4),
            (1, 5, 6, 152),
            (4, 6, 7, 152),
            (3, 2, 6, 7),
            (6, 1, 1, 9),
            (2, 8, 9, 1),
            (5, 9, 12, 40),
        ] {
            let mut g = |r, c| DMatrix::from_fn(r, c, |_, _| rng.normal());
            let (sji, c, dc, ds) = (g(nj, ni), g(ni, nk), g(nk * ni, p), g(ni * nj, p));
            for with_ds in [true, false] {
                let want = reference(&sji, &c, &dc, with_ds.then_some(&ds));
                let dst = ds.transpose();
                let got = dq_t(&sji, &c, &dc.transpose(), with_ds.then_some(&dst))
                    .expect("within one block")
                    .transpose();
                assert_eq!(got.shape(), want.shape());
                for (g, w) in got.iter().zip(want.iter()) {
                    assert!(
                        g.to_bits() == w.to_bits() || (*g == 0.0 && *w == 0.0),
                        "{nk} {ni} {nj} {p} with dS {with_ds}: {g:e} against {w:e}"
                    );
                }
            }
        }
    }

    #[test]
    fn beyond_one_block_the_caller_multiplies() {
        let z = |r, c| DMatrix::<f64>::zeros(r, c);
        assert!(dq_t(&z(16, 16), &z(16, 1), &z(3, 16), None).is_some());
        assert!(dq_t(&z(17, 16), &z(16, 1), &z(3, 16), None).is_none());
        assert!(dq_t(&z(2, 3), &z(3, 90), &z(3, 270), None).is_none());
    }
}
