//! One chunk of columns of one row of the fused kernel pass ([`crate::kernel::pass`]): the
//! tile's inputs and column accumulators ([`Tile`]), the chunk's terms ([`Terms`]: Q, G and
//! what every reduction adds) and the lane accumulators they are summed into ([`Sums`]).
//!
//! Which optional terms a pass forms (iK, the column sums, the reductions, Q β) is a const
//! generic F ([`flags`]) where the pass is instantiated for that combination, so the chunk's
//! loop has no tests of them; [`flags::DYN`] reads them from the input instead. A full chunk's
//! loads are unchecked: its caller promises that the chunk lies within the tile's width, and
//! [`Tile::new`] has checked every slice the pass uses against that width. (The bounds checks
//! and the tests of the terms were an eighth of the pass's instructions.)

/// The optional terms of a pass, as bits of a const generic.
pub(crate) mod flags {
    /// The model-variance term iK (G = (wa wbᵀ − iK)∘Q, and Σ iK∘Q).
    pub(crate) const IK: u8 = 1;
    /// The row sums (symmetric) or column sums of G.
    pub(crate) const RC: u8 = 2;
    /// The reductions `G ν` and `Gᵀ ν`.
    pub(crate) const RED: u8 = 4;
    /// Q β_b and Qᵀ β_a.
    pub(crate) const QB: u8 = 8;
    /// The terms are read from the input at run time.
    pub(crate) const DYN: u8 = 128;

    /// The bits of the terms present.
    #[inline(always)]
    pub(crate) const fn of(ik: bool, rc: bool, red: bool, qb: bool) -> u8 {
        (ik as u8 * IK) | (rc as u8 * RC) | (red as u8 * RED) | (qb as u8 * QB)
    }

    /// Whether the pass instantiated for F forms the term `bit`, given the input's `runtime` bits.
    #[inline(always)]
    pub(crate) const fn on<const F: u8>(bit: u8, runtime: u8) -> bool {
        (if F & DYN != 0 { runtime } else { F }) & bit != 0
    }
}

use crate::kernel::LANES;
use crate::kernel::lanes::{Lanes, Two};

/// Lanes j..j+W of x, or j..j+len padded with zeros (the last chunk of a tile, W = 8).
///
/// Safety: with FULL, j + W ≤ x.len().
#[inline(always)]
unsafe fn load<V: Lanes, const FULL: bool>(x: &[f64], j: usize, len: usize) -> V {
    if FULL {
        // SAFETY: the caller's j + W ≤ x.len().
        V::load(unsafe { x.get_unchecked(j..j + V::W) })
    } else {
        V::load_part(&x[j..], len)
    }
}

/// x[j..j+W] += v (or only its first len lanes), lane by lane.
///
/// Safety: with FULL, j + W ≤ x.len().
#[inline(always)]
unsafe fn add_to<V: Lanes, const FULL: bool>(x: &mut [f64], j: usize, len: usize, v: V) {
    if FULL {
        // SAFETY: the caller's j + W ≤ x.len().
        let c = unsafe { x.get_unchecked_mut(j..j + V::W) };
        V::load(c).add(v).store(c);
    } else {
        let c = &mut x[j..];
        V::load_part(c, len).add(v).store_part(c, len);
    }
}

#[inline(always)]
pub(crate) fn lanes<V: Lanes>(v: V) -> [f64; LANES] {
    let mut a = [0.0; LANES];
    v.store(&mut a);
    a
}

/// Terms of one chunk of columns of one row: Q, G, iK∘Q, G ν (the first D dimensions), Q β_b.
pub(crate) struct Terms<V, const D: usize> {
    pub(crate) q: V,
    pub(crate) g: V,
    pub(crate) ik: V,
    pub(crate) gnu: [V; D],
    pub(crate) qb: V,
}

impl<V: Lanes, const D: usize> Terms<Two<V>, D> {
    /// The two chunks' terms, first then second.
    #[inline(always)]
    pub(crate) fn split(self) -> [Terms<V, D>; 2] {
        [
            Terms {
                q: self.q.0,
                g: self.g.0,
                ik: self.ik.0,
                gnu: std::array::from_fn(|k| self.gnu[k].0),
                qb: self.qb.0,
            },
            Terms {
                q: self.q.1,
                g: self.g.1,
                ik: self.ik.1,
                gnu: std::array::from_fn(|k| self.gnu[k].1),
                qb: self.qb.1,
            },
        ]
    }
}

/// Lane accumulators of a tile's terms.
pub(crate) struct Sums<V, const D: usize> {
    pub(crate) g: V,
    pub(crate) ik: V,
    pub(crate) qb: V,
    pub(crate) gnu: [V; D],
}

