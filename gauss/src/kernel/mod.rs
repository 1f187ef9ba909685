//! The n² kernel of second-moment matching, written for speed: `Q_ij = exp(α_i + γ_j + u_i·ξ_j)`,
//! `G_ij = W_ij Q_ij` with `W_ij = wa_i wb_j (− iK_ij)`, and the reductions of G every Jacobian
//! needs: row sums r = G1, column sums c = Gᵀ1, `G ν` and `Gᵀ ν` (n x D), and optionally
//! `Q wb`, `Qᵀ wa`.
//!
//! Inner loops run over j on contiguous columns in chunks of [`LANES`] with lane-wise
//! accumulators, so the compiler vectorises them (including the exponential); for a == b the
//! pair is symmetric and only j >= i is visited; with the `parallel` feature row blocks run on
//! rayon's threads, each block with its own accumulators, summed in block order.
//!
//! Its parts: `pass` (the fused pass over a row's tiles on x86-64) with `tile` (one chunk of
//! columns) and `lanes` (eight f64 lanes as AVX-512, AVX2 or plain arrays, and the CPU's
//! choice), `loops` (the same pass as separate simple loops, for wasm), [`exp`] (the exp every
//! version shares, bit for bit) and [`offload`] (the kernel run by the host for a plugin).

pub mod exp;
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
pub(crate) mod lanes;
pub(crate) mod loops;
pub mod offload;
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
pub(crate) mod pass;
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
pub(crate) mod tile;

// The fused pass on x86-64 (AVX-512, AVX2 or plain arrays, picked at run time); the separate
// loops elsewhere (the plugins' wasm SIMD) and with the `two-lanes` feature. All give the same
// bits.
#[cfg(any(not(target_arch = "x86_64"), feature = "two-lanes"))]
pub(crate) use crate::kernel::loops::block;
#[cfg(all(target_arch = "x86_64", not(feature = "two-lanes")))]
pub(crate) use crate::kernel::pass::block;
use nalgebra::{DMatrix, DVector};

/// [`exp::exp`] of every entry, in place (the same bits), with the widest vectors the CPU has.
pub fn exp_in_place(xs: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    crate::kernel::lanes::exp_slice(xs);
    #[cfg(not(target_arch = "x86_64"))]
    for x in xs.iter_mut() {
        *x = exp::exp(*x);
    }
}

/// Lanes of the chunked inner loop.
pub const LANES: usize = 8;
/// Columns per tile of a row (the working set of one tile fits in L1).
pub const TILE: usize = 256;

/// Inputs of one pair; matrices are n x D column-major.
#[derive(Clone, Copy)]
pub struct KernelInput<'a> {
    pub alpha: &'a [f64],
    pub gamma: &'a [f64],
    pub u: &'a DMatrix<f64>,
    pub xi: &'a DMatrix<f64>,
    pub nu: &'a DMatrix<f64>,
    pub wa: &'a [f64],
    pub wb: &'a [f64],
    /// (K + sn² I)⁻¹ for the model-variance term (a == b only).
    pub ik: Option<&'a DMatrix<f64>>,
    /// a == b: Q and W are symmetric.
    pub symmetric: bool,
    pub reductions: bool,
    pub qb: bool,
}

/// Reductions of G for one pair.
pub struct KernelOutput {
    pub sum: f64,
    pub r: DVector<f64>,
    pub cc: DVector<f64>,
    pub gnu: DMatrix<f64>,
    pub gtnu: DMatrix<f64>,
    pub qb: Option<(DVector<f64>, DVector<f64>)>,
    /// Σ_ij iK_ij Q_ij (0 without iK): the model-uncertainty part of the sum.
    pub ikq: f64,
}

/// What one row of a pair adds up: Σ_j G_ij, Σ_j Q_ij β_bj, Σ_j G_ij ν_jk (the first 16
/// dimensions; beyond, they go to the accumulators directly), the diagonal (G_ii, Q_ii) and
/// Σ_j iK_ij Q_ij with its diagonal term.
pub(crate) struct RowSums {
    pub(crate) sum: f64,
    pub(crate) qb: f64,
    pub(crate) gnu: [f64; 16],
    pub(crate) diag: (f64, f64),
    pub(crate) ikq: f64,
    pub(crate) diag_ikq: f64,
}

