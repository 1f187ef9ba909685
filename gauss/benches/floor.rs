//! The n² kernel next to this machine's floating-point floor: a bench binary that prints figures.
//!
//! 1. The floor, measured: the vector units' peak without FMA, from twelve independent chains of
//!    `mul` and `add` (half each, as the kernel's mix is), with the widest vectors the CPU has
//!    (AVX-512 or AVX2), on one thread and on every core at once (the best of 15 short rounds;
//!    on a VM whose vCPUs share a physical core the second thread adds less than the first).
//! 2. The kernel's rate on one prediction step of the study's dynamics GP (the inputs of the
//!    `kernel` bench, D = 3, all reductions): best of [`REPS`] on one thread
//!    (`pair_kernels_serial`) and through `pair_kernels` (rayon's threads with `--features
//!    parallel`), in entries per second and in GFLOP/s at [`FLOPS_PER_ENTRY`], as a share of
//!    the peak.
//!
//! `cargo bench -p pilco-gauss --features parallel --bench floor`

mod common;

use common::step;
use pilco_gauss::kernel::offload::pair_kernels_serial;
use pilco_gauss::kernel::{KernelInput, pair_kernels};
use std::hint::black_box;
use std::time::Instant;

/// Floating-point operations per visited entry at D = 3 with the model-variance term iK and
/// all reductions, counted from `kernel/tile.rs` and `kernel/lanes.rs` (every lane-wise `add`, `sub`,
/// `mul`, `min`, `max`; the exp's integer steps and the table lookup not counted):
/// the exponent 1 + 2D = 7; the exp 25 (clamp 2, reduction 7, the degree-7 polynomial by
/// Estrin 14, scaling 2); W and G, iK∘Q 4; the row or column sum of G 1; `G ν` and `Gᵀ ν`
/// 3D = 9; the lane accumulators 2 + D = 5. Of the 51, 24 are multiplications.
const FLOPS_PER_ENTRY: f64 = 51.0;

/// Timed repetitions of the kernel (the best is reported).
const REPS: usize = 30;

/// A line on stdout; a closed pipe (`| head`) ends the bench quietly instead of panicking.
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write;
        if writeln!(std::io::stdout(), $($t)*).is_err() {
            std::process::exit(0);
        }
    }};
}

fn main() {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let Some((width, one)) = peak(1) else {
        say!("floor: the peak is measured on x86-64 with AVX2 only");
        return;
    };
    let all = peak(cores).map_or(one, |p| p.1);
    say!(
        "peak without FMA ({width}, mul and add chains): {one:.1} GFLOP/s on one core, {all:.1} on {cores}"
    );
    for n in [200usize, 640] {
        let pairs = step(n, 5);
        let inputs: Vec<KernelInput<'_>> = pairs.iter().map(|p| p.input()).collect();
        let entries: u64 = pairs.iter().map(|p| p.entries()).sum();
        for (name, run, peak) in [
            (
                "one thread",
                pair_kernels_serial as fn(&[KernelInput<'_>]) -> _,
                one,
            ),
            ("pair_kernels", pair_kernels, all),
        ] {
            let best = (0..REPS)
                .map(|_| {
                    let t = Instant::now();
                    black_box(run(black_box(&inputs)));
                    t.elapsed().as_secs_f64()
                })
                .fold(f64::INFINITY, f64::min);
            let rate = entries as f64 / best;
            let gflops = rate * FLOPS_PER_ENTRY / 1e9;
            say!(
                "kernel n = {n} ({name}): {:.1} µs per step, {:.0} M entries/s, {gflops:.1} GFLOP/s = {:.0} % of the peak; at the peak {:.1} µs",
                best * 1e6,
                rate / 1e6,
                100.0 * gflops / peak,
                entries as f64 * FLOPS_PER_ENTRY / (peak * 1e9) * 1e6,
            );
        }
    }
}

/// The vector width's name and the peak GFLOP/s summed over `threads` threads running at once.
fn peak(threads: usize) -> Option<(&'static str, f64)> {
    #[cfg(target_arch = "x86_64")]
    {
        let (width, f): (&str, fn(u64) -> f64) = if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F.
            ("AVX-512", |n| unsafe { x86::chains_avx512(n) })
        } else if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2.
            ("AVX2", |n| unsafe { x86::chains_avx2(n) })
        } else {
            return None;
        };
        // Short rounds, the best of many: on a shared VM a round can lose its core for a while.
        let iters = 10_000_000u64;
        let best = (0..15)
            .map(|_| {
                let t = Instant::now();
                let flops: f64 = std::thread::scope(|s| {
                    let hs: Vec<_> = (0..threads).map(|_| s.spawn(move || f(iters))).collect();
                    hs.into_iter().map(|h| h.join().expect("peak thread")).sum()
                });
                flops / t.elapsed().as_secs_f64() / 1e9
            })
            .fold(0.0, f64::max);
        Some((width, best))
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = threads;
        None
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    /// n rounds of 6 independent `mul` and 6 independent `add` chains of four lanes (fourteen
    /// of the sixteen ymm registers, so no chain passes through memory); the flops done.
    #[target_feature(enable = "avx2")]
    pub(super) fn chains_avx2(n: u64) -> f64 {
        let (m, c) = (_mm256_set1_pd(0.999_999_9), _mm256_set1_pd(1e-9));
        let mut x = [_mm256_set1_pd(1.0); 6];
        let mut y = [_mm256_set1_pd(2.0); 6];
        for _ in 0..n {
            for k in 0..6 {
                x[k] = _mm256_mul_pd(x[k], m);
                y[k] = _mm256_add_pd(y[k], c);
            }
        }
        let mut s = [0.0; 4];
        let mut t = _mm256_setzero_pd();
        for k in 0..6 {
            t = _mm256_add_pd(t, _mm256_add_pd(x[k], y[k]));
        }
        // SAFETY: s has four lanes.
        unsafe { _mm256_storeu_pd(s.as_mut_ptr(), t) };
        std::hint::black_box(s);
        (n * 12 * 4) as f64
    }

    /// As [`chains_avx2`] with 12 + 12 chains of eight lanes in 26 of the 32 zmm registers.
    #[target_feature(enable = "avx512f")]
    pub(super) fn chains_avx512(n: u64) -> f64 {
        let (m, c) = (_mm512_set1_pd(0.999_999_9), _mm512_set1_pd(1e-9));
        let mut x = [_mm512_set1_pd(1.0); 12];
        let mut y = [_mm512_set1_pd(2.0); 12];
        for _ in 0..n {
            for k in 0..12 {
                x[k] = _mm512_mul_pd(x[k], m);
                y[k] = _mm512_add_pd(y[k], c);
            }
        }
        let mut t = _mm512_setzero_pd();
        for k in 0..12 {
            t = _mm512_add_pd(t, _mm512_add_pd(x[k], y[k]));
        }
        std::hint::black_box(_mm512_reduce_add_pd(t));
        (n * 24 * 8) as f64
    }
}
