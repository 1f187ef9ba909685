//! The n² kernel of second-moment matching, written for speed: `Q_ij = exp(α_i + γ_j + u_i·ξ_j)`,
//! `G_ij = W_ij Q_ij` with `W_ij = wa_i wb_j (− iK_ij)`, and the reductions of G every Jacobian
//! needs: row sums r = G1, column sums c = Gᵀ1, `G ν` and `Gᵀ ν` (n x D), and optionally
//! `Q wb`, `Qᵀ wa`.
//!
//! Inner loops run over j on contiguous columns in chunks of [`LANES`] with lane-wise
//! accumulators, so the compiler vectorises them (including the exponential); for a == b the
//! pair is symmetric and only j >= i is visited; with the `parallel` feature row blocks run on
//! rayon's threads with per-thread column accumulators.

use crate::fastexp;
use nalgebra::{DMatrix, DVector};

/// Lanes of the chunked inner loop.
pub const LANES: usize = 8;
/// Columns per tile of a row (the working set of one tile fits in L1).
pub const TILE: usize = 256;

/// Inputs of one pair; matrices are n x D column-major.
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

/// Accumulators of a block of rows.
struct Acc {
    r: Vec<f64>,
    cc: Vec<f64>,
    gnu: Vec<f64>,  // n x d column-major
    gtnu: Vec<f64>, // n x d column-major
    qb: Vec<f64>,
    qtb: Vec<f64>,
    ikq: f64,
}

