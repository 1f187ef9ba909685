//! The pass over the rows of one pair of the n² kernel ([`crate::kernel`]): per chunk of
//! [`LANES`] columns the exponent `α_i + γ_j + u_i·ξ_j`, its exp, the weights and every reduction
//! at once, so each exp is computed once and used for the value and all its derivatives while
//! the chunk is in registers. Lane-wise accumulators are summed per tile of [`TILE`] columns, in
//! the order the kernel has always used, so the fused pass gives the same bits as separate
//! passes would.
//!
//! The pass is instantiated for the input dimension D = 0..8, so the per-row accumulators of
//! `G ν` stay in registers; dimensions beyond 8 are reduced in a second pass over the tile's
//! stored G.

use crate::kernel::lanes::{Avx2, Avx512, Lanes, Plain, Two, Version, version};
use crate::kernel::loops::{axpy, dot};
use crate::kernel::tile::{Sums, Tile, TileParts, flags, lanes};
use crate::kernel::{Acc, KernelInput, LANES, RowSums, TILE};
use crate::layout::column as col;

type Rows = std::ops::Range<usize>;

/// The pass for the input dimension d: D = d fused for d <= 8, D = 8 beyond; for the terms F
/// ([`flags`]).
macro_rules! by_dim {
    ($f:ident, $d:expr, $F:expr) => {
        match $d {
            0 => $f::<0, { $F }>,
            1 => $f::<1, { $F }>,
            2 => $f::<2, { $F }>,
            3 => $f::<3, { $F }>,
            4 => $f::<4, { $F }>,
            5 => $f::<5, { $F }>,
            6 => $f::<6, { $F }>,
            7 => $f::<7, { $F }>,
            _ => $f::<8, { $F }>,
        }
    };
}

/// The pass for the input dimension d and the input's terms f: instantiated for the
/// combinations the Jacobians need (the dynamics GP's pairs with and without iK, the policy's
/// with Q β), read at run time ([`flags::DYN`]) for the others.
macro_rules! by_terms {
    ($f:ident, $d:expr, $terms:expr) => {
        match $terms {
            JAC_IK => by_dim!($f, $d, JAC_IK),
            JAC => by_dim!($f, $d, JAC),
            JAC_QB => by_dim!($f, $d, JAC_QB),
            _ => by_dim!($f, $d, flags::DYN),
        }
    };
}

const JAC_IK: u8 = flags::IK | flags::RC | flags::RED;
const JAC: u8 = flags::RC | flags::RED;
const JAC_QB: u8 = flags::RC | flags::RED | flags::QB;

/// The terms ([`flags`]) the pass of `inp` forms.
fn terms(inp: &KernelInput<'_>) -> u8 {
    flags::of(
        inp.ik.is_some(),
        inp.symmetric || inp.reductions,
        inp.reductions,
        inp.qb,
    )
}

/// Rows `rows` of the pair into `acc`, with AVX-512, AVX2 or plain arrays as the CPU offers
/// ([`version`]); every version forms the same sums in the same order (the same bits).
pub(crate) fn block(inp: &KernelInput<'_>, rows: Rows, acc: &mut Acc) {
    let d = inp.u.ncols();
    let t = terms(inp);
    match version() {
        // SAFETY: the CPU has AVX-512F.
        Version::Avx512 => unsafe { by_terms!(rows_avx512, d, t)(inp, rows, acc) },
        // SAFETY: the CPU has AVX2.
        Version::Avx2 => unsafe { by_terms!(rows_avx2, d, t)(inp, rows, acc) },
        // The portable version reads the terms at run time (one instantiation per D).
        Version::Plain => by_dim!(rows_plain, d, flags::DYN)(inp, rows, acc),
    }
}

#[target_feature(enable = "avx512f")]
fn rows_avx512<const D: usize, const F: u8>(inp: &KernelInput<'_>, rows: Rows, acc: &mut Acc) {
    rows_of::<Avx512, D, F>(inp, rows, acc)
}

#[target_feature(enable = "avx2")]
fn rows_avx2<const D: usize, const F: u8>(inp: &KernelInput<'_>, rows: Rows, acc: &mut Acc) {
    rows_of::<Avx2, D, F>(inp, rows, acc)
}

fn rows_plain<const D: usize, const F: u8>(inp: &KernelInput<'_>, rows: Rows, acc: &mut Acc) {
    rows_of::<Plain, D, F>(inp, rows, acc)
}

/// Horizontal sum of lane accumulators plus the remainder's terms (lanes first).
#[inline(always)]
fn hsum(acc: &[f64; LANES], rest: &[f64]) -> f64 {
    acc.iter().sum::<f64>() + rest.iter().sum::<f64>()
}