/// Accumulators of a block of rows.
pub(crate) struct Acc {
    pub(crate) r: Vec<f64>,
    pub(crate) cc: Vec<f64>,
    pub(crate) gnu: Vec<f64>,  // n x d column-major
    pub(crate) gtnu: Vec<f64>, // n x d column-major
    pub(crate) qb: Vec<f64>,
    pub(crate) qtb: Vec<f64>,
    pub(crate) ikq: f64,
}

impl Acc {
    /// Zeroed accumulators for rows of `inp`, only those its pass writes: the column sums
    /// (`cc`, `gtnu`, `qtb`) of a non-symmetric pair only (a symmetric pair adds its columns to
    /// the row sums), `G ν` with the reductions, `Q wb` with `qb`. The others stay empty and
    /// [`output`] gives zeros for them.
    pub(crate) fn new(inp: &KernelInput<'_>) -> Self {
        let n = inp.alpha.len();
        let d = inp.u.ncols();
        let cols = !inp.symmetric;
        let len = |used: bool, len: usize| if used { len } else { 0 };
        Acc {
            r: vec![0.0; n],
            cc: vec![0.0; len(cols && inp.reductions, n)],
            gnu: vec![0.0; len(inp.reductions, n * d)],
            gtnu: vec![0.0; len(cols && inp.reductions, n * d)],
            qb: vec![0.0; len(inp.qb, n)],
            qtb: vec![0.0; len(cols && inp.qb, n)],
            ikq: 0.0,
        }
    }
    /// A row's reductions are added to the accumulators; a symmetric pair's diagonal, counted
    /// as row and as column, is taken out of the row's share.
    pub(crate) fn finish_row(&mut self, inp: &KernelInput<'_>, i: usize, row: &RowSums) {
        let n = inp.alpha.len();
        let d = inp.u.ncols();
        self.r[i] += row.sum;
        self.ikq += if inp.symmetric {
            2.0 * row.ikq - row.diag_ikq
        } else {
            row.ikq
        };
        if inp.symmetric {
            self.r[i] -= row.diag.0;
        }
        if inp.reductions {
            for k in 0..d.min(16) {
                self.gnu[k * n + i] += row.gnu[k];
            }
            if inp.symmetric {
                for k in 0..d {
                    self.gnu[k * n + i] -= row.diag.0 * inp.nu[(i, k)];
                }
            }
        }
        if inp.qb {
            self.qb[i] += row.qb;
            if inp.symmetric {
                self.qb[i] -= row.diag.1 * inp.wa[i];
            }
        }
    }
    #[cfg(feature = "parallel")]
    fn add(&mut self, o: &Acc) {
        for (a, b) in [
            (&mut self.r, &o.r),
            (&mut self.cc, &o.cc),
            (&mut self.gnu, &o.gnu),
            (&mut self.gtnu, &o.gtnu),
            (&mut self.qb, &o.qb),
            (&mut self.qtb, &o.qtb),
        ] {
            for (x, y) in a.iter_mut().zip(b.iter()) {
                *x += y;
            }
        }
        self.ikq += o.ikq;
    }
}

/// Run the kernel of one pair.
pub fn pair_kernel(inp: &KernelInput<'_>) -> KernelOutput {
    pair_kernels(std::slice::from_ref(inp))
        .pop()
        .expect("one output per input")
}

