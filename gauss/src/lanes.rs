//! Eight f64 lanes as one value, for the fused n² kernel ([`crate::kernel_pass`]): one trait,
//! [`Lanes`], implemented with AVX-512 (one zmm register), AVX2 (two ymm registers) and plain
//! arrays. Every operation is lane-wise and IEEE-exact (no FMA, no
//! reassociation), so they all give the same bits as each other and as the scalar code.
//!
//! Safety: the AVX-512 and AVX2 types are only created inside functions compiled with those
//! target features, which [`crate::kernel_pass::block`] calls after detecting the features.

/// W f64 lanes.
pub(crate) trait Lanes: Copy {
    /// Lanes of one value (8, or 16 for [`Two`]).
    const W: usize;
    /// Whether the kernel should run two chunks side by side ([`Two`]): where registers are
    /// plenty (32 zmm, or 16 ymm holding half a chunk each) — not for SSE's 16 registers of
    /// two lanes.
    const PAIRS: bool = true;
    fn splat(x: f64) -> Self;
    /// The first W entries of x.
    fn load(x: &[f64]) -> Self;
    /// Into the first W entries of x.
    fn store(self, x: &mut [f64]);
    /// The first len < W entries of x, the other lanes 0.
    #[inline(always)]
    fn load_part(x: &[f64], len: usize) -> Self {
        let mut p = [0.0; 16];
        for (pl, xl) in p.iter_mut().zip(&x[..len]) {
            *pl = *xl;
        }
        Self::load(&p)
    }
    /// The first len < W lanes into the first len entries of x.
    #[inline(always)]
    fn store_part(self, x: &mut [f64], len: usize) {
        let mut p = [0.0; 16];
        self.store(&mut p);
        for (xl, pl) in x[..len].iter_mut().zip(p) {
            *xl = pl;
        }
    }
    fn add(self, o: Self) -> Self;
    fn sub(self, o: Self) -> Self;
    fn mul(self, o: Self) -> Self;
    /// `x.clamp(lo, hi)` per lane (a NaN stays NaN).
    fn clamp(self, lo: f64, hi: f64) -> Self;
    /// `f64::from_bits(((t.to_bits() − r.to_bits()) + 1023) << 52)` per lane: 2^n from the
    /// rounding trick of [`crate::fastexp::exp`].
    fn pow2_of_rounded(self, r: f64) -> Self;

    /// [`crate::fastexp::exp`] per lane, the same operations in the same order.
    #[inline(always)]
    fn exp(self) -> Self {
        use crate::fastexp::{LN2_HI, LN2_LO, LOG2E, ROUND, TAYLOR as C};
        let s = Self::splat;
        let x = self.clamp(-708.0, 709.0);
        let t = x.mul(s(LOG2E)).add(s(ROUND));
        let n = t.sub(s(ROUND));
        let r = x.sub(n.mul(s(LN2_HI))).sub(n.mul(s(LN2_LO)));
        let r2 = r.mul(r);
        let r4 = r2.mul(r2);
        let r8 = r4.mul(r4);
        // A nested fn, not a closure: a closure is compiled without the caller's target
        // features and does not inline its intrinsics (the AVX2 pass ran 6x slower so).
        #[inline(always)]
        fn lin<L: Lanes>(a: usize, r: L) -> L {
            L::splat(C[a]).add(L::splat(C[a + 1]).mul(r))
        }
        let q0 = lin(0, r).add(lin(2, r).mul(r2));
        let q1 = lin(4, r).add(lin(6, r).mul(r2));
        let q2 = lin(8, r).add(lin(10, r).mul(r2));
        let s0 = q0.add(q1.mul(r4));
        let s1 = q2.add(lin(12, r).mul(r4));
        let p = s0.add(s1.mul(r8));
        p.mul(t.pow2_of_rounded(ROUND))
    }
}

/// Two values of V side by side, every operation applied to both: two independent chains the
/// CPU can overlap (a lone chunk's exp is a chain of dependent operations that leaves the
/// vector units idle).
#[derive(Clone, Copy)]
pub(crate) struct Two<V>(pub V, pub V);

