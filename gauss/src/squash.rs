//! Sine squashing of Gaussian variables: pilco's gSin (`e sin(x_i)`) and gSat
//! (`e (9 sin x_i + sin 3x_i)/8`, range [−e, e], slope 1.5e at 0), with closed-form moments.
//!
//! Both act on selected entries `idx` (I of them) of a D-dimensional Gaussian; outputs M (I),
//! S (I x I), C = inv(s) cov[x, y] (D x I) and the usual Jacobians (no parameters).

use crate::bits::portable::mul;
use crate::layout::{sym_cols, vec_index};
use crate::math;
use crate::moments::{Jacobians, Moments};
use crate::select::Select;
use nalgebra::{DMatrix, DVector};
use std::cell::RefCell;
use std::rc::Rc;

/// `y_j = e_j sin(x_{idx_j})` for x ~ N(m, v) (pilco gSin).
pub fn gsin(
    m: &DVector<f64>,
    v: &DMatrix<f64>,
    idx: &[usize],
    e: &[f64],
    want_jac: bool,
) -> Moments {
    let d = m.len();
    let ni = idx.len();
    let mi: Vec<f64> = idx.iter().map(|&k| m[k]).collect();
    let vi = DMatrix::from_fn(ni, ni, |a, b| v[(idx[a], idx[b])]);
    let vii: Vec<f64> = (0..ni).map(|a| vi[(a, a)]).collect();
    let mean = DVector::from_fn(ni, |a, _| {
        e[a] * math::exp(-vii[a] / 2.0) * math::sin(mi[a])
    });
    let lq = DMatrix::from_fn(ni, ni, |a, b| -(vii[a] + vii[b]) / 2.0);
    let q = lq.map(math::exp);
    let cov = DMatrix::from_fn(ni, ni, |a, b| {
        let t1 = (math::exp(lq[(a, b)] + vi[(a, b)]) - q[(a, b)]) * math::cos(mi[a] - mi[b]);
        let t2 = (math::exp(lq[(a, b)] - vi[(a, b)]) - q[(a, b)]) * math::cos(mi[a] + mi[b]);
        e[a] * e[b] * (t1 - t2) / 2.0
    });
    let mut c = DMatrix::zeros(d, ni);
    for a in 0..ni {
        c[(idx[a], a)] = e[a] * math::exp(-vii[a] / 2.0) * math::cos(mi[a]);
    }
    let jac = want_jac.then(|| {
        let mut j = Jacobians::zeros(d, ni, 0);
        j.dm_dm = c.transpose();
        let u1 = DMatrix::from_fn(ni, ni, |a, b| {
            -(math::exp(lq[(a, b)] + vi[(a, b)]) - q[(a, b)]) * math::sin(mi[a] - mi[b])
        });
        let u2 = DMatrix::from_fn(ni, ni, |a, b| {
            (math::exp(lq[(a, b)] - vi[(a, b)]) - q[(a, b)]) * math::sin(mi[a] + mi[b])
        });
        for jj in 0..ni {
            let u = |k: usize| if k == jj { 0.5 } else { 0.0 };
            for a in 0..ni {
                for b in 0..ni {
                    j.ds_dm[(vec_index(a, b, ni), idx[jj])] =
                        e[a] * e[b] * (u1[(a, b)] * (u(a) - u(b)) + u2[(a, b)] * (u(a) + u(b)));
                }
            }
            let (ij, ej) = (idx[jj], e[jj]);
            j.ds_ds[(vec_index(jj, jj, ni), vec_index(ij, ij, d))] = math::exp(-vii[jj])
                * (1.0 + (2.0 * math::exp(-vii[jj]) - 1.0) * math::cos(2.0 * mi[jj]))
                * ej
                * ej
                / 2.0;
            for k in (0..ni).filter(|&k| k != jj) {
                let ik = idx[k];
                let row = vec_index(jj, k, ni);
                j.ds_ds[(row, vec_index(ij, ik, d))] = (math::exp(lq[(jj, k)] + vi[(jj, k)])
                    * math::cos(mi[jj] - mi[k])
                    + math::exp(lq[(jj, k)] - vi[(jj, k)]) * math::cos(mi[jj] + mi[k]))
                    * ej
                    * e[k]
                    / 2.0;
                j.ds_ds[(row, vec_index(ij, ij, d))] = -cov[(jj, k)] / 2.0;
                j.ds_ds[(row, vec_index(ik, ik, d))] = -cov[(jj, k)] / 2.0;
            }
            j.dc_dm[(vec_index(ij, jj, d), ij)] = -mean[jj];
            j.dc_ds[(vec_index(ij, jj, d), vec_index(ij, ij, d))] = -c[(ij, jj)] / 2.0;
            j.dm_ds[(jj, vec_index(ij, ij, d))] = -mean[jj] / 2.0;
        }
        j
    });
    Moments {
        m: mean,
        s: cov,
        c,
        jac,
    }
}