impl<V: Lanes, const D: usize> Sums<V, D> {
    #[inline(always)]
    pub(crate) fn new() -> Self {
        let z = V::splat(0.0);
        Sums {
            g: z,
            ik: z,
            qb: z,
            gnu: [z; D],
        }
    }
    #[inline(always)]
    pub(crate) fn absorb<const F: u8>(&mut self, t: &Terms<V, D>, runtime: u8) {
        self.g = self.g.add(t.g);
        if flags::on::<F>(flags::IK, runtime) {
            self.ik = self.ik.add(t.ik);
        }
        if flags::on::<F>(flags::QB, runtime) {
            self.qb = self.qb.add(t.qb);
        }
        if flags::on::<F>(flags::RED, runtime) {
            for k in 0..D {
                self.gnu[k] = self.gnu[k].add(t.gnu[k]);
            }
        }
    }
}

/// The parts of one tile of one row: the row's scalars, the tile's input columns and the
/// column accumulators it adds to (all slices start at the tile's first column); checked
/// into a [`Tile`] by [`Tile::new`].
pub(crate) struct TileParts<'a, const D: usize> {
    pub(crate) ai: f64,
    pub(crate) wai: f64,
    pub(crate) ui: [f64; D],
    pub(crate) nui: [f64; D],
    /// u_ik for the dimensions beyond D, with their ξ columns.
    pub(crate) extra: Vec<(f64, &'a [f64])>,
    pub(crate) gamma: &'a [f64],
    pub(crate) xi: [&'a [f64]; D],
    pub(crate) nu: [&'a [f64]; D],
    pub(crate) wb: &'a [f64],
    pub(crate) ik: Option<&'a [f64]>,
    /// Row sums (symmetric) or column sums of G.
    pub(crate) rcol: Option<&'a mut [f64]>,
    /// G ν (symmetric) or Gᵀ ν columns, the first D dimensions.
    pub(crate) gcols: Option<[&'a mut [f64]; D]>,
    /// Q β_b (symmetric) or Qᵀ β_a.
    pub(crate) qcol: Option<&'a mut [f64]>,
}

/// One tile of one row, its slices checked against its width m (an absent optional one is
/// empty, and its bit is off in `runtime`).
pub(crate) struct Tile<'a, const D: usize> {
    ai: f64,
    wai: f64,
    ui: [f64; D],
    nui: [f64; D],
    extra: Vec<(f64, &'a [f64])>,
    gamma: &'a [f64],
    xi: [&'a [f64]; D],
    nu: [&'a [f64]; D],
    wb: &'a [f64],
    ik: &'a [f64],
    rcol: &'a mut [f64],
    gcols: [&'a mut [f64]; D],
    qcol: &'a mut [f64],
    m: usize,
    runtime: u8,
}

impl<'a, const D: usize> Tile<'a, D> {
    /// The tile of width m = γ's length, for the pass instantiated for F: every slice the
    /// pass reads or writes is checked to be m long, and F's terms to be the ones present.
    #[inline(always)]
    pub(crate) fn new<const F: u8>(p: TileParts<'a, D>) -> Self {
        let m = p.gamma.len();
        let runtime = flags::of(
            p.ik.is_some(),
            p.rcol.is_some(),
            p.gcols.is_some(),
            p.qcol.is_some(),
        );
        assert!(
            F & flags::DYN != 0 || F == runtime,
            "a kernel pass for terms {F:#x} run on {runtime:#x}"
        );
        let long = |x: &[f64]| x.len() == m;
        let ok = long(p.wb)
            && p.xi.iter().all(|x| long(x))
            && p.extra.iter().all(|(_, x)| long(x))
            && p.ik.is_none_or(long)
            && p.rcol.as_deref().is_none_or(long)
            && p.qcol.as_deref().is_none_or(long)
            && (p.gcols.is_none() || p.nu.iter().all(|x| long(x)))
            && p.gcols.as_ref().is_none_or(|g| g.iter().all(|x| long(x)));
        assert!(ok, "a kernel tile's columns are not all {m} long");
        Tile {
            ai: p.ai,
            wai: p.wai,
            ui: p.ui,
            nui: p.nui,
            extra: p.extra,
            gamma: p.gamma,
            xi: p.xi,
            nu: p.nu,
            wb: p.wb,
            ik: p.ik.unwrap_or(&[]),
            rcol: p.rcol.unwrap_or(&mut []),
            gcols: p
                .gcols
                .unwrap_or_else(|| std::array::from_fn(|_| &mut [][..])),
            qcol: p.qcol.unwrap_or(&mut []),
            m,
            runtime,
        }
    }

    /// The terms present ([`flags`] bits), for [`Sums::absorb`].
    pub(crate) fn runtime(&self) -> u8 {
        self.runtime
    }

    /// Columns j..j+len of the tile (len = LANES when FULL): their terms, and their additions
    /// to the column accumulators. Lanes past len are padding and are not added anywhere.
    ///
    /// Safety: with FULL, j + W ≤ the tile's width (every slice read or written is that long,
    /// [`Tile::new`]); a partial chunk's loads are checked.
    #[inline(always)]
    pub(crate) unsafe fn cols<V: Lanes, const FULL: bool, const F: u8>(
        &mut self,
        j: usize,
        len: usize,
    ) -> Terms<V, D> {
        debug_assert!(!FULL || j + V::W <= self.m, "a chunk past the tile's end");
        let on = |bit: u8| flags::on::<F>(bit, self.runtime);
        // SAFETY (every load and add_to): the caller's j + W ≤ m, each used slice's length.
        unsafe {
            let mut e = load::<V, FULL>(self.gamma, j, len).add(V::splat(self.ai));
            for k in 0..D {
                let x = load::<V, FULL>(self.xi[k], j, len);
                e = e.add(V::splat(self.ui[k]).mul(x));
            }
            for (uik, xk) in &self.extra {
                e = e.add(V::splat(*uik).mul(load::<V, FULL>(xk, j, len)));
            }
            let q = e.exp();
            let w = load::<V, FULL>(self.wb, j, len);
            let wai = V::splat(self.wai);
            let (g, ik) = if on(flags::IK) {
                let c = load::<V, FULL>(self.ik, j, len);
                (wai.mul(w).sub(c).mul(q), c.mul(q))
            } else {
                (wai.mul(w).mul(q), V::splat(0.0))
            };
            if on(flags::RC) {
                add_to::<V, FULL>(self.rcol, j, len, g);
            }
            let mut gnu = [V::splat(0.0); D];
            if on(flags::RED) {
                for k in 0..D {
                    gnu[k] = g.mul(load::<V, FULL>(self.nu[k], j, len));
                    add_to::<V, FULL>(self.gcols[k], j, len, V::splat(self.nui[k]).mul(g));
                }
            }
            let mut qb = V::splat(0.0);
            if on(flags::QB) {
                qb = q.mul(w);
                add_to::<V, FULL>(self.qcol, j, len, wai.mul(q));
            }
            Terms { q, g, ik, gnu, qb }
        }
    }
}

#[cfg(test)]
mod tests {
    //! The checks the unchecked loads rely on: a tile whose slices are not all as wide as γ,
    //! or a pass instantiated for other terms than the tile has, is refused before any load.
    use super::*;

    /// A tile of width 8 with every term, one slice `short` shortened (by name).
    fn parts<'a>(
        cols: &'a [f64],
        short: &'a [f64],
        acc: &'a mut [Vec<f64>; 4],
        which: &str,
    ) -> TileParts<'a, 2> {
        let pick = |name: &str| if name == which { short } else { cols };
        let [r, g0, g1, q] = acc;
        TileParts {
            ai: 0.1,
            wai: 1.0,
            ui: [0.2, 0.3],
            nui: [1.0, 1.0],
            extra: vec![(0.1, pick("extra"))],
            gamma: cols,
            xi: [pick("xi"), cols],
            nu: [cols, pick("nu")],
            wb: pick("wb"),
            ik: Some(pick("ik")),
            rcol: Some(r.as_mut_slice()),
            gcols: Some([g0.as_mut_slice(), g1.as_mut_slice()]),
            qcol: Some(q.as_mut_slice()),
        }
    }

    fn refused(f: impl FnOnce() + std::panic::UnwindSafe) -> String {
        let e = std::panic::catch_unwind(f).expect_err("the tile must be refused");
        e.downcast_ref::<String>().cloned().unwrap_or_default()
    }

    const ALL: u8 = flags::IK | flags::RC | flags::RED | flags::QB;

    #[test]
    fn a_tile_with_a_short_slice_is_refused() {
        let (cols, short) = (vec![0.5; 8], vec![0.5; 7]);
        let mut acc = [vec![0.0; 8], vec![0.0; 8], vec![0.0; 8], vec![0.0; 8]];
        // the whole tile as it should be
        let _ = Tile::new::<ALL>(parts(&cols, &short, &mut acc, "none"));
        for which in ["xi", "nu", "wb", "ik", "extra"] {
            let msg = refused(|| {
                let mut acc = [vec![0.0; 8], vec![0.0; 8], vec![0.0; 8], vec![0.0; 8]];
                let _ = Tile::new::<ALL>(parts(&cols, &short, &mut acc, which));
            });
            assert_eq!(msg, "a kernel tile's columns are not all 8 long", "{which}");
        }
        // an accumulator too short
        let msg = refused(|| {
            let mut acc = [vec![0.0; 8], vec![0.0; 8], vec![0.0; 7], vec![0.0; 8]];
            let _ = Tile::new::<ALL>(parts(&cols, &short, &mut acc, "none"));
        });
        assert_eq!(msg, "a kernel tile's columns are not all 8 long");
    }

    #[test]
    fn a_pass_for_other_terms_is_refused_and_dyn_takes_any() {
        let (cols, short) = (vec![0.5; 8], vec![0.5; 8]);
        let msg = refused(|| {
            let mut acc = [vec![0.0; 8], vec![0.0; 8], vec![0.0; 8], vec![0.0; 8]];
            let _ = Tile::new::<{ flags::RC | flags::RED }>(parts(&cols, &short, &mut acc, "-"));
        });
        assert_eq!(msg, "a kernel pass for terms 0x6 run on 0xf");
        let mut acc = [vec![0.0; 8], vec![0.0; 8], vec![0.0; 8], vec![0.0; 8]];
        let _ = Tile::new::<{ flags::DYN }>(parts(&cols, &short, &mut acc, "-"));
    }
}