impl<V: Lanes> Lanes for Two<V> {
    const W: usize = 2 * V::W;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Two(V::splat(x), V::splat(x))
    }
    #[inline(always)]
    fn load(x: &[f64]) -> Self {
        Two(V::load(x), V::load(&x[V::W..]))
    }
    #[inline(always)]
    fn store(self, x: &mut [f64]) {
        self.0.store(x);
        self.1.store(&mut x[V::W..]);
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Two(self.0.add(o.0), self.1.add(o.1))
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Two(self.0.sub(o.0), self.1.sub(o.1))
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        Two(self.0.mul(o.0), self.1.mul(o.1))
    }
    #[inline(always)]
    fn clamp(self, lo: f64, hi: f64) -> Self {
        Two(self.0.clamp(lo, hi), self.1.clamp(lo, hi))
    }
    #[inline(always)]
    fn pow2_of_rounded(self, r: f64) -> Self {
        Two(self.0.pow2_of_rounded(r), self.1.pow2_of_rounded(r))
    }
}

/// Plain arrays: the portable version (and the reference the others equal).
#[derive(Clone, Copy)]
pub(crate) struct Plain([f64; 8]);

impl Lanes for Plain {
    const W: usize = 8;
    const PAIRS: bool = false;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Plain([x; 8])
    }
    #[inline(always)]
    fn load(x: &[f64]) -> Self {
        Plain(x[..8].try_into().expect("8 lanes"))
    }
    #[inline(always)]
    fn store(self, x: &mut [f64]) {
        x[..8].copy_from_slice(&self.0);
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Plain(std::array::from_fn(|l| self.0[l] + o.0[l]))
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Plain(std::array::from_fn(|l| self.0[l] - o.0[l]))
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        Plain(std::array::from_fn(|l| self.0[l] * o.0[l]))
    }
    #[inline(always)]
    fn clamp(self, lo: f64, hi: f64) -> Self {
        Plain(self.0.map(|x| x.clamp(lo, hi)))
    }
    #[inline(always)]
    fn pow2_of_rounded(self, r: f64) -> Self {
        Plain(self.0.map(|t| {
            let ni = (t.to_bits() as i64).wrapping_sub(r.to_bits() as i64);
            f64::from_bits(((ni + 1023) as u64) << 52)
        }))
    }
}

pub(crate) use x86::{Avx2, Avx512};

mod x86 {
    use super::Lanes;
    use std::arch::x86_64::*;

    /// One zmm register (AVX-512F/DQ).
    #[derive(Clone, Copy)]
    pub(crate) struct Avx512(__m512d);

