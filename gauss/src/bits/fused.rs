//! Fused multiply-adds (one rounding per term) for code that must reproduce the bits of
//! nalgebra's products: nalgebra hands products whose rows, inner dimension and columns all
//! exceed 5 to matrixmultiply, whose kernels fuse every multiply-add on CPUs with FMA (x86-64
//! with AVX-512 or AVX2 + FMA, aarch64) and round each product elsewhere (wasm, older x86-64).
//! [`nalgebra_fuses`] asks nalgebra once which of the two happens here; the loops below use the
//! CPU's FMA instruction where it has one (without it, x86-64 before FMA or wasm, the same
//! values come from the software `mul_add`, slowly — but there nalgebra does not fuse).

use nalgebra::DMatrix;
use std::sync::OnceLock;

/// nalgebra's small-matrix limit: a product goes to matrixmultiply when its rows, inner
/// dimension and columns all exceed this (nalgebra 0.35 `gemm_uninit`, `SMALL_DIM`).
pub const SMALL_DIM: usize = 5;
/// matrixmultiply sums the inner dimension in blocks of 256 (its `D_KC`); beyond one block its
/// sums are associated differently.
pub const ONE_BLOCK: usize = 256;

/// Whether nalgebra's large products (those it hands to matrixmultiply) fuse multiply and add,
/// found once by a product whose result tells: `−1·1 + (1+2⁻³⁰)(1−2⁻³⁰)` is 0 with a rounded
/// product and −2⁻⁶⁰ with a fused one.
pub fn nalgebra_fuses() -> bool {
    static FUSES: OnceLock<bool> = OnceLock::new();
    *FUSES.get_or_init(|| {
        let (a, b) = probe();
        (&a * &b)[(0, 0)] != 0.0
    })
}

/// Two 6 x 6 matrices whose product's entry (0, 0) is `−1·1 + (1+2⁻³⁰)(1−2⁻³⁰)`: 0 when each
/// product is rounded, −2⁻⁶⁰ when they are fused.
pub fn probe() -> (DMatrix<f64>, DMatrix<f64>) {
    let e = 2f64.powi(-30);
    let mut a = DMatrix::<f64>::zeros(6, 6);
    let mut b = DMatrix::<f64>::zeros(6, 6);
    a[(0, 0)] = -1.0;
    a[(0, 1)] = 1.0 + e;
    b[(0, 0)] = 1.0;
    b[(1, 0)] = 1.0 - e;
    (a, b)
}

/// Whether a product of these sizes sums each entry as one chain over the inner index (nalgebra's
/// own loop, or matrixmultiply within one block), which the sparse products reproduce.
pub fn one_chain(m: usize, k: usize, p: usize) -> bool {
    k <= ONE_BLOCK || m <= SMALL_DIM || k <= SMALL_DIM || p <= SMALL_DIM
}

/// `y[a] = fma(m[a], x, y[a])` for every a < min(len y, len m).
pub fn fma_axpy(y: &mut [f64], m: &[f64], x: f64) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has FMA.
        return unsafe { fma_axpy_x86(y, m, x) };
    }
    fma_axpy_plain(y, m, x)
}

#[inline(always)]
fn fma_axpy_plain(y: &mut [f64], m: &[f64], x: f64) {
    for (ya, ma) in y.iter_mut().zip(m) {
        *ya = ma.mul_add(x, *ya);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "fma")]
fn fma_axpy_x86(y: &mut [f64], m: &[f64], x: f64) {
    fma_axpy_plain(y, m, x)
}

/// One term `y[a] (+)= m[a] x` of a sum along a contiguous row of products: the first term
/// (`first`) is the rounded product, the later ones are added with a rounded product and a
/// rounded add, or fused (`fuse`).
#[inline]
pub fn axpy_term(y: &mut [f64], m: &[f64], x: f64, first: bool, fuse: bool) {
    if first {
        for (ya, ma) in y.iter_mut().zip(m) {
            *ya = *ma * x;
        }
    } else if fuse {
        fma_axpy(y, m, x);
    } else {
        for (ya, ma) in y.iter_mut().zip(m) {
            *ya += *ma * x;
        }
    }
}

