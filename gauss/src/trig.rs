//! Trigonometric augmentation of angles (pilco's `gTrig`): for x ~ N(m, v) (D) and angle indices
//! `idx` (I of them), the moments of y = [e_1 sin x_{i_1}, e_1 cos x_{i_1}, …, e_I sin x_{i_I},
//! e_I cos x_{i_I}] (E = 2I, a sin/cos pair per angle), exact: M (2I), S (2I x 2I),
//! C = inv(v) cov[x, y] (D x 2I) and the Jacobians with respect to m and v (no parameters).
//!
//! Every output is `e_a sin(x_{k_a} + φ_a)` with φ = 0 (sin) or π/2 (cos), so one formula holds
//! for all pairs a, b (pilco's U1..U4 are its cases): with lq = −(v_aa + v_bb)/2, q = e^lq,
//! A = e^{lq + v_ab} − q, B = e^{lq − v_ab} − q, Δ = m_a + φ_a − m_b − φ_b, Σ = m_a + φ_a + m_b + φ_b,
//!
//! * M_a = e_a e^{−v_aa/2} sin(m_a + φ_a),
//! * S_ab = e_a e_b (A cos Δ − B cos Σ) / 2,
//! * C[k_a, a] = e_a e^{−v_aa/2} cos(m_a + φ_a) (zero elsewhere).
//!
//! The Jacobians take the partial derivatives per slot (m_a, m_b; v_aa, v_bb, v_ab) and add them
//! into the entries the slots read, so entries shared by two outputs (the sin and cos of one
//! angle) get the total derivative; covariance derivatives are symmetric-split.

use crate::layout::vec_index;
use crate::math;
use crate::moments::{Jacobians, Moments};
use nalgebra::{DMatrix, DVector};
use std::f64::consts::FRAC_PI_2;

/// Moments of the (sin, cos) pairs of entries `idx` of x ~ N(m, v), scaled by `e` (one per
/// angle; pilco's default is 1).
pub fn gtrig(
    m: &DVector<f64>,
    v: &DMatrix<f64>,
    idx: &[usize],
    e: &[f64],
    want_jac: bool,
) -> Moments {
    let d = m.len();
    let n = 2 * idx.len();
    // output a reads entry k[a] with phase ph[a] and scale sc[a]
    let k: Vec<usize> = idx.iter().flat_map(|&i| [i, i]).collect();
    let ph: Vec<f64> = idx.iter().flat_map(|_| [0.0, FRAC_PI_2]).collect();
    let sc: Vec<f64> = e.iter().flat_map(|&x| [x, x]).collect();
    let va = |a: usize, b: usize| v[(k[a], k[b])];
    let mean = DVector::from_fn(n, |a, _| {
        sc[a] * math::exp(-va(a, a) / 2.0) * math::sin(m[k[a]] + ph[a])
    });
    let mut c = DMatrix::zeros(d, n);
    for a in 0..n {
        c[(k[a], a)] = sc[a] * math::exp(-va(a, a) / 2.0) * math::cos(m[k[a]] + ph[a]);
    }
    // per pair: A, B, the two angles and their partials
    struct Pair {
        ea: f64,
        eb: f64,
        a_: f64,
        b_: f64,
        delta: f64,
        sigma: f64,
    }
    let pair = |a: usize, b: usize| {
        let lq = -(va(a, a) + va(b, b)) / 2.0;
        let q = math::exp(lq);
        let ea = math::exp(lq + va(a, b));
        let eb = math::exp(lq - va(a, b));
        Pair {
            ea,
            eb,
            a_: ea - q,
            b_: eb - q,
            delta: m[k[a]] + ph[a] - m[k[b]] - ph[b],
            sigma: m[k[a]] + ph[a] + m[k[b]] + ph[b],
        }
    };
    let cov = DMatrix::from_fn(n, n, |a, b| {
        let p = pair(a, b);
        sc[a] * sc[b] * (p.a_ * math::cos(p.delta) - p.b_ * math::cos(p.sigma)) / 2.0
    });
    let jac = want_jac.then(|| {
        let mut j = Jacobians::zeros(d, n, 0);
        j.dm_dm = c.transpose();
        for a in 0..n {
            let ka = k[a];
            // M_a: ∂/∂v_aa = −M_a/2; C[k_a, a]: ∂/∂m = −M_a, ∂/∂v_aa = −C/2
            j.dm_ds[(a, vec_index(ka, ka, d))] += -mean[a] / 2.0;
            let crow = vec_index(ka, a, d);
            j.dc_dm[(crow, ka)] += -mean[a];
            j.dc_ds[(crow, vec_index(ka, ka, d))] += -c[(ka, a)] / 2.0;
            for b in 0..n {
                let kb = k[b];
                let p = pair(a, b);
                let f = sc[a] * sc[b] / 2.0;
                let row = vec_index(a, b, n);
                // ∂S/∂m_a and ∂S/∂m_b
                let (sd, ss) = (math::sin(p.delta), math::sin(p.sigma));
                j.ds_dm[(row, ka)] += f * (-p.a_ * sd + p.b_ * ss);
                j.ds_dm[(row, kb)] += f * (p.a_ * sd + p.b_ * ss);
                // ∂S/∂v_aa = ∂S/∂v_bb = −S/2 (A and B both scale with q); ∂S/∂v_ab below
                j.ds_ds[(row, vec_index(ka, ka, d))] += -cov[(a, b)] / 2.0;
                j.ds_ds[(row, vec_index(kb, kb, d))] += -cov[(a, b)] / 2.0;
                let cross = f * (p.ea * math::cos(p.delta) + p.eb * math::cos(p.sigma));
                j.ds_ds[(row, vec_index(ka, kb, d))] += cross / 2.0;
                j.ds_ds[(row, vec_index(kb, ka, d))] += cross / 2.0;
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

/// The augmentation of a known state: x followed by (sin, cos) of each entry in `idx`.
pub fn augment(x: &[f64], idx: &[usize]) -> Vec<f64> {
    let mut out = x.to_vec();
    for &i in idx {
        out.push(math::sin(x[i]));
        out.push(math::cos(x[i]));
    }
    out
}
