//! Computing natively with the bits a plugin gets: [`as_plugin`] runs a closure so that the
//! Gaussian blocks inside it give, on this CPU, the bits the same blocks give in the sandbox
//! (wasm32). The host runs a policy's whole RBF call this way on the plugin's behalf
//! (`pilco:plugin/kernels` `rbf-moments`, `host/src/plugin/kernels/rbf.rs`).
//!
//! Natively and in wasm the blocks run the same Rust; only two things differ:
//! * nalgebra hands products whose rows, inner dimension and columns all exceed 5 to
//!   matrixmultiply, which fuses multiply and add on CPUs with FMA ([`crate::bits::fused`]) and
//!   rounds every product in wasm. Inside [`as_plugin`], [`mul`] forms such products with a
//!   rounded product and a rounded add per term, in matrixmultiply's order (each entry one
//!   chain over the inner index from +0, in blocks of 256 added one after the other), and
//!   [`crate::bits::fused::product_fuses`] says false, so the sparse products reproduce that too;
//! * with the `parallel` feature the n² kernel splits each pair's rows between threads; inside
//!   [`as_plugin`] it runs one block of rows per pair, as a plugin does
//!   ([`crate::kernel::offload::pair_kernels_serial`]).
//!
//! Outside [`as_plugin`] (and always in wasm) [`mul`] is nalgebra's `a * b`.

use crate::bits::fused::{ONE_BLOCK, SMALL_DIM, nalgebra_fuses};
use nalgebra::DMatrix;
use std::cell::Cell;

thread_local! {
    static AS_PLUGIN: Cell<bool> = const { Cell::new(false) };
}

/// Run `f` with a plugin's bits on this thread (see the module's doc). Nests; the previous
/// state comes back when `f` returns or unwinds.
pub fn as_plugin<T>(f: impl FnOnce() -> T) -> T {
    struct Restore(bool);
    impl Drop for Restore {
        fn drop(&mut self) {
            AS_PLUGIN.with(|c| c.set(self.0));
        }
    }
    let _restore = Restore(AS_PLUGIN.with(|c| c.replace(true)));
    f()
}

/// Whether this thread is inside [`as_plugin`].
pub fn active() -> bool {
    AS_PLUGIN.with(|c| c.get())
}

/// `a * b` (m x k times k x p) with the bits nalgebra gives in a plugin: nalgebra's own product,
/// except inside [`as_plugin`] on a CPU where nalgebra's large products fuse.
pub fn mul(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let (m, k) = a.shape();
    let p = b.ncols();
    if m > SMALL_DIM && k > SMALL_DIM && p > SMALL_DIM && active() && nalgebra_fuses() {
        unfused(a, b)
    } else {
        a * b
    }
}

/// How nalgebra's product of an `m` x `k` matrix with a `k` x `p` one rounds its terms: fused
/// (true) or not. Only meaningful for k <= [`ONE_BLOCK`] when all three exceed [`SMALL_DIM`].
/// Inside [`crate::bits::portable::as_plugin`] the answer is a plugin's: never fused.
pub fn product_fuses(m: usize, k: usize, p: usize) -> bool {
    m > SMALL_DIM && k > SMALL_DIM && p > SMALL_DIM && nalgebra_fuses() && !active()
}

/// matrixmultiply's product without FMA, as wasm runs it: each entry sums its inner index in
/// blocks of [`ONE_BLOCK`], each block from +0 in ascending order with a rounded product and a
/// rounded add per term; the first block's sum is the entry, later ones are added to it.
fn unfused(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let (m, k) = a.shape();
    assert_eq!(k, b.nrows(), "portable::mul: inner dimensions differ");
    let p = b.ncols();
    let mut c = DMatrix::zeros(m, p);
    let (asl, bsl) = (a.as_slice(), b.as_slice());
    let mut acc = vec![0.0; m];
    for (j, cj) in c.as_mut_slice().chunks_exact_mut(m).enumerate() {
        let bj = &bsl[j * k..(j + 1) * k];
        for (block, start) in (0..k).step_by(ONE_BLOCK).enumerate() {
            acc.fill(0.0);
            for (l, blj) in bj.iter().enumerate().skip(start).take(ONE_BLOCK) {
                for (ai, acc) in asl[l * m..(l + 1) * m].iter().zip(acc.iter_mut()) {
                    *acc += ai * blj;
                }
            }
            if block == 0 {
                cj.copy_from_slice(&acc);
            } else {
                for (c, acc) in cj.iter_mut().zip(&acc) {
                    *c += acc;
                }
            }
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn random(rng: &mut Rng, r: usize, c: usize) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |_, _| rng.normal())
    }

    #[test]
    fn the_scope_nests_and_restores() {
        assert!(!active());
        as_plugin(|| {
            assert!(active());
            as_plugin(|| assert!(active()));
            assert!(active());
        });
        assert!(!active());
        let caught = std::panic::catch_unwind(|| as_plugin(|| panic!("inside")));
        assert!(caught.is_err());
        assert!(!active(), "an unwinding closure leaves the scope");
    }

    #[test]
    fn large_products_round_every_term_inside_the_scope() {
        // row 0 of A times column 0 of B: −1·1 + (1+2⁻³⁰)(1−2⁻³⁰) is 0 rounded, −2⁻⁶⁰ fused
        let (a, b) = crate::bits::fused::probe();
        assert_eq!(as_plugin(|| mul(&a, &b))[(0, 0)], 0.0);
        let outside = mul(&a, &b)[(0, 0)];
        assert_eq!(outside == 0.0, !nalgebra_fuses());
    }

    #[test]
    fn without_fma_the_sums_are_matrixmultiplys() {
        // Where nalgebra's products do not fuse (or for shapes it keeps), `unfused` must be
        // exactly nalgebra's product; where they fuse, it must differ only by rounding.
        let mut rng = Rng::new(11);
        for (m, k, p) in [(6, 6, 6), (7, 24, 144), (9, 300, 8), (6, 513, 7)] {
            let (a, b) = (random(&mut rng, m, k), random(&mut rng, k, p));
            let (got, want) = (unfused(&a, &b), &a * &b);
            if nalgebra_fuses() {
                assert!((&got - &want).amax() <= 1e-12 * want.amax(), "{m}x{k}x{p}");
            } else {
                let bits = |x: &DMatrix<f64>| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&got), bits(&want), "{m}x{k}x{p}");
            }
        }
        // the blocks of 256: one chain would give 1e16 − 1e16 + 1 = 1; in two blocks the 1 is
        // lost in the second block's −1e16 + 1 (the spacing of doubles there is 2)
        let mut a = DMatrix::<f64>::zeros(6, 512);
        let b = DMatrix::<f64>::from_element(512, 6, 1.0);
        a[(0, 0)] = 1e16;
        a[(0, 256)] = -1e16;
        a[(0, 257)] = 1.0;
        let one_chain: f64 = (0..512).fold(0.0, |s, l| s + a[(0, l)]);
        assert_eq!(one_chain, 1.0);
        assert_eq!(unfused(&a, &b)[(0, 0)], 0.0);
    }
}
