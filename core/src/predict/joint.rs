//! The joint Gaussian of one propagation step and its Jacobians (pilco `propagated.m`,
//! `fillIn`): blocks are appended one after another, each computed from some earlier entries,
//! and the chain rule plus the cross covariances `S(j,k) = S(j,i) C` are filled in.
//!
//! Layout: the joint vector has F entries; `m` is F, `s` F x F; Jacobians with respect to the
//! step's input mean m0 (D0), covariance s0 (D0 x D0, symmetric-split) and the policy
//! parameters p (P): `mdm` F x D0, `mds` F x D0², `sdm` F² x D0, `sds` F² x D0², `mdp` F x P,
//! `sdp` F² x P. Rows of vec(s) are column-major (i + j F).

use super::wide;
use pilco_gauss::bits::small;
use pilco_gauss::{DMatrix, DVector, Moments};

pub struct Joint {
    pub f: usize,
    pub m: DVector<f64>,
    pub s: DMatrix<f64>,
    pub jac: Option<JointJac>,
}

pub struct JointJac {
    pub mdm: DMatrix<f64>,
    pub mds: DMatrix<f64>,
    pub sdm: DMatrix<f64>,
    pub sds: DMatrix<f64>,
    pub mdp: DMatrix<f64>,
    pub sdp: DMatrix<f64>,
}

/// Positions in vec(S) (F x F, column-major) of the block rows `r` x cols `c`, traversed
/// column-major over the block.
fn block_index(r: &[usize], c: &[usize], f: usize) -> Vec<usize> {
    let mut out = Vec::with_capacity(r.len() * c.len());
    for &cj in c {
        for &ri in r {
            out.push(ri + cj * f);
        }
    }
    out
}

/// Rows `idx` of `a`.
fn rows(a: &DMatrix<f64>, idx: &[usize]) -> DMatrix<f64> {
    DMatrix::from_fn(idx.len(), a.ncols(), |r, c| a[(idx[r], c)])
}

fn set_rows(a: &mut DMatrix<f64>, idx: &[usize], v: &DMatrix<f64>) {
    for (r, &i) in idx.iter().enumerate() {
        a.row_mut(i).copy_from(&v.row(r));
    }
}

/// Rows `idx` of `a` as the columns of a P x |idx| matrix (P = the columns of `a`).
fn rows_t(a: &DMatrix<f64>, idx: &[usize]) -> DMatrix<f64> {
    let (n, src) = (a.nrows(), a.as_slice());
    let mut out = DMatrix::zeros(a.ncols(), idx.len());
    if a.ncols() == 0 {
        return out;
    }
    for (col, &i) in out.as_mut_slice().chunks_exact_mut(a.ncols()).zip(idx) {
        for (c, v) in col.iter_mut().enumerate() {
            *v = src[i + c * n];
        }
    }
    out
}

/// Rows `idx` of `a` from the columns of `vt`.
fn set_rows_t(a: &mut DMatrix<f64>, idx: &[usize], vt: &DMatrix<f64>) {
    let (n, p) = (a.nrows(), vt.nrows());
    if p == 0 {
        return;
    }
    let dst = a.as_mut_slice();
    for (col, &i) in vt.as_slice().chunks_exact(p).zip(idx) {
        for (c, v) in col.iter().enumerate() {
            dst[i + c * n] = *v;
        }
    }
}

impl Joint {
    /// A joint vector of F entries whose first D0 are the input x0 ~ N(m0, s0).
    pub fn new(
        m0: &DVector<f64>,
        s0: &DMatrix<f64>,
        f: usize,
        n_params: usize,
        want_jac: bool,
    ) -> Self {
        let d0 = m0.len();
        let mut m = DVector::zeros(f);
        let mut s = DMatrix::zeros(f, f);
        m.rows_mut(0, d0).copy_from(m0);
        s.view_mut((0, 0), (d0, d0)).copy_from(s0);
        let jac = want_jac.then(|| JointJac::new(f, d0, n_params));
        Joint { f, m, s, jac }
    }

    /// The Gaussian of entries `i`.
    pub fn marginal(&self, i: &[usize]) -> (DVector<f64>, DMatrix<f64>) {
        (
            DVector::from_fn(i.len(), |r, _| self.m[i[r]]),
            DMatrix::from_fn(i.len(), i.len(), |r, c| self.s[(i[r], i[c])]),
        )
    }

    /// Append block `b`, computed from entries `i`, as entries `k`; the entries before `k`
    /// (`0..k[0]`) get their cross covariances with it. `own_params`: the block's dm/dp etc. are
    /// the policy's own (its input does not depend on p within a step); otherwise p enters
    /// through the block's input only.
    pub fn fill_in(&mut self, i: &[usize], k: &[usize], b: &Moments, own_params: bool) {
        let sji = self.fill_values(i, k, b);
        if let Some(jac) = self.jac.as_mut() {
            jac.fill_in(self.f, i, k, b, own_params, &sji);
        }
    }

    /// The values part of [`Joint::fill_in`]: the block's moments and its cross covariances;
    /// returns S(j, i) before the block (j = `0..k[0]`), which its Jacobians need.
    pub fn fill_values(&mut self, i: &[usize], k: &[usize], b: &Moments) -> DMatrix<f64> {
        let j: Vec<usize> = (0..k[0]).collect();
        for (a, &ka) in k.iter().enumerate() {
            self.m[ka] = b.m[a];
            for (c, &kc) in k.iter().enumerate() {
                self.s[(ka, kc)] = b.s[(a, c)];
            }
        }
        let sji = DMatrix::from_fn(j.len(), i.len(), |r, c| self.s[(j[r], i[c])]);
        let q = &sji * &b.c; // |j| x |k|
        for (r, &jr) in j.iter().enumerate() {
            for (c, &kc) in k.iter().enumerate() {
                self.s[(jr, kc)] = q[(r, c)];
                self.s[(kc, jr)] = q[(r, c)];
            }
        }
        sji
    }
}

