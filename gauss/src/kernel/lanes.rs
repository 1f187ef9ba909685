//! Eight f64 lanes as one value, for the fused n² kernel ([`crate::kernel::pass`]): one trait,
//! [`Lanes`], implemented with AVX-512 (one zmm register), AVX2 (two ymm registers) and plain
//! arrays. Every operation is lane-wise and IEEE-exact (no FMA, no
//! reassociation), so they all give the same bits as each other and as the scalar code.
//!
//! Safety: the AVX-512 and AVX2 types are only created inside functions compiled with those
//! target features, which [`crate::kernel::pass::block`] calls after detecting the features.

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
    /// [`crate::kernel::exp::scale_of_rounded`] per lane: 2^k · 2^(j/16) from the rounding trick
    /// of [`crate::kernel::exp::exp`] (an exact table lookup and integer additions).
    fn scale_of_rounded(self) -> Self;

    /// [`crate::kernel::exp::exp`] per lane, the same operations in the same order.
    #[inline(always)]
    fn exp(self) -> Self {
        use crate::kernel::exp::{INV_STEP, ROUND, STEP_HI, STEP_LO, TAYLOR as C};
        let s = Self::splat;
        let x = self.clamp(-708.0, 709.0);
        let t = x.mul(s(INV_STEP)).add(s(ROUND));
        let n = t.sub(s(ROUND));
        let r = x.sub(n.mul(s(STEP_HI))).sub(n.mul(s(STEP_LO)));
        let r2 = r.mul(r);
        let r4 = r2.mul(r2);
        // A nested fn, not a closure: a closure is compiled without the caller's target
        // features and does not inline its intrinsics (the AVX2 pass ran 6x slower so).
        #[inline(always)]
        fn lin<L: Lanes>(a: usize, r: L) -> L {
            L::splat(C[a]).add(L::splat(C[a + 1]).mul(r))
        }
        let q = r
            .add(r2.mul(lin(2, r)))
            .add(r4.mul(lin(4, r).add(r2.mul(lin(6, r)))));
        s(1.0).add(q).mul(t.scale_of_rounded())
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
    fn scale_of_rounded(self) -> Self {
        Two(self.0.scale_of_rounded(), self.1.scale_of_rounded())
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
    fn scale_of_rounded(self) -> Self {
        Plain(self.0.map(crate::kernel::exp::scale_of_rounded))
    }
}

/// The widest version this CPU runs, or a narrower one named by the environment variable
/// `PILCO_LANES` (`avx2` or `plain`; for measuring what a CPU without AVX-512 gets). Every
/// version gives the same bits.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(crate) enum Version {
    Avx512,
    Avx2,
    Plain,
}

pub(crate) fn version() -> Version {
    static CHOSEN: std::sync::OnceLock<Version> = std::sync::OnceLock::new();
    *CHOSEN.get_or_init(|| {
        let widest = if std::is_x86_feature_detected!("avx512f") {
            Version::Avx512
        } else if std::is_x86_feature_detected!("avx2") {
            Version::Avx2
        } else {
            Version::Plain
        };
        match std::env::var("PILCO_LANES").as_deref() {
            Ok("avx2") if widest != Version::Plain => Version::Avx2,
            Ok("plain") => Version::Plain,
            _ => widest,
        }
    })
}

/// [`crate::kernel::exp::exp`] of every entry of xs, in place, W lanes at a time with the widest
/// version the CPU has ([`version`]): the scalar function's bits.
pub(crate) fn exp_slice(xs: &mut [f64]) {
    match version() {
        // SAFETY: the CPU has AVX-512F.
        Version::Avx512 => unsafe { exp_slice_avx512(xs) },
        // SAFETY: the CPU has AVX2.
        Version::Avx2 => unsafe { exp_slice_avx2(xs) },
        Version::Plain => xs.iter_mut().for_each(|x| *x = crate::kernel::exp::exp(*x)),
    }
}

#[inline(always)]
fn exp_slice_of<V: Lanes>(xs: &mut [f64]) {
    let mut chunks = xs.chunks_exact_mut(V::W);
    for c in &mut chunks {
        V::load(c).exp().store(c);
    }
    let rest = chunks.into_remainder();
    if !rest.is_empty() {
        let len = rest.len();
        V::load_part(rest, len).exp().store_part(rest, len);
    }
}

#[target_feature(enable = "avx512f")]
fn exp_slice_avx512(xs: &mut [f64]) {
    exp_slice_of::<Two<Avx512>>(xs)
}

#[target_feature(enable = "avx2")]
fn exp_slice_avx2(xs: &mut [f64]) {
    exp_slice_of::<Avx2>(xs)
}

pub(crate) use x86::{Avx2, Avx512};

