//! Concatenation of a controller block with the sine squash (pilco's `conCat(con, @gSat, …)`):
//! the unsquashed control v = con(x) is joined with x into a (D+E)-dimensional Gaussian
//! [x; v] (cross covariance s·C), then squashed by [`crate::squash::gsat`] to u ∈ [−u_max, u_max].
//! The chain rule runs through both steps, including the controller's parameters (the products
//! with the wide parameter Jacobians skip their structural zeros: [`crate::small`]).

use crate::layout::{sym_cols, vec_index};
use crate::moments::{Jacobians, Moments};
use crate::small;
use crate::squash::gsat;
use nalgebra::{DMatrix, DVector};

/// Squash the output of controller block `con` (computed at x ~ N(m, s), with Jacobians if
/// `want_jac`) into [−umax, umax]. `con.jac` must be present when `want_jac` is true.
pub fn concat_squash(
    con: &Moments,
    m: &DVector<f64>,
    s: &DMatrix<f64>,
    umax: &[f64],
    want_jac: bool,
) -> Moments {
    let d = m.len();
    let e = con.m.len();
    let f = d + e;
    let mut mj = DVector::zeros(f);
    let mut sj = DMatrix::zeros(f, f);
    mj.rows_mut(0, d).copy_from(m);
    mj.rows_mut(d, e).copy_from(&con.m);
    sj.view_mut((0, 0), (d, d)).copy_from(s);
    sj.view_mut((d, d), (e, e)).copy_from(&con.s);
    let q = s * &con.c;
    sj.view_mut((0, d), (d, e)).copy_from(&q);
    sj.view_mut((d, 0), (e, d)).copy_from(&q.transpose());
    let jidx: Vec<usize> = (d..f).collect();
    let sat = gsat(&mj, &sj, &jidx, umax, want_jac);
    // C = [I Q] R
    let mut iq = DMatrix::zeros(d, f);
    iq.view_mut((0, 0), (d, d)).fill_with_identity();
    iq.view_mut((0, d), (d, e)).copy_from(&con.c);
    let c = &iq * &sat.c;
    let jac = if want_jac {
        let cj = con
            .jac
            .as_ref()
            .expect("controller Jacobians are required when want_jac is true");
        let sa = sat.jac.as_ref().expect("gsat returns Jacobians when asked");
        let p = cj.dm_dp.ncols();
        // Jacobians of the joint (M, S) with respect to (m, s).
        let mut mdm = DMatrix::zeros(f, d);
        mdm.view_mut((0, 0), (d, d)).fill_with_identity();
        let mut mds = DMatrix::zeros(f, d * d);
        let mut sdm = DMatrix::zeros(f * f, d);
        let mut sds = mdm.kronecker(&mdm);
        for a in 0..e {
            mdm.row_mut(d + a).copy_from(&cj.dm_dm.row(a));
            mds.row_mut(d + a).copy_from(&cj.dm_ds.row(a));
            for b in 0..e {
                let (rj, rc) = (vec_index(d + a, d + b, f), vec_index(a, b, e));
                sdm.row_mut(rj).copy_from(&cj.ds_dm.row(rc));
                sds.row_mut(rj).copy_from(&cj.ds_ds.row(rc));
            }
        }
        // cross block q = s Q: dq = (I_E ⊗ s) dQ (+ (Qᵀ ⊗ I_D) ds)
        let ss = DMatrix::<f64>::identity(e, e).kronecker(s);
        let qq = con.c.transpose().kronecker(&DMatrix::<f64>::identity(d, d));
        let qdm = &ss * &cj.dc_dm;
        let qds = &ss * &cj.dc_ds + &qq;
        let qdp = small::mul(&ss, &cj.dc_dp);
        let mut sdp = DMatrix::zeros(f * f, p);
        let mut mdp = DMatrix::zeros(f, p);
        for a in 0..e {
            mdp.row_mut(d + a).copy_from(&cj.dm_dp.row(a));
            for b in 0..e {
                sdp.row_mut(vec_index(d + a, d + b, f))
                    .copy_from(&cj.ds_dp.row(vec_index(a, b, e)));
            }
        }
        for col in 0..e {
            for row in 0..d {
                let k = vec_index(row, col, d);
                for (ij, ji) in [(vec_index(row, d + col, f), vec_index(d + col, row, f))] {
                    sdm.row_mut(ij).copy_from(&qdm.row(k));
                    sdm.row_mut(ji).copy_from(&qdm.row(k));
                    sds.row_mut(ij).copy_from(&qds.row(k));
                    sds.row_mut(ji).copy_from(&qds.row(k));
                    sdp.row_mut(ij).copy_from(&qdp.row(k));
                    sdp.row_mut(ji).copy_from(&qdp.row(k));
                }
            }
        }
        let rdm = &sa.dc_dm * &mdm + &sa.dc_ds * &sdm;
        let rds = &sa.dc_dm * &mds + &sa.dc_ds * &sds;
        let rdp = small::mul(&sa.dc_dm, &mdp) + small::mul(&sa.dc_ds, &sdp);
        // C = [I Q] R: dC = (I_E ⊗ [I Q]) dR + (R(j,:)ᵀ ⊗ I_D) dQ
        let rr = sat
            .c
            .rows(d, e)
            .transpose()
            .kronecker(&DMatrix::<f64>::identity(d, d));
        let qq2 = DMatrix::<f64>::identity(e, e).kronecker(&iq);
        let mut j = Jacobians {
            dm_dm: &sa.dm_dm * &mdm + &sa.dm_ds * &sdm,
            dm_ds: &sa.dm_dm * &mds + &sa.dm_ds * &sds,
            ds_dm: &sa.ds_dm * &mdm + &sa.ds_ds * &sdm,
            ds_ds: &sa.ds_dm * &mds + &sa.ds_ds * &sds,
            dm_dp: small::mul(&sa.dm_dm, &mdp) + small::mul(&sa.dm_ds, &sdp),
            ds_dp: small::mul(&sa.ds_dm, &mdp) + small::mul(&sa.ds_ds, &sdp),
            dc_dm: &qq2 * rdm + &rr * &cj.dc_dm,
            dc_ds: &qq2 * rds + &rr * &cj.dc_ds,
            dc_dp: small::mul(&qq2, &rdp) + small::mul(&rr, &cj.dc_dp),
        };
        sym_cols(&mut j.dm_ds, d);
        sym_cols(&mut j.ds_ds, d);
        sym_cols(&mut j.dc_ds, d);
        Some(j)
    } else {
        None
    };
    Moments {
        m: sat.m,
        s: sat.s,
        c,
        jac,
    }
}