impl Acc {
    fn new(n: usize, d: usize) -> Self {
        Acc {
            r: vec![0.0; n],
            cc: vec![0.0; n],
            gnu: vec![0.0; n * d],
            gtnu: vec![0.0; n * d],
            qb: vec![0.0; n],
            qtb: vec![0.0; n],
            ikq: 0.0,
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

#[inline(always)]
fn sum(x: &[f64]) -> f64 {
    let mut acc = [0.0f64; LANES];
    let chunks = x.chunks_exact(LANES);
    let rest = chunks.remainder();
    for c in chunks {
        for l in 0..LANES {
            acc[l] += c[l];
        }
    }
    acc.iter().sum::<f64>() + rest.iter().sum::<f64>()
}

#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; LANES];
    let (ca, cb) = (a.chunks_exact(LANES), b.chunks_exact(LANES));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..LANES {
            acc[l] += x[l] * y[l];
        }
    }
    acc.iter().sum::<f64>() + ra.iter().zip(rb).map(|(x, y)| x * y).sum::<f64>()
}

/// y += a x
#[inline(always)]
fn axpy(y: &mut [f64], a: f64, x: &[f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// Rows `rows` of the pair into `acc`: per row, the exponents of the visited columns are built
/// in a buffer, exponentiated, weighted, and reduced, each step a simple loop over contiguous
/// data. Compiled for AVX-512, AVX2+FMA and the baseline, the best picked at run time.
#[multiversion::multiversion(targets("x86_64+avx512f+avx512dq+avx2+fma", "x86_64+avx2+fma"))]
fn block(inp: &KernelInput<'_>, rows: std::ops::Range<usize>, acc: &mut Acc) {
    let n = inp.alpha.len();
    let d = inp.u.ncols();
    let xi: Vec<&[f64]> = (0..d)
        .map(|k| &inp.xi.as_slice()[k * n..(k + 1) * n])
        .collect();
    let nu: Vec<&[f64]> = (0..d)
        .map(|k| &inp.nu.as_slice()[k * n..(k + 1) * n])
        .collect();
    let mut qbuf = [0.0f64; TILE];
    let mut gbuf = [0.0f64; TILE];
    for i in rows {
        // A symmetric pair visits j >= i; the diagonal then reaches the row and the column
        // accumulators alike and is taken out of one of them below.
        let s0 = if inp.symmetric { i } else { 0 };
        let ai = inp.alpha[i];
        let wai = inp.wa[i];
        let mut row_sum = 0.0;
        let mut row_qb = 0.0;
        let mut row_gnu = [0.0f64; 16];
        let mut diag = (0.0, 0.0);
        let mut row_ikq = 0.0;
        let mut diag_ikq = 0.0;
        // Columns in tiles that stay in L1 while the loops below pass over them.
        let mut t0 = s0;
        while t0 < n {
            let t1 = (t0 + TILE).min(n);
            let m = t1 - t0;
            let q = &mut qbuf[..m];
            let g = &mut gbuf[..m];
            for (qj, gj) in q.iter_mut().zip(&inp.gamma[t0..t1]) {
                *qj = ai + gj;
            }
            for k in 0..d {
                axpy(q, inp.u[(i, k)], &xi[k][t0..t1]);
            }
            for qj in q.iter_mut() {
                *qj = fastexp::exp(*qj);
            }
            match inp.ik {
                Some(mat) => {
                    let c = &mat.as_slice()[i * n + t0..i * n + t1];
                    row_ikq += dot(c, q);
                    if t0 == i && inp.symmetric {
                        diag_ikq = c[0] * q[0];
                    }
                    for ((gj, qj), (wj, cj)) in
                        g.iter_mut().zip(q.iter()).zip(inp.wb[t0..t1].iter().zip(c))
                    {
                        *gj = (wai * wj - cj) * qj;
                    }
                }
                None => {
                    for ((gj, qj), wj) in g.iter_mut().zip(q.iter()).zip(&inp.wb[t0..t1]) {
                        *gj = wai * wj * qj;
                    }
                }
            }
            let (q, g) = (&*q, &*g);
            if t0 == i && inp.symmetric {
                diag = (g[0], q[0]);
            }
            row_sum += sum(g);
            if inp.symmetric {
                for (a, gj) in acc.r[t0..t1].iter_mut().zip(g) {
                    *a += gj;
                }
            } else if inp.reductions {
                for (a, gj) in acc.cc[t0..t1].iter_mut().zip(g) {
                    *a += gj;
                }
            }
            if inp.reductions {
                for k in 0..d {
                    let nik = inp.nu[(i, k)];
                    let gn = dot(g, &nu[k][t0..t1]);
                    if k < 16 {
                        row_gnu[k] += gn;
                    } else {
                        acc.gnu[k * n + i] += gn;
                    }
                    if inp.symmetric {
                        axpy(&mut acc.gnu[k * n + t0..k * n + t1], nik, g);
                    } else {
                        axpy(&mut acc.gtnu[k * n + t0..k * n + t1], nik, g);
                    }
                }
            }
            if inp.qb {
                row_qb += dot(q, &inp.wb[t0..t1]);
                if inp.symmetric {
                    axpy(&mut acc.qb[t0..t1], wai, q);
                } else {
                    axpy(&mut acc.qtb[t0..t1], wai, q);
                }
            }
            t0 = t1;
        }
        acc.r[i] += row_sum;
        acc.ikq += if inp.symmetric {
            2.0 * row_ikq - diag_ikq
        } else {
            row_ikq
        };
        if inp.symmetric {
            acc.r[i] -= diag.0; // the diagonal was counted as row and as column
        }
        if inp.reductions {
            for k in 0..d.min(16) {
                acc.gnu[k * n + i] += row_gnu[k];
            }
            if inp.symmetric {
                for k in 0..d {
                    acc.gnu[k * n + i] -= diag.0 * inp.nu[(i, k)];
                }
            }
        }
        if inp.qb {
            acc.qb[i] += row_qb;
            if inp.symmetric {
                acc.qb[i] -= diag.1 * wai;
            }
        }
    }
}

/// Run the kernel of one pair.
pub fn pair_kernel(inp: &KernelInput<'_>) -> KernelOutput {
    let n = inp.alpha.len();
    let d = inp.u.ncols();
    let acc = run_blocks(inp, n, d);
    let acc_ikq = acc.ikq;
    let r = DVector::from_vec(acc.r);
    let sum = r.sum();
    let gnu = DMatrix::from_vec(n, d, acc.gnu);
    let (cc, gtnu) = if inp.symmetric {
        (r.clone(), gnu.clone())
    } else {
        (DVector::from_vec(acc.cc), DMatrix::from_vec(n, d, acc.gtnu))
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

#[cfg(feature = "parallel")]
fn run_blocks(inp: &KernelInput<'_>, n: usize, d: usize) -> Acc {
    use rayon::prelude::*;
    if n < 128 {
        let mut acc = Acc::new(n, d);
        block(inp, 0..n, &mut acc);
        return acc;
    }
    // Blocks of rows with about equal work (a symmetric pair visits n − i entries in row i).
    // A fixed number of blocks, whatever the number of threads, so that sums are formed in
    // the same order on every machine.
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
    if *bounds.last().unwrap() != n {
        bounds.push(n);
    }
    let ranges: Vec<std::ops::Range<usize>> = bounds.windows(2).map(|w| w[0]..w[1]).collect();
    // One accumulator per block, summed in block order: the result does not depend on how
    // the blocks were scheduled (runs are reproducible bit for bit).
    let parts: Vec<Acc> = ranges
        .into_par_iter()
        .map(|r| {
            let mut acc = Acc::new(n, d);
            block(inp, r, &mut acc);
            acc
        })
        .collect();
    let mut it = parts.into_iter();
    let mut total = it.next().expect("at least one block");
    for p in it {
        total.add(&p);
    }
    total
}

#[cfg(not(feature = "parallel"))]
fn run_blocks(inp: &KernelInput<'_>, n: usize, d: usize) -> Acc {
    let mut acc = Acc::new(n, d);
    block(inp, 0..n, &mut acc);
    acc
}
