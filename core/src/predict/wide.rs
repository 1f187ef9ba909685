//! The joint's chain rule along its wide dimension, the P policy parameters (pilco
//! `propagated.m`, `fillIn`), in transposed layout: a Jacobian's row over P (strided in the
//! column-major F² x P matrices) is a contiguous column of its transpose, so every product below
//! runs its terms along whole contiguous columns.
//!
//! * [`mul_t`]: (A B)ᵀ from A (m x k) and Bᵀ (P x k).
//! * [`dq_t`]: the cross covariance q = S_ji C (|j| x |k|) without its Kronecker matrices:
//!   vec(q) = (I_k ⊗ S_ji) vec(C), so `dq = (I_k ⊗ S_ji) dC + (Cᵀ ⊗ I_j) d vec(S_ji)`. The two
//!   factors are mostly zeros ((I_k ⊗ S_ji) has |k||j| x |k||i| entries of which |k||j||i| can be
//!   non-zero, (Cᵀ ⊗ I_j) |k||j| x |i||j| of which |k||j||i|); only those terms are formed.
//!
//! **The bits of nalgebra's products.** Each entry's terms are added in the order nalgebra's
//! product (of the explicit matrices) adds them, ascending inner index, with the same rounding:
//! nalgebra hands products whose rows, inner dimension and columns all exceed 5 to
//! matrixmultiply, whose kernels fuse each multiply-add on CPUs with FMA; smaller products it
//! sums with a rounded product and a rounded add. [`fuses`] asks nalgebra once which of the two
//! its big products do here. A term whose Kronecker entry is a structural zero adds `0·x`, which
//! changes no finite sum, so the results are nalgebra's bits up to the sign of an exact zero
//! (tests below).
//!
//! Layouts: column-major throughout; vec(S_ji) rows `a + c|j|` (a in j, c in i), vec(q) rows
//! `a + b|j|` (b in k), C is |i| x |k|.

use pilco_gauss::DMatrix;
use std::sync::OnceLock;

/// nalgebra's small-matrix limit: a product goes to matrixmultiply when its rows, inner
/// dimension and columns all exceed this (nalgebra 0.35 `gemm_uninit`, `SMALL_DIM`).
const SMALL_DIM: usize = 5;
/// matrixmultiply sums the inner dimension in blocks of 256 (its `D_KC`); beyond one block its
/// sums are associated differently, so larger products keep nalgebra's own product.
const ONE_BLOCK: usize = 256;

/// Whether nalgebra's large products (those it hands to matrixmultiply) fuse multiply and add,
/// found once by a product whose result tells: `−1·1 + (1+2⁻³⁰)(1−2⁻³⁰)` is 0 with a rounded
/// product and −2⁻⁶⁰ with a fused one.
pub fn fuses() -> bool {
    static FUSES: OnceLock<bool> = OnceLock::new();
    *FUSES.get_or_init(|| {
        let e = 2f64.powi(-30);
        let mut a = DMatrix::<f64>::zeros(6, 6);
        let mut b = DMatrix::<f64>::zeros(6, 6);
        a[(0, 0)] = -1.0;
        a[(0, 1)] = 1.0 + e;
        b[(0, 0)] = 1.0;
        b[(1, 0)] = 1.0 - e;
        (&a * &b)[(0, 0)] != 0.0
    })
}

/// How one of the two products rounds: fused where nalgebra's product of the explicit
/// Kronecker matrix (`rows` x `inner` times `inner` x `cols`) would be.
fn fused(rows: usize, inner: usize, cols: usize) -> bool {
    rows > SMALL_DIM && inner > SMALL_DIM && cols > SMALL_DIM && fuses()
}

/// Column r of a P-row matrix.
fn col(m: &DMatrix<f64>, r: usize) -> &[f64] {
    &m.as_slice()[r * m.nrows()..(r + 1) * m.nrows()]
}

/// (A B)ᵀ (P x m) for A (m x k) and `bt` = Bᵀ (P x k), with the bits of nalgebra's `a * b`;
/// None beyond one of matrixmultiply's blocks (k > 256).
pub fn mul_t(a: &DMatrix<f64>, bt: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let (m, k) = a.shape();
    let p = bt.nrows();
    debug_assert_eq!(bt.ncols(), k);
    if k > ONE_BLOCK {
        return None;
    }
    let fuse = fused(m, k, p);
    let mut out = DMatrix::zeros(p, m);
    for i in 0..m {
        let y = &mut out.as_mut_slice()[i * p..(i + 1) * p];
        for l in 0..k {
            step(y, col(bt, l), a[(i, l)], l == 0, fuse);
        }
    }
    Some(out)
}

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
                step(y, col(dct, cc + b * ni), sji[(a, cc)], cc == 0, f1);
            }
            if let Some(dst) = dst {
                // (Cᵀ ⊗ I_j) dS: row a + b|j| sums C[e, b] dS[a + e|j|] over e ascending.
                for e in 0..ni {
                    step(&mut second, col(dst, a + e * nj), c[(e, b)], e == 0, f2);
                }
                for (o, s) in y.iter_mut().zip(&second) {
                    *o += *s;
                }
            }
        }
    }
    Some(out)
}

/// One term `y[a] (+)= m[a] x` for every a.
fn step(y: &mut [f64], m: &[f64], x: f64, first: bool, fuse: bool) {
    if first {
        for (ya, ma) in y.iter_mut().zip(m) {
            *ya = *ma * x;
        }
    } else if fuse {
        pilco_gauss::fused::fma_axpy(y, m, x);
    } else {
        for (ya, ma) in y.iter_mut().zip(m) {
            *ya += *ma * x;
        }
    }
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
    fn the_bits_of_nalgebras_products() {
        let mut rng = Rng::new(6);
        // (m, k, P): the joint's products with the parameter Jacobians, and shapes on both
        // sides of nalgebra's limit of 5 in every dimension.
        for (m, k, p) in [
            (1, 2, 302),
            (2, 3, 302),
            (4, 9, 302),
            (6, 9, 302),
            (6, 3, 302),
            (6, 9, 5),
            (5, 9, 40),
            (9, 36, 152),
            (12, 6, 6),
        ] {
            let a = DMatrix::from_fn(m, k, |_, _| rng.normal());
            let b = DMatrix::from_fn(k, p, |_, _| rng.normal());
            let want = &a * &b;
            let got = mul_t(&a, &b.transpose()).expect("one block").transpose();
            assert_eq!(got.shape(), want.shape());
            for (g, w) in got.iter().zip(want.iter()) {
                assert!(
                    g.to_bits() == w.to_bits() || (*g == 0.0 && *w == 0.0),
                    "{m} {k} {p}: {g:e} against {w:e}"
                );
            }
        }
    }

    #[test]
    fn beyond_one_block_the_caller_multiplies() {
        let z = |r, c| DMatrix::<f64>::zeros(r, c);
        assert!(dq_t(&z(16, 16), &z(16, 1), &z(3, 16), None).is_some());
        assert!(dq_t(&z(17, 16), &z(16, 1), &z(3, 16), None).is_none());
        assert!(dq_t(&z(2, 3), &z(3, 90), &z(3, 270), None).is_none());
        assert!(mul_t(&z(3, 256), &z(7, 256)).is_some());
        assert!(mul_t(&z(3, 257), &z(7, 257)).is_none());
    }
}
