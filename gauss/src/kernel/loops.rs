//! The n² kernel's pass as separate simple loops over a row's tile (exponents, exp, weights,
//! each reduction), for targets with 16 vector registers of two lanes (wasm SIMD): there the
//! fused pass of [`crate::kernel::pass`] spills its 8-lane accumulators and is slower (measured
//! in docs/benchmarks-history.md, issue 13). Both form
//! the same sums in the same order (the same bits; tested on x86 against the fused pass).

use crate::kernel::exp;
use crate::kernel::{Acc, KernelInput, LANES, RowSums, TILE};
use crate::layout::column;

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
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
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

// The element-wise loops run in chunks of LANES: one iteration then covers four wasm SIMD
// registers rather than one (a two-lane iteration was mostly the loop's own instructions and
// the sandbox's interrupt check at its back edge). Element-wise: the same bits as plain loops.

/// `f(y_j)` for every j.
#[inline(always)]
fn each(y: &mut [f64], f: impl Fn(&mut f64)) {
    let (yc, yr) = y.as_chunks_mut::<LANES>();
    for yy in yc {
        for yl in yy.iter_mut() {
            f(yl);
        }
    }
    yr.iter_mut().for_each(f);
}

/// `f(y_j, x_j)` for every j < y.len() (x at least as long).
#[inline(always)]
fn each2(y: &mut [f64], x: &[f64], f: impl Fn(&mut f64, f64)) {
    let x = &x[..y.len()];
    let ((yc, yr), (xc, xr)) = (y.as_chunks_mut::<LANES>(), x.as_chunks::<LANES>());
    for (yy, xx) in yc.iter_mut().zip(xc) {
        for l in 0..LANES {
            f(&mut yy[l], xx[l]);
        }
    }
    for (yl, xl) in yr.iter_mut().zip(xr) {
        f(yl, *xl);
    }
}

/// `f(y_j, a_j, b_j, c_j)` for every j < y.len() (a, b, c at least as long).
#[inline(always)]
fn each4(y: &mut [f64], a: &[f64], b: &[f64], c: &[f64], f: impl Fn(&mut f64, f64, f64, f64)) {
    let n = y.len();
    let (a, b, c) = (&a[..n], &b[..n], &c[..n]);
    let (yc, yr) = y.as_chunks_mut::<LANES>();
    let ((ac, ar), (bc, br), (cc, cr)) = (
        a.as_chunks::<LANES>(),
        b.as_chunks::<LANES>(),
        c.as_chunks::<LANES>(),
    );
    for (((yy, aa), bb), cl) in yc.iter_mut().zip(ac).zip(bc).zip(cc) {
        for l in 0..LANES {
            f(&mut yy[l], aa[l], bb[l], cl[l]);
        }
    }
    for (j, yl) in yr.iter_mut().enumerate() {
        f(yl, ar[j], br[j], cr[j]);
    }
}

/// y += a x
#[inline(always)]
pub(crate) fn axpy(y: &mut [f64], a: f64, x: &[f64]) {
    each2(y, x, |yi, xi| *yi += a * xi);
}

/// Rows `rows` of the pair into `acc`: per row, the exponents of the visited columns are built
/// in a buffer, exponentiated, weighted, and reduced, each step a simple loop over contiguous
/// data that the compiler vectorises.
#[cfg_attr(
    all(target_arch = "x86_64", not(feature = "two-lanes")),
    allow(dead_code)
)]
pub(crate) fn block(inp: &KernelInput<'_>, rows: std::ops::Range<usize>, acc: &mut Acc) {
    let n = inp.alpha.len();
    let d = inp.u.ncols();
    let xi: Vec<&[f64]> = (0..d).map(|k| column(inp.xi, k)).collect();
    let nu: Vec<&[f64]> = (0..d).map(|k| column(inp.nu, k)).collect();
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
            each2(q, &inp.gamma[t0..t1], |qj, gj| *qj = ai + gj);
            for k in 0..d {
                axpy(q, inp.u[(i, k)], &xi[k][t0..t1]);
            }
            each(q, |qj| *qj = exp::exp(*qj));
            match inp.ik {
                Some(mat) => {
                    let c = &mat.as_slice()[i * n + t0..i * n + t1];
                    row_ikq += dot(c, q);
                    if t0 == i && inp.symmetric {
                        diag_ikq = c[0] * q[0];
                    }
                    each4(g, q, &inp.wb[t0..t1], c, |gj, qj, wj, cj| {
                        *gj = (wai * wj - cj) * qj
                    });
                }
                None => {
                    each4(g, q, &inp.wb[t0..t1], q, |gj, qj, wj, _| {
                        *gj = wai * wj * qj
                    });
                }
            }
            let (q, g) = (&*q, &*g);
            if t0 == i && inp.symmetric {
                diag = (g[0], q[0]);
            }
            row_sum += sum(g);
            if inp.symmetric {
                each2(&mut acc.r[t0..t1], g, |a, gj| *a += gj);
            } else if inp.reductions {
                each2(&mut acc.cc[t0..t1], g, |a, gj| *a += gj);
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
        acc.finish_row(
            inp,
            i,
            &RowSums {
                sum: row_sum,
                qb: row_qb,
                gnu: row_gnu,
                diag,
                ikq: row_ikq,
                diag_ikq,
            },
        );
    }
}
