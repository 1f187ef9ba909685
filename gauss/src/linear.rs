//! A linear (affine) block `y = W x + b` (pilco conlin), exact for Gaussian x.
//! Parameters in pilco's order: p = [b (E); vec(W) (E x D, column-major)].

use crate::layout::{sym_cols, vec_index};
use crate::moments::{Jacobians, Moments};
use nalgebra::{DMatrix, DVector};

/// Moments of `W x + b` for x ~ N(m, s); W is E x D, b length E.
pub fn linear(
    w: &DMatrix<f64>,
    b: &DVector<f64>,
    m: &DVector<f64>,
    s: &DMatrix<f64>,
    want_jac: bool,
) -> Moments {
    let (e, d) = w.shape();
    let mean = w * m + b;
    let cov = crate::layout::symmetrize(&(w * s * w.transpose()));
    let c = w.transpose();
    let jac = want_jac.then(|| {
        let p = e + e * d;
        let mut j = Jacobians::zeros(d, e, p);
        j.dm_dm = w.clone();
        j.ds_ds = w.kronecker(w);
        sym_cols(&mut j.ds_ds, d);
        let ws = w * s; // E x D
        for a in 0..e {
            j.dm_dp[(a, a)] = 1.0;
            for k in 0..d {
                let col = e + vec_index(a, k, e);
                j.dm_dp[(a, col)] = m[k];
                // dS_xy/dW_ak = δ_xa (W s)_yk + δ_ya (W s)_xk
                for y in 0..e {
                    j.ds_dp[(vec_index(a, y, e), col)] += ws[(y, k)];
                    j.ds_dp[(vec_index(y, a, e), col)] += ws[(y, k)];
                }
                // C = Wᵀ: C_ka = W_ak
                j.dc_dp[(vec_index(k, a, d), col)] = 1.0;
            }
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
