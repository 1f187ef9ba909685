//! Concatenation of a controller block with the sine squash (pilco's `conCat(con, @gSat, …)`):
//! the unsquashed control v = con(x) is joined with x into a (D+E)-dimensional Gaussian
//! [x; v] (cross covariance s·C), then squashed by [`crate::squash::gsat`] to u ∈ [−u_max, u_max].
//! The chain rule runs through both steps, including the controller's parameters (the products
//! with the wide parameter Jacobians skip their structural zeros: [`crate::bits::small`]).

use crate::bits::portable::mul;
use crate::bits::small;
use crate::layout::{column as col, sym_cols, vec_index};
use crate::moments::{Jacobians, Moments};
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
    let q = mul(s, &con.c);
    sj.view_mut((0, d), (d, e)).copy_from(&q);
    sj.view_mut((d, 0), (e, d)).copy_from(&q.transpose());
    let jidx: Vec<usize> = (d..f).collect();
    let sat = gsat(&mj, &sj, &jidx, umax, want_jac);
    // C = [I Q] R
    let mut iq = DMatrix::zeros(d, f);
    iq.view_mut((0, 0), (d, d)).fill_with_identity();
    iq.view_mut((0, d), (d, e)).copy_from(&con.c);
    let c = mul(&iq, &sat.c);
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
        let qdm = mul(&ss, &cj.dc_dm);
        let qds = mul(&ss, &cj.dc_ds) + &qq;
        // The wide (parameter) Jacobians run transposed (P x rows): each row is a contiguous
        // column, and the joint's rows are the controller's, q's or zero, so the joint's
        // (f + f²) x P stack is never built. The same sums as the untransposed products.
        let (mpt, spt, cpt) = (
            cj.dm_dp.transpose(),
            cj.ds_dp.transpose(),
            cj.dc_dp.transpose(),
        );
        let cp_rows: Vec<Option<&[f64]>> = (0..d * e).map(|k| Some(col(&cpt, k))).collect();
        let qdp_t = small::mul_rows(&ss, &cp_rows, p);
        let mdp_rows: Vec<Option<&[f64]>> =
            (0..f).map(|r| (r >= d).then(|| col(&mpt, r - d))).collect();
        let mut sdp_rows: Vec<Option<&[f64]>> = vec![None; f * f];
        for a in 0..e {
            for b in 0..e {
                sdp_rows[vec_index(d + a, d + b, f)] = Some(col(&spt, vec_index(a, b, e)));
            }
        }
        for col_e in 0..e {
            for row in 0..d {
                let k = vec_index(row, col_e, d);
                let (ij, ji) = (vec_index(row, d + col_e, f), vec_index(d + col_e, row, f));
                sdm.row_mut(ij).copy_from(&qdm.row(k));
                sdm.row_mut(ji).copy_from(&qdm.row(k));
                sds.row_mut(ij).copy_from(&qds.row(k));
                sds.row_mut(ji).copy_from(&qds.row(k));
                sdp_rows[ij] = Some(col(&qdp_t, k));
                sdp_rows[ji] = Some(col(&qdp_t, k));
            }
        }
        // A dR (transposed) from the joint's rows: A_m dM + A_s dS
        let chain = |am: &DMatrix<f64>, as_: &DMatrix<f64>| {
            small::mul_rows(am, &mdp_rows, p) + small::mul_rows(as_, &sdp_rows, p)
        };
        let rdm = mul(&sa.dc_dm, &mdm) + mul(&sa.dc_ds, &sdm);
        let rds = mul(&sa.dc_dm, &mds) + mul(&sa.dc_ds, &sds);
        let rdp_t = chain(&sa.dc_dm, &sa.dc_ds);
        // C = [I Q] R: dC = (I_E ⊗ [I Q]) dR + (R(j,:)ᵀ ⊗ I_D) dQ
        let rr = sat
            .c
            .rows(d, e)
            .transpose()
            .kronecker(&DMatrix::<f64>::identity(d, d));
        let qq2 = DMatrix::<f64>::identity(e, e).kronecker(&iq);
        let rdp_rows: Vec<Option<&[f64]>> =
            (0..rdp_t.ncols()).map(|k| Some(col(&rdp_t, k))).collect();
        let dc_dp_t = small::mul_rows(&qq2, &rdp_rows, p) + small::mul_rows(&rr, &cp_rows, p);
        let mut j = Jacobians {
            dm_dm: mul(&sa.dm_dm, &mdm) + mul(&sa.dm_ds, &sdm),
            dm_ds: mul(&sa.dm_dm, &mds) + mul(&sa.dm_ds, &sds),
            ds_dm: mul(&sa.ds_dm, &mdm) + mul(&sa.ds_ds, &sdm),
            ds_ds: mul(&sa.ds_dm, &mds) + mul(&sa.ds_ds, &sds),
            dm_dp: chain(&sa.dm_dm, &sa.dm_ds).transpose(),
            ds_dp: chain(&sa.ds_dm, &sa.ds_ds).transpose(),
            dc_dm: mul(&qq2, &rdm) + mul(&rr, &cj.dc_dm),
            dc_ds: mul(&qq2, &rds) + mul(&rr, &cj.dc_ds),
            dc_dp: dc_dp_t.transpose(),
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