/// gSat's selection matrices for d inputs and ni squashed entries: P = [I; 3I] (2d x d) takes
/// x to [x; 3x], P2 = [I I] (ni x 2ni) adds the two sines, Q = [I 3I] (d x 2d) the cross
/// covariances; and the Kronecker products the Jacobians need. Built once per (d, ni) and
/// thread (the policy's squash has the same shape at every call) for the small squashes.
struct SatMats {
    p: Select,
    pt: Select,
    p2: Select,
    p2t: Select,
    qm: Select,
    kpp: Select,
    k22: Select,
    k2q: Select,
}

impl SatMats {
    fn build(d: usize, ni: usize) -> Self {
        let three = |r: usize, c: usize| match () {
            _ if r == c => 1.0,
            _ if r == c + d => 3.0,
            _ => 0.0,
        };
        let p = Select::new(DMatrix::from_fn(2 * d, d, three));
        let qm = Select::new(DMatrix::from_fn(d, 2 * d, |r, c| three(c, r)));
        let p2 = Select::new(DMatrix::from_fn(ni, 2 * ni, |r, c| {
            if c == r || c == r + ni { 1.0 } else { 0.0 }
        }));
        SatMats {
            pt: p.transpose(),
            p2t: p2.transpose(),
            kpp: p.kron(&p),
            k22: p2.kron(&p2),
            k2q: p2.kron(&qm),
            p,
            p2,
            qm,
        }
    }

    /// Largest P ⊗ P kept between calls ((2d)² x d² entries: up to d = 11). A larger squash
    /// builds its matrices at each call, as before, so the memory it holds stays transient.
    const KEEP: usize = 1 << 16;

    fn get(d: usize, ni: usize) -> Rc<SatMats> {
        if d.checked_pow(4)
            .is_none_or(|d4| d4.saturating_mul(4) > Self::KEEP)
        {
            return Rc::new(SatMats::build(d, ni));
        }
        thread_local! {
            static LAST: RefCell<Option<(usize, usize, Rc<SatMats>)>> = const { RefCell::new(None) };
        }
        LAST.with(|last| {
            let mut last = last.borrow_mut();
            match &*last {
                Some((ld, lni, sm)) if (*ld, *lni) == (d, ni) => sm.clone(),
                _ => {
                    let sm = Rc::new(SatMats::build(d, ni));
                    *last = Some((d, ni, sm.clone()));
                    sm
                }
            }
        })
    }
}

/// gSat's two sines of [x; 3x] (2d entries): the entries `idx` of x and of 3x, with the
/// amplitudes 9e/8 and e/8.
fn sines(idx: &[usize], e: &[f64], d: usize) -> (Vec<usize>, Vec<f64>) {
    let idx2 = idx
        .iter()
        .copied()
        .chain(idx.iter().map(|k| k + d))
        .collect();
    let e2 = e
        .iter()
        .map(|x| 9.0 * x / 8.0)
        .chain(e.iter().map(|x| x / 8.0))
        .collect();
    (idx2, e2)
}