    // SAFETY (all methods): values of this type exist only inside functions compiled with
    // avx512f, called after the feature was detected.
    impl Lanes for Avx512 {
        const W: usize = 8;
        #[inline(always)]
        fn splat(x: f64) -> Self {
            unsafe { Avx512(_mm512_set1_pd(x)) }
        }
        #[inline(always)]
        fn load(x: &[f64]) -> Self {
            unsafe { Avx512(_mm512_loadu_pd(x[..8].as_ptr())) }
        }
        #[inline(always)]
        fn store(self, x: &mut [f64]) {
            unsafe { _mm512_storeu_pd(x[..8].as_mut_ptr(), self.0) }
        }
        #[inline(always)]
        fn load_part(x: &[f64], len: usize) -> Self {
            let x = &x[..len.min(7)];
            unsafe { Avx512(_mm512_maskz_loadu_pd((1u8 << x.len()) - 1, x.as_ptr())) }
        }
        #[inline(always)]
        fn store_part(self, x: &mut [f64], len: usize) {
            let x = &mut x[..len.min(7)];
            unsafe { _mm512_mask_storeu_pd(x.as_mut_ptr(), (1u8 << x.len()) - 1, self.0) }
        }
        #[inline(always)]
        fn add(self, o: Self) -> Self {
            unsafe { Avx512(_mm512_add_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn sub(self, o: Self) -> Self {
            unsafe { Avx512(_mm512_sub_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn mul(self, o: Self) -> Self {
            unsafe { Avx512(_mm512_mul_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn clamp(self, lo: f64, hi: f64) -> Self {
            // max/min return their second operand when either is NaN: x goes second.
            unsafe {
                let y = _mm512_max_pd(_mm512_set1_pd(lo), self.0);
                Avx512(_mm512_min_pd(_mm512_set1_pd(hi), y))
            }
        }
        #[inline(always)]
        fn pow2_of_rounded(self, r: f64) -> Self {
            unsafe {
                let ni = _mm512_sub_epi64(
                    _mm512_castpd_si512(self.0),
                    _mm512_set1_epi64(r.to_bits() as i64),
                );
                let e = _mm512_add_epi64(ni, _mm512_set1_epi64(1023));
                Avx512(_mm512_castsi512_pd(_mm512_slli_epi64::<52>(e)))
            }
        }
    }

    /// Two ymm registers (AVX2).
    #[derive(Clone, Copy)]
    pub(crate) struct Avx2(__m256d, __m256d);

    // SAFETY (all methods): values of this type exist only inside functions compiled with
    // avx2, called after the feature was detected.
    impl Lanes for Avx2 {
        const W: usize = 8;
        #[inline(always)]
        fn splat(x: f64) -> Self {
            unsafe { Avx2(_mm256_set1_pd(x), _mm256_set1_pd(x)) }
        }
        #[inline(always)]
        fn load(x: &[f64]) -> Self {
            unsafe {
                Avx2(
                    _mm256_loadu_pd(x[..4].as_ptr()),
                    _mm256_loadu_pd(x[4..8].as_ptr()),
                )
            }
        }
        #[inline(always)]
        fn store(self, x: &mut [f64]) {
            unsafe {
                _mm256_storeu_pd(x[..4].as_mut_ptr(), self.0);
                _mm256_storeu_pd(x[4..8].as_mut_ptr(), self.1);
            }
        }
        #[inline(always)]
        fn add(self, o: Self) -> Self {
            unsafe { Avx2(_mm256_add_pd(self.0, o.0), _mm256_add_pd(self.1, o.1)) }
        }
        #[inline(always)]
        fn sub(self, o: Self) -> Self {
            unsafe { Avx2(_mm256_sub_pd(self.0, o.0), _mm256_sub_pd(self.1, o.1)) }
        }
        #[inline(always)]
        fn mul(self, o: Self) -> Self {
            unsafe { Avx2(_mm256_mul_pd(self.0, o.0), _mm256_mul_pd(self.1, o.1)) }
        }
        #[inline(always)]
        fn clamp(self, lo: f64, hi: f64) -> Self {
            unsafe {
                let (l, h) = (_mm256_set1_pd(lo), _mm256_set1_pd(hi));
                Avx2(
                    _mm256_min_pd(h, _mm256_max_pd(l, self.0)),
                    _mm256_min_pd(h, _mm256_max_pd(l, self.1)),
                )
            }
        }
        #[inline(always)]
        fn pow2_of_rounded(self, r: f64) -> Self {
            unsafe {
                let (rb, b) = (
                    _mm256_set1_epi64x(r.to_bits() as i64),
                    _mm256_set1_epi64x(1023),
                );
                // Written out, not as a closure (which would lack the avx2 feature).
                let e0 = _mm256_add_epi64(_mm256_sub_epi64(_mm256_castpd_si256(self.0), rb), b);
                let e1 = _mm256_add_epi64(_mm256_sub_epi64(_mm256_castpd_si256(self.1), rb), b);
                Avx2(
                    _mm256_castsi256_pd(_mm256_slli_epi64::<52>(e0)),
                    _mm256_castsi256_pd(_mm256_slli_epi64::<52>(e1)),
                )
            }
        }
    }
}
