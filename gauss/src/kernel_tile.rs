//! One chunk of columns of one row of the fused kernel pass ([`crate::kernel_pass`]): the
//! tile's inputs and column accumulators ([`Tile`]), the chunk's terms ([`Terms`]: Q, G and
//! what every reduction adds) and the lane accumulators they are summed into ([`Sums`]).

use crate::kernel::{KernelInput, LANES};
use crate::lanes::{Lanes, Two};

/// Lanes j..j+W of x, or j..j+len padded with zeros (the last chunk of a tile, W = 8).
#[inline(always)]
fn load<V: Lanes, const FULL: bool>(x: &[f64], j: usize, len: usize) -> V {
    if FULL {
        V::load(&x[j..j + V::W])
    } else {
        V::load_part(&x[j..], len)
    }
}

/// x[j..j+W] += v (or only its first len lanes), lane by lane.
#[inline(always)]
fn add_to<V: Lanes, const FULL: bool>(x: &mut [f64], j: usize, len: usize, v: V) {
    if FULL {
        let c = &mut x[j..j + V::W];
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
    pub(crate) fn absorb(&mut self, t: &Terms<V, D>, inp: &KernelInput<'_>) {
        self.g = self.g.add(t.g);
        if inp.ik.is_some() {
            self.ik = self.ik.add(t.ik);
        }
        if inp.qb {
            self.qb = self.qb.add(t.qb);
        }
        if inp.reductions {
            for k in 0..D {
                self.gnu[k] = self.gnu[k].add(t.gnu[k]);
            }
        }
    }
}

/// One tile of one row: the row's scalars, the tile's input columns and the column
/// accumulators it adds to (all slices start at the tile's first column).
pub(crate) struct Tile<'a, const D: usize> {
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

impl<const D: usize> Tile<'_, D> {
    /// Columns j..j+len of the tile (len = LANES when FULL): their terms, and their additions
    /// to the column accumulators. Lanes past len are padding and are not added anywhere.
    #[inline(always)]
    pub(crate) fn cols<V: Lanes, const FULL: bool>(&mut self, j: usize, len: usize) -> Terms<V, D> {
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
        let (g, ik) = match self.ik {
            Some(c) => {
                let c = load::<V, FULL>(c, j, len);
                (wai.mul(w).sub(c).mul(q), c.mul(q))
            }
            None => (wai.mul(w).mul(q), V::splat(0.0)),
        };
        if let Some(rc) = self.rcol.as_deref_mut() {
            add_to::<V, FULL>(rc, j, len, g);
        }
        let mut gnu = [V::splat(0.0); D];
        if let Some(gc) = self.gcols.as_mut() {
            for k in 0..D {
                gnu[k] = g.mul(load::<V, FULL>(self.nu[k], j, len));
                add_to::<V, FULL>(gc[k], j, len, V::splat(self.nui[k]).mul(g));
            }
        }
        let mut qb = V::splat(0.0);
        if let Some(qc) = self.qcol.as_deref_mut() {
            qb = q.mul(w);
            add_to::<V, FULL>(qc, j, len, wai.mul(q));
        }
        Terms { q, g, ik, gnu, qb }
    }
}