/// `y_j = e_j (9 sin x_{idx_j} + sin 3x_{idx_j}) / 8` for x ~ N(m, v) (pilco gSat).
pub fn gsat(
    m: &DVector<f64>,
    v: &DMatrix<f64>,
    idx: &[usize],
    e: &[f64],
    want_jac: bool,
) -> Moments {
    let d = m.len();
    let ni = idx.len();
    // Augment x to [x; 3x] and squash both copies with gSin. The moments' products are small
    // and stay dense; the Jacobians' (with the Kronecker products) go by the non-zeros.
    let sm = SatMats::get(d, ni);
    let ma = sm.p.dense() * m;
    let va = crate::layout::symmetrize(&mul(&mul(sm.p.dense(), v), sm.pt.dense()));
    let (idx2, e2) = sines(idx, e, d);
    let g = gsin(&ma, &va, &idx2, &e2, want_jac);
    let SatMats {
        p,
        p2,
        p2t,
        qm,
        kpp,
        k22,
        k2q,
        ..
    } = &*sm;
    let mean = p2.dense() * &g.m;
    let cov = crate::layout::symmetrize(&mul(&mul(p2.dense(), &g.s), p2t.dense()));
    let c = mul(&mul(qm.dense(), &g.c), p2t.dense());
    let jac = g.jac.map(|ga| {
        let mut j = Jacobians {
            dm_dm: p.right(&p2.left(&ga.dm_dm)),
            dm_ds: kpp.right(&p2.left(&ga.dm_ds)),
            ds_dm: p.right(&k22.left(&ga.ds_dm)),
            ds_ds: kpp.right(&k22.left(&ga.ds_ds)),
            dc_dm: p.right(&k2q.left(&ga.dc_dm)),
            dc_ds: kpp.right(&k2q.left(&ga.dc_ds)),
            dm_dp: DMatrix::zeros(ni, 0),
            ds_dp: DMatrix::zeros(ni * ni, 0),
            dc_dp: DMatrix::zeros(d * ni, 0),
        };
        sym_cols(&mut j.dm_ds, d);
        sym_cols(&mut j.ds_ds, d);
        sym_cols(&mut j.dc_ds, d);
        j
    });
    Moments {
        m: mean,
        s: cov,
        c,
        jac,
    }
}

/// The squash itself, `e (9 sin x + sin 3x) / 8`, for a deterministic x.
pub fn sat(x: f64, e: f64) -> f64 {
    e * (9.0 * math::sin(x) + math::sin(3.0 * x)) / 8.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn raw(x: &DMatrix<f64>) -> Vec<u64> {
        x.iter().map(|v| v.to_bits()).collect()
    }

    /// gSat as it was written with nalgebra's dense products: the bits `select` must keep.
    fn dense_gsat_jac(m: &DVector<f64>, v: &DMatrix<f64>, idx: &[usize], e: &[f64]) -> Jacobians {
        let (d, ni) = (m.len(), idx.len());
        let sm = SatMats::build(d, ni);
        let (p, p2, qm) = (sm.p.dense(), sm.p2.dense(), sm.qm.dense());
        let va = crate::layout::symmetrize(&(p * v * p.transpose()));
        let (idx2, e2) = sines(idx, e, d);
        let ga = gsin(&(p * m), &va, &idx2, &e2, true).jac.unwrap();
        let (kpp, k22, k2q) = (p.kronecker(p), p2.kronecker(p2), p2.kronecker(qm));
        let mut j = Jacobians::zeros(d, ni, 0);
        j.dm_dm = p2 * &ga.dm_dm * p;
        j.dm_ds = p2 * &ga.dm_ds * &kpp;
        j.ds_dm = &k22 * &ga.ds_dm * p;
        j.ds_ds = &k22 * &ga.ds_ds * &kpp;
        j.dc_dm = &k2q * &ga.dc_dm * p;
        j.dc_ds = &k2q * &ga.dc_ds * &kpp;
        sym_cols(&mut j.dm_ds, d);
        sym_cols(&mut j.ds_ds, d);
        sym_cols(&mut j.dc_ds, d);
        j
    }

    #[test]
    fn the_jacobians_have_the_dense_products_bits_for_every_shape_in_turn() {
        let mut rng = Rng::new(77);
        // shapes in turn, and back, so the kept matrices are the ones of the shape at hand;
        // d = 12 is above the size kept between calls
        for (d, idx) in [
            (3, vec![2]),
            (5, vec![1, 4]),
            (3, vec![2]),
            (12, vec![0, 7]),
            (2, vec![1]),
        ] {
            let m = DVector::from_fn(d, |_, _| rng.normal());
            let a = DMatrix::from_fn(d, d, |_, _| 0.4 * rng.normal());
            let v = &a * a.transpose() + DMatrix::identity(d, d) * 0.05;
            let e: Vec<f64> = idx.iter().map(|_| 1.0 + rng.uniform()).collect();
            let got = gsat(&m, &v, &idx, &e, true).jac.unwrap();
            let want = dense_gsat_jac(&m, &v, &idx, &e);
            for (g, w, what) in [
                (&got.dm_dm, &want.dm_dm, "dm_dm"),
                (&got.dm_ds, &want.dm_ds, "dm_ds"),
                (&got.ds_dm, &want.ds_dm, "ds_dm"),
                (&got.ds_ds, &want.ds_ds, "ds_ds"),
                (&got.dc_dm, &want.dc_dm, "dc_dm"),
                (&got.dc_ds, &want.dc_ds, "dc_ds"),
            ] {
                assert_eq!(raw(g), raw(w), "{what}, d = {d}, idx = {idx:?}");
            }
        }
    }
}