mod x86 {
    use super::Lanes;
    use crate::kernel::exp::{MANTISSA, ROUND_BIAS};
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
        fn scale_of_rounded(self) -> Self {
            unsafe {
                // b = n + 1023·16; the permutation reads the table entry from b's low 4 bits
                // (bit 3 picks the second half).
                let b =
                    _mm512_sub_epi64(_mm512_castpd_si512(self.0), _mm512_set1_epi64(ROUND_BIAS));
                let lo = _mm512_loadu_epi64(MANTISSA.as_ptr() as *const i64);
                let hi = _mm512_loadu_epi64(MANTISSA[8..].as_ptr() as *const i64);
                let m = _mm512_permutex2var_epi64(lo, b, hi);
                let e = _mm512_slli_epi64::<52>(_mm512_srli_epi64::<4>(b));
                Avx512(_mm512_castsi512_pd(_mm512_add_epi64(m, e)))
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
        fn scale_of_rounded(self) -> Self {
            unsafe {
                let (rb, low) = (_mm256_set1_epi64x(ROUND_BIAS), _mm256_set1_epi64x(15));
                let table = MANTISSA.as_ptr() as *const i64;
                // Written out, not as a closure (which would lack the avx2 feature).
                let b0 = _mm256_sub_epi64(_mm256_castpd_si256(self.0), rb);
                let b1 = _mm256_sub_epi64(_mm256_castpd_si256(self.1), rb);
                let m0 = _mm256_i64gather_epi64::<8>(table, _mm256_and_si256(b0, low));
                let m1 = _mm256_i64gather_epi64::<8>(table, _mm256_and_si256(b1, low));
                let e0 = _mm256_slli_epi64::<52>(_mm256_srli_epi64::<4>(b0));
                let e1 = _mm256_slli_epi64::<52>(_mm256_srli_epi64::<4>(b1));
                Avx2(
                    _mm256_castsi256_pd(_mm256_add_epi64(m0, e0)),
                    _mm256_castsi256_pd(_mm256_add_epi64(m1, e1)),
                )
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Arguments across the whole range, the clamp's edges and beyond, and NaN.
    fn arguments() -> Vec<f64> {
        let mut xs = vec![
            0.0,
            -0.0,
            -708.0,
            709.0,
            -1000.0,
            1000.0,
            f64::NAN,
            1e-300,
            -1e-300,
        ];
        let mut x = -710.0;
        while x < 710.0 {
            xs.push(x);
            x += 0.013_7;
        }
        // Points around the table's steps k·ln2/16, where the rounding picks the entry.
        for k in -200..200 {
            let c = k as f64 * std::f64::consts::LN_2 / 16.0;
            xs.extend([c, c.next_up(), c.next_down(), c + 0.021_6, c - 0.021_6]);
        }
        while xs.len() % 16 != 0 {
            xs.push(0.5);
        }
        xs
    }

    fn each<V: Lanes>(xs: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; xs.len()];
        for (x, o) in xs.chunks(V::W).zip(out.chunks_mut(V::W)) {
            V::load(x).exp().store(o);
        }
        out
    }

    #[target_feature(enable = "avx512f")]
    fn each_avx512(xs: &[f64]) -> Vec<f64> {
        each::<Two<Avx512>>(xs)
    }

    #[target_feature(enable = "avx2")]
    fn each_avx2(xs: &[f64]) -> Vec<f64> {
        each::<Two<Avx2>>(xs)
    }

    /// Every version of the vector exp gives the scalar exp's bits, edges and NaN included.
    #[test]
    fn every_version_of_exp_has_the_scalar_bits() {
        let xs = arguments();
        let scalar: Vec<u64> = xs
            .iter()
            .map(|x| crate::kernel::exp::exp(*x).to_bits())
            .collect();
        let bits = |v: Vec<f64>| v.into_iter().map(f64::to_bits).collect::<Vec<u64>>();
        let nan = |b: &u64| f64::from_bits(*b).is_nan();
        let same = |name: &str, v: Vec<u64>| {
            for (i, (a, b)) in scalar.iter().zip(&v).enumerate() {
                assert!(
                    a == b || (nan(a) && nan(b)),
                    "{name} at x = {}: {a:x} vs {b:x}",
                    xs[i]
                );
            }
        };
        same("plain", bits(each::<Plain>(&xs)));
        same("two plain", bits(each::<Two<Plain>>(&xs)));
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F.
            same("avx512", bits(unsafe { each_avx512(&xs) }));
        }
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2.
            same("avx2", bits(unsafe { each_avx2(&xs) }));
        }
        // The slice version, with every length of remainder (`same` compares the first len).
        for len in [0, 1, 7, 8, 9, 15, 16, 17, 31, xs.len() - 1] {
            let mut v = xs[..len].to_vec();
            exp_slice(&mut v);
            same(&format!("slice of {len}"), bits(v));
        }
    }
}