/// The rows of the pair with the first D input dimensions fused into the pass, forming the
/// terms F ([`flags`]).
#[inline(always)]
fn rows_of<V: Lanes, const D: usize, const F: u8>(
    inp: &KernelInput<'_>,
    rows: Rows,
    acc: &mut Acc,
) {
    let n = inp.alpha.len();
    let d = inp.u.ncols();
    let dd = D.min(d);
    let mut gbuf = [0.0f64; TILE];
    for i in rows {
        // A symmetric pair visits j >= i; the diagonal then reaches the row and the column
        // accumulators alike and is taken out of one of them at the end of the row.
        let s0 = if inp.symmetric { i } else { 0 };
        let ai = inp.alpha[i];
        let wai = inp.wa[i];
        let mut row_sum = 0.0;
        let mut row_qb = 0.0;
        let mut row_gnu = [0.0f64; 16];
        let mut diag = (0.0, 0.0);
        let mut row_ikq = 0.0;
        let mut diag_ikq = 0.0;
        let mut t0 = s0;
        while t0 < n {
            let t1 = (t0 + TILE).min(n);
            let m = t1 - t0;
            let full = m - m % LANES;
            let nr = m - full;
            let diag_tile = t0 == i && inp.symmetric;
            let (gsrc, rsrc, qsrc) = if inp.symmetric {
                (&mut acc.gnu, &mut acc.r, &mut acc.qb)
            } else {
                (&mut acc.gtnu, &mut acc.cc, &mut acc.qtb)
            };
            let mut gcols = gsrc.chunks_exact_mut(n.max(1));
            let mut tile = Tile::<D>::new::<F>(TileParts {
                ai,
                wai,
                ui: std::array::from_fn(|k| if k < d { inp.u[(i, k)] } else { 0.0 }),
                nui: std::array::from_fn(|k| if k < d { inp.nu[(i, k)] } else { 0.0 }),
                extra: (dd..d)
                    .map(|k| (inp.u[(i, k)], &col(inp.xi, k)[t0..t1]))
                    .collect(),
                gamma: &inp.gamma[t0..t1],
                xi: std::array::from_fn(|k| &col(inp.xi, k)[t0..t1]),
                nu: std::array::from_fn(|k| &col(inp.nu, k)[t0..t1]),
                wb: &inp.wb[t0..t1],
                ik: inp.ik.map(|mat| &mat.as_slice()[i * n + t0..i * n + t1]),
                rcol: (inp.symmetric || inp.reductions).then(|| &mut rsrc[t0..t1]),
                gcols: inp.reductions.then(|| {
                    std::array::from_fn(|_| &mut gcols.next().expect("D columns of G ν")[t0..t1])
                }),
                qcol: inp.qb.then(|| &mut qsrc[t0..t1]),
            });
            let rt = tile.runtime();
            let mut sums = Sums::<V, D>::new();
            // Chunks in pairs (two independent chains in flight), each chunk's terms added to
            // the lane accumulators in column order.
            let mut c = 0;
            while V::PAIRS && c + 2 * LANES <= full {
                // SAFETY: c + 2 LANES ≤ full ≤ the tile's width.
                let [a, b] = unsafe { tile.cols::<Two<V>, true, F>(c, 2 * LANES) }.split();
                if c == 0 && diag_tile {
                    diag = (lanes(a.g)[0], lanes(a.q)[0]);
                    diag_ikq = lanes(a.ik)[0];
                }
                sums.absorb::<F>(&a, rt);
                sums.absorb::<F>(&b, rt);
                if d > D {
                    a.g.store(&mut gbuf[c..c + LANES]);
                    b.g.store(&mut gbuf[c + LANES..c + 2 * LANES]);
                }
                c += 2 * LANES;
            }
            while c < full {
                // SAFETY: c + LANES ≤ full ≤ the tile's width.
                let a = unsafe { tile.cols::<V, true, F>(c, LANES) };
                if c == 0 && diag_tile {
                    diag = (lanes(a.g)[0], lanes(a.q)[0]);
                    diag_ikq = lanes(a.ik)[0];
                }
                sums.absorb::<F>(&a, rt);
                if d > D {
                    a.g.store(&mut gbuf[c..c + LANES]);
                }
                c += LANES;
            }
            // The remainder as one padded chunk; its terms are summed after the lanes.
            let (mut rest_g, mut rest_ik, mut rest_qb) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
            let mut rest_gnu = [[0.0f64; LANES]; D];
            if nr > 0 {
                // SAFETY: a partial chunk (its loads are checked).
                let t = unsafe { tile.cols::<V, false, F>(full, nr) };
                (rest_g, rest_ik, rest_qb) = (lanes(t.g), lanes(t.ik), lanes(t.qb));
                for k in 0..D {
                    rest_gnu[k] = lanes(t.gnu[k]);
                }
                if full == 0 && diag_tile {
                    diag = (rest_g[0], lanes(t.q)[0]);
                    diag_ikq = rest_ik[0];
                }
                gbuf[full..m].copy_from_slice(&rest_g[..nr]);
            }
            let (s_g, s_ik, s_qb) = (lanes(sums.g), lanes(sums.ik), lanes(sums.qb));
            let mut s_gnu = [[0.0; LANES]; D];
            for k in 0..D {
                s_gnu[k] = lanes(sums.gnu[k]);
            }
            drop(tile);
            row_sum += hsum(&s_g, &rest_g[..nr]);
            if inp.ik.is_some() {
                row_ikq += hsum(&s_ik, &rest_ik[..nr]);
            }
            if inp.reductions {
                for k in 0..dd {
                    row_gnu[k] += hsum(&s_gnu[k], &rest_gnu[k][..nr]);
                }
                // Input dimensions beyond the fused ones, from the stored G.
                for k in dd..d {
                    let g = &gbuf[..m];
                    let gn = dot(g, &col(inp.nu, k)[t0..t1]);
                    if k < 16 {
                        row_gnu[k] += gn;
                    } else {
                        acc.gnu[k * n + i] += gn;
                    }
                    let dst = if inp.symmetric {
                        &mut acc.gnu[k * n + t0..k * n + t1]
                    } else {
                        &mut acc.gtnu[k * n + t0..k * n + t1]
                    };
                    axpy(dst, inp.nu[(i, k)], g);
                }
            }
            if inp.qb {
                row_qb += hsum(&s_qb, &rest_qb[..nr]);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;
    use nalgebra::DMatrix;

    /// The SIMD version this CPU runs gives the bits of the plain-array version.
    #[test]
    fn every_version_gives_the_same_bits() {
        let mut rng = Rng::new(3);
        for (n, d, symmetric) in [
            (203, 3, true),
            (77, 2, false),
            (41, 10, true),
            (300, 6, false),
            (40, 6, true),
        ] {
            let m = |r: usize, c: usize, rng: &mut Rng| {
                DMatrix::from_fn(r, c, |_, _| 0.3 * rng.normal())
            };
            let (u, xi, nu) = (m(n, d, &mut rng), m(n, d, &mut rng), m(n, d, &mut rng));
            let v = |rng: &mut Rng| (0..n).map(|_| rng.normal()).collect::<Vec<f64>>();
            let (alpha, gamma, wa, wb) = (v(&mut rng), v(&mut rng), v(&mut rng), v(&mut rng));
            let ik = m(n, n, &mut rng);
            let inp = KernelInput {
                alpha: &alpha,
                gamma: &gamma,
                u: &u,
                xi: &xi,
                nu: &nu,
                wa: &wa,
                wb: &wb,
                ik: symmetric.then_some(&ik),
                symmetric,
                reductions: true,
                qb: true,
            };
            // With and without the reductions, Q wb and (symmetric pairs) iK: each writes only
            // its accumulators, and each combination the Jacobians use has its own instance.
            let combos = [(true, true), (false, false), (true, false), (false, true)];
            let with_ik: &[bool] = if symmetric { &[true, false] } else { &[false] };
            for ((reductions, qb), &use_ik) in combos
                .into_iter()
                .flat_map(|c| with_ik.iter().map(move |i| (c, i)))
            {
                let inp = KernelInput {
                    reductions,
                    qb,
                    ik: if use_ik { inp.ik } else { None },
                    ..inp
                };
                let mut b = Acc::new(&inp);
                by_dim!(rows_plain, d, flags::DYN)(&inp, 0..n, &mut b);
                let mut versions = vec![
                    ("detected", block as fn(&KernelInput<'_>, Rows, &mut Acc)),
                    ("separate loops", crate::kernel::loops::block),
                ];
                {
                    if std::is_x86_feature_detected!("avx512f") {
                        // SAFETY: the CPU has AVX-512F.
                        versions.push(("avx512", |i, r, a| unsafe {
                            by_terms!(rows_avx512, i.u.ncols(), terms(i))(i, r, a)
                        }));
                    }
                    if std::is_x86_feature_detected!("avx2") {
                        // SAFETY: the CPU has AVX2.
                        versions.push(("avx2", |i, r, a| unsafe {
                            by_terms!(rows_avx2, i.u.ncols(), terms(i))(i, r, a)
                        }));
                    }
                }
                let bits = |acc: &Acc| -> Vec<u64> {
                    [&acc.r, &acc.cc, &acc.gnu, &acc.gtnu, &acc.qb, &acc.qtb]
                        .iter()
                        .flat_map(|x| x.iter().map(|y| y.to_bits()))
                        .chain([acc.ikq.to_bits()])
                        .collect()
                };
                for (name, f) in versions {
                    let mut a = Acc::new(&inp);
                    f(&inp, 0..n, &mut a);
                    assert!(
                        bits(&a) == bits(&b),
                        "{name}: n={n} d={d} symmetric={symmetric} reductions={reductions} qb={qb} ik={use_ik}"
                    );
                }
            }
        }
    }
}