/// Run the kernels of several pairs (the output pairs of one prediction step) in one parallel
/// region: one hand-off to the threads instead of one per pair. Each pair's output has the bits
/// [`pair_kernel`] gives it alone. An installed offload (`offload::set_offload`: a
/// plugin's host) is tried first.
pub fn pair_kernels(inps: &[KernelInput<'_>]) -> Vec<KernelOutput> {
    if let Some(out) = crate::kernel::offload::offload().and_then(|f| f(inps)) {
        return out;
    }
    #[cfg(feature = "parallel")]
    if crate::bits::portable::active() {
        crate::kernel::offload::pair_kernels_serial(inps)
    } else {
        inps.iter()
            .zip(run_blocks(inps))
            .map(|(inp, acc)| output(inp, acc))
            .collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        crate::kernel::offload::pair_kernels_serial(inps)
    }
}

pub(crate) fn output(inp: &KernelInput<'_>, acc: Acc) -> KernelOutput {
    let n = inp.alpha.len();
    let d = inp.u.ncols();
    let acc_ikq = acc.ikq;
    let r = DVector::from_vec(acc.r);
    let sum = r.sum();
    // Accumulators the pass did not use are empty (`Acc::new`): their sums are zero.
    let or_zeros = |v: Vec<f64>, len: usize| if v.is_empty() { vec![0.0; len] } else { v };
    let gnu = DMatrix::from_vec(n, d, or_zeros(acc.gnu, n * d));
    let (cc, gtnu) = if inp.symmetric {
        (r.clone(), gnu.clone())
    } else {
        (
            DVector::from_vec(or_zeros(acc.cc, n)),
            DMatrix::from_vec(n, d, or_zeros(acc.gtnu, n * d)),
        )
    };
    let qb = inp.qb.then(|| {
        let qb = DVector::from_vec(acc.qb);
        let qtb = if inp.symmetric {
            qb.clone()
        } else {
            DVector::from_vec(acc.qtb)
        };
        (qb, qtb)
    });
    KernelOutput {
        sum,
        r,
        cc,
        gnu,
        gtnu,
        qb,
        ikq: acc_ikq,
    }
}

/// Blocks of rows of one pair with about equal work (a symmetric pair visits n − i entries in
/// row i): a fixed number of blocks, whatever the number of threads, so that sums are formed
/// in the same order on every machine; one block below 128 rows.
#[cfg(feature = "parallel")]
fn row_blocks(inp: &KernelInput<'_>) -> Vec<std::ops::Range<usize>> {
    let n = inp.alpha.len();
    if n < 128 {
        return vec![0..n];
    }
    let parts = 8;
    let mut bounds = vec![0usize];
    let total: f64 = if inp.symmetric {
        (n * (n + 1) / 2) as f64
    } else {
        (n * n) as f64
    };
    let mut done = 0.0;
    for i in 0..n {
        done += if inp.symmetric {
            (n - i) as f64
        } else {
            n as f64
        };
        if done >= total * bounds.len() as f64 / parts as f64 && bounds.len() < parts {
            bounds.push(i + 1);
        }
    }
    if bounds.last() != Some(&n) {
        bounds.push(n);
    }
    bounds.windows(2).map(|w| w[0]..w[1]).collect()
}

/// Below this many n² entries (summed over the pairs) the blocks run on the calling thread.
/// Where they run does not change a bit. 60 000 puts FITC's 200 inducing points (120 000) and
/// full GPs from n = 142 on both threads: since a block's accumulators hold only what it
/// writes, that pays where 150 000 did not (the kernel bench at n = 160 and 200; the history in
/// docs/benchmarks-history.md).
#[cfg(feature = "parallel")]
const PARALLEL_ENTRIES: usize = 60_000;

#[cfg(feature = "parallel")]
fn run_blocks(inps: &[KernelInput<'_>]) -> Vec<Acc> {
    use rayon::prelude::*;
    let jobs: Vec<(usize, std::ops::Range<usize>)> = inps
        .iter()
        .enumerate()
        .flat_map(|(p, inp)| row_blocks(inp).into_iter().map(move |r| (p, r)))
        .collect();
    // One accumulator per block, summed per pair in block order: the result does not depend
    // on how the blocks were scheduled, or whether they ran on the threads at all (runs are
    // reproducible bit for bit). Little work runs here: a hand-off costs more than it saves.
    let run = |(p, r): (usize, std::ops::Range<usize>)| {
        let inp = &inps[p];
        let mut acc = Acc::new(inp);
        block(inp, r, &mut acc);
        (p, acc)
    };
    let entries: usize = inps.iter().map(|i| i.alpha.len().pow(2)).sum();
    let parts: Vec<(usize, Acc)> = if entries < PARALLEL_ENTRIES {
        jobs.into_iter().map(run).collect()
    } else {
        jobs.into_par_iter().map(run).collect()
    };
    let mut totals: Vec<Option<Acc>> = inps.iter().map(|_| None).collect();
    for (p, acc) in parts {
        match &mut totals[p] {
            Some(t) => t.add(&acc),
            slot => *slot = Some(acc),
        }
    }
    totals
        .into_iter()
        .zip(inps)
        .map(|(t, inp)| t.unwrap_or_else(|| Acc::new(inp)))
        .collect()
}