/// One term of a column-major product along all its columns:
/// `c[i + j m] = fma(a, b[l + j k], c[i + j m])` for every column j (c has m rows, b k rows).
pub fn fma_row_term(c: &mut [f64], m: usize, i: usize, b: &[f64], k: usize, l: usize, a: f64) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU has FMA.
        return unsafe { fma_row_term_x86(c, m, i, b, k, l, a) };
    }
    fma_row_term_plain(c, m, i, b, k, l, a)
}

#[inline(always)]
fn fma_row_term_plain(c: &mut [f64], m: usize, i: usize, b: &[f64], k: usize, l: usize, a: f64) {
    for (cj, bj) in c.chunks_exact_mut(m).zip(b.chunks_exact(k)) {
        cj[i] = a.mul_add(bj[l], cj[i]);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "fma")]
fn fma_row_term_x86(c: &mut [f64], m: usize, i: usize, b: &[f64], k: usize, l: usize, a: f64) {
    fma_row_term_plain(c, m, i, b, k, l, a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_rounding_per_term() {
        // (1+2⁻³⁰)(1−2⁻³⁰) − 1 = −2⁻⁶⁰ exactly; a rounded product would give 0.
        let e = 2f64.powi(-30);
        let mut y = vec![-1.0, 2.0];
        super::fma_axpy(&mut y, &[1.0 + e, 0.5], 1.0 - e);
        assert_eq!(y[0], -(2f64.powi(-60)));
        assert_eq!(y[1], 2.0 + 0.5 * (1.0 - e));
        // c (2 x 2) row 1 += (1+2⁻³⁰) b (2 x 2) row 0
        let mut c = vec![0.0, -1.0, 0.0, -1.0];
        super::fma_row_term(&mut c, 2, 1, &[1.0 - e, 7.0, 1.0 - e, 7.0], 2, 0, 1.0 + e);
        assert_eq!(c, vec![0.0, -(2f64.powi(-60)), 0.0, -(2f64.powi(-60))]);
    }

    /// The copied constants still describe the nalgebra and matrixmultiply in the lock file:
    /// products up to [`SMALL_DIM`] in every dimension stay in nalgebra's own loop (the probe
    /// rounds there even where larger products fuse), and matrixmultiply sums the inner
    /// dimension in blocks of [`ONE_BLOCK`] (1 plus terms of 2⁻⁵³ stays 1 within a block, ties
    /// to even; terms in a block of their own add up first and show).
    #[test]
    fn the_copied_constants_match_the_dependencies() {
        let (a, b) = probe();
        let small = |m: &DMatrix<f64>| m.view((0, 0), (SMALL_DIM, SMALL_DIM)).into_owned();
        assert_eq!(
            (&small(&a) * &small(&b))[(0, 0)],
            0.0,
            "a product of {SMALL_DIM} x {SMALL_DIM} fused"
        );
        let tiny = 2f64.powi(-53);
        // 1 at l = 0 and 128 terms of 2⁻⁵³ at l in `from..from + 128`, in a 6 x 512 x 6 product
        let entry = |from: usize| {
            let k = 2 * ONE_BLOCK;
            let mut a = DMatrix::<f64>::zeros(SMALL_DIM + 1, k);
            let b = DMatrix::<f64>::from_element(k, SMALL_DIM + 1, 1.0);
            a[(0, 0)] = 1.0;
            for l in from..from + 128 {
                a[(0, l)] = tiny;
            }
            (&a * &b)[(0, 0)]
        };
        // within the first block (a block of 128 or less would show them)
        assert_eq!(
            entry(ONE_BLOCK - 128),
            1.0,
            "matrixmultiply's block is shorter than {ONE_BLOCK}"
        );
        // in the second block (a block longer than ONE_BLOCK would swallow them)
        assert_eq!(
            entry(ONE_BLOCK),
            1.0 + 128.0 * tiny,
            "matrixmultiply's block is longer than {ONE_BLOCK}"
        );
    }
}
