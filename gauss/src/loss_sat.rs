//! The saturating cost `c(x) = 1 − exp(−(x−z)ᵀ W (x−z)/2)` and its moments under
//! x ~ N(m, s) (pilco lossSat), in the block contract: M = E[c] (1), S = Var[c] (1 x 1),
//! C = inv(s) cov[x, c] (D x 1). With `W = I/σ_c²` this is the study's
//! `1 − exp(−|x − x_target|² / (2σ_c²))`.

use crate::layout::{sym_cols, vec_index};
use crate::math;
use crate::moments::{Jacobians, Moments};
use nalgebra::{DMatrix, DVector};

/// Expected saturating cost with target `z` (D) and weight `w` (D x D, symmetric PSD).
pub fn loss_sat(
    m: &DVector<f64>,
    s: &DMatrix<f64>,
    z: &DVector<f64>,
    w: &DMatrix<f64>,
    want_jac: bool,
) -> Moments {
    let d = m.len();
    let eye = DMatrix::<f64>::identity(d, d);
    let sw = s * w;
    let ispw = w
        * (&eye + &sw)
            .try_inverse()
            .unwrap_or_else(|| DMatrix::identity(d, d));
    let dz = m - z;
    let det1 = (&eye + &sw).determinant();
    // L in [-1, 0] as in lossSat, shifted to [0, 1] at the end.
    let l = -math::exp(-(dz.dot(&(&ispw * &dz))) / 2.0) / det1.sqrt();
    let i2spw = w
        * (&eye + &sw * 2.0)
            .try_inverse()
            .unwrap_or_else(|| DMatrix::identity(d, d));
    let det2 = (&eye + &sw * 2.0).determinant();
    let r2 = math::exp(-(dz.dot(&(&i2spw * &dz)))) / det2.sqrt();
    let mut var = r2 - l * l;
    if var < 1e-12 {
        var = 0.0;
    }
    let t = w * z - &ispw * (&sw * z + m);
    let c = &t * l;
    let jac = want_jac.then(|| {
        let mut j = Jacobians::zeros(d, 1, 0);
        let dldm = (&ispw * &dz).transpose() * (-l); // 1 x D
        let dlds = (&ispw * &dz * dz.transpose() - &eye) * &ispw * (l / 2.0); // D x D
        let dsdm = (&i2spw * &dz).transpose() * (-2.0 * r2) - &dldm * (2.0 * l);
        let dsds = (&i2spw * &dz * dz.transpose() * 2.0 - &eye) * &i2spw * r2 - &dlds * (2.0 * l);
        let dcdm = &t * &dldm - &ispw * l;
        for k in 0..d {
            j.dm_dm[(0, k)] = dldm[(0, k)];
            j.ds_dm[(0, k)] = if var == 0.0 { 0.0 } else { dsdm[(0, k)] };
            for a in 0..d {
                j.dc_dm[(a, k)] = dcdm[(a, k)];
            }
            for q in 0..d {
                let col = vec_index(k, q, d);
                j.dm_ds[(0, col)] = dlds[(k, q)];
                j.ds_ds[(0, col)] = if var == 0.0 { 0.0 } else { dsds[(k, q)] };
                // dC_a/ds_kq = t_a dL/ds_kq − L (iSpW_ak t_q + iSpW_aq t_k)/2
                for a in 0..d {
                    j.dc_ds[(a, col)] =
                        t[a] * dlds[(k, q)] - l * (ispw[(a, k)] * t[q] + ispw[(a, q)] * t[k]) / 2.0;
                }
            }
        }
        sym_cols(&mut j.dm_ds, d);
        sym_cols(&mut j.ds_ds, d);
        sym_cols(&mut j.dc_ds, d);
        j
    });
    Moments {
        m: DVector::from_element(1, 1.0 + l),
        s: DMatrix::from_element(1, 1, var),
        c: DMatrix::from_column_slice(d, 1, c.as_slice()),
        jac,
    }
}

/// The cost of one state.
pub fn cost_sat(x: &DVector<f64>, z: &DVector<f64>, w: &DMatrix<f64>) -> f64 {
    let dz = x - z;
    1.0 - math::exp(-(dz.dot(&(w * &dz))) / 2.0)
}