impl JointJac {
    /// The Jacobians of a joint of F entries whose first D0 are its input (identity there).
    pub fn new(f: usize, d0: usize, n_params: usize) -> Self {
        let mut mdm = DMatrix::zeros(f, d0);
        mdm.view_mut((0, 0), (d0, d0)).fill_with_identity();
        // d vec(S)/d vec(s0): identity on the input block, symmetric-split.
        let mut sds = DMatrix::zeros(f * f, d0 * d0);
        for a in 0..d0 {
            for b in 0..d0 {
                let row = a + b * f;
                sds[(row, a + b * d0)] += 0.5;
                sds[(row, b + a * d0)] += 0.5;
            }
        }
        JointJac {
            mdm,
            mds: DMatrix::zeros(f, d0 * d0),
            sdm: DMatrix::zeros(f * f, d0),
            sds,
            mdp: DMatrix::zeros(f, n_params),
            sdp: DMatrix::zeros(f * f, n_params),
        }
    }

    /// The Jacobians part of [`Joint::fill_in`] in a joint of `f` entries, given S(j, i)
    /// before the block (from [`Joint::fill_values`]).
    pub fn fill_in(
        &mut self,
        f: usize,
        i: &[usize],
        k: &[usize],
        b: &Moments,
        own_params: bool,
        sji: &DMatrix<f64>,
    ) {
        let j: Vec<usize> = (0..k[0]).collect();
        let ii = block_index(i, i, f);
        let kk = block_index(k, k, f);
        let ji = block_index(&j, i, f);
        let jk = block_index(&j, k, f);
        let kj: Vec<usize> = jk.iter().map(|&x| (x / f) + (x % f) * f).collect();
        let jac = self;
        let bj = b
            .jac
            .as_ref()
            .expect("block Jacobians are required when the joint has Jacobians");
        let (mdm_i, mds_i) = (rows(&jac.mdm, i), rows(&jac.mds, i));
        let (sdm_ii, sds_ii) = (rows(&jac.sdm, &ii), rows(&jac.sds, &ii));
        set_rows(&mut jac.mdm, k, &(&bj.dm_dm * &mdm_i + &bj.dm_ds * &sdm_ii));
        set_rows(&mut jac.mds, k, &(&bj.dm_dm * &mds_i + &bj.dm_ds * &sds_ii));
        set_rows(
            &mut jac.sdm,
            &kk,
            &(&bj.ds_dm * &mdm_i + &bj.ds_ds * &sdm_ii),
        );
        set_rows(
            &mut jac.sds,
            &kk,
            &(&bj.ds_dm * &mds_i + &bj.ds_ds * &sds_ii),
        );
        let dcdm = &bj.dc_dm * &mdm_i + &bj.dc_ds * &sdm_ii;
        let dcds = &bj.dc_dm * &mds_i + &bj.dc_ds * &sds_ii;
        // The P parameter columns in transposed layout (P x rows, [`wide`]), nalgebra's bits.
        let dcdp_t = if own_params {
            jac.mdp.as_mut_slice().fill(0.0);
            jac.sdp.as_mut_slice().fill(0.0);
            set_rows(&mut jac.mdp, k, &bj.dm_dp);
            set_rows(&mut jac.sdp, &kk, &bj.ds_dp);
            bj.dc_dp.transpose()
        } else {
            let (mdp_i_t, sdp_ii_t) = (rows_t(&jac.mdp, i), rows_t(&jac.sdp, &ii));
            // (a1 dM/dp_i + a2 dS/dp_ii)ᵀ
            let chain = |a1: &DMatrix<f64>, a2: &DMatrix<f64>| {
                let mut x = small::mul_t(a1, &mdp_i_t);
                let y = small::mul_t(a2, &sdp_ii_t);
                for (xe, ye) in x.as_mut_slice().iter_mut().zip(y.as_slice()) {
                    *xe += *ye;
                }
                x
            };
            set_rows_t(&mut jac.mdp, k, &chain(&bj.dm_dm, &bj.dm_ds));
            set_rows_t(&mut jac.sdp, &kk, &chain(&bj.ds_dm, &bj.ds_ds));
            chain(&bj.dc_dm, &bj.dc_ds)
        };
        // vec(q) = (I_k ⊗ S_ji) vec(C): dq = (I ⊗ S_ji) dC + (Cᵀ ⊗ I_j) d vec(S_ji), over the
        // Kronecker factors' non-zero terms ([`wide::dq_t`]). With the policy's own parameters
        // d vec(S_ji)/dp is zero (S_ji does not depend on p within a step).
        for (mat, dct, zero_ds) in [
            (&mut jac.sdm, &dcdm.transpose(), false),
            (&mut jac.sds, &dcds.transpose(), false),
            (&mut jac.sdp, &dcdp_t, own_params),
        ] {
            let dst = (!zero_ds).then(|| rows_t(mat, &ji));
            let vt = wide::dq_t(sji, &b.c, dct, dst.as_ref()).unwrap_or_else(|| {
                let ss = DMatrix::<f64>::identity(k.len(), k.len()).kronecker(sji);
                let cc =
                    b.c.transpose()
                        .kronecker(&DMatrix::<f64>::identity(j.len(), j.len()));
                (&ss * dct.transpose() + &cc * rows(mat, &ji)).transpose()
            });
            set_rows_t(mat, &jk, &vt);
            set_rows_t(mat, &kj, &vt);
        }
    }
}
