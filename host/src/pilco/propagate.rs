//! One step of the long-term prediction (pilco `propagated.m`): x ~ N(m, s) → u = π(x) →
//! Δ = f(x, u) → x' = x + Δ, with the joint covariance filled in and the Jacobians of
//! (m', s') with respect to (m, s) and the policy parameters p.
//!
//! Joint vector [x (D); u (U); Δ (D)]. Shapes: `dm_dm` D x D, `ds_dm` D² x D, `dm_ds` D x D²,
//! `ds_ds` D² x D², `dm_dp` D x P, `ds_dp` D² x P; covariance rows and columns symmetric-split.

use super::joint::Joint;
use super::models::{Dynamics, PolicyModel};
use anyhow::{Result, ensure};
use pilco_gauss::layout::{sym_cols, sym_rows};
use pilco_gauss::{DMatrix, DVector};

/// Local Jacobians of one step.
#[derive(Clone, Debug)]
pub struct StepJac {
    pub dm_dm: DMatrix<f64>,
    pub ds_dm: DMatrix<f64>,
    pub dm_ds: DMatrix<f64>,
    pub ds_ds: DMatrix<f64>,
    pub dm_dp: DMatrix<f64>,
    pub ds_dp: DMatrix<f64>,
}

/// The predicted next state, the control's moments on the way, and the Jacobians if asked.
pub struct Step {
    pub m: DVector<f64>,
    pub s: DMatrix<f64>,
    /// Mean and variance of the control in this step.
    pub u_mean: DVector<f64>,
    pub u_cov: DMatrix<f64>,
    pub jac: Option<StepJac>,
}

/// `s` itself if it is positive semi-definite, else with its negative eigenvalues set to 0.
/// Long predictions accumulate rounding in tiny variances; a covariance that is not PSD
/// would make the next step's moments meaningless. (The Jacobians treat the repair as the
/// identity: it only changes values at rounding level.)
pub fn repair_psd(s: &DMatrix<f64>) -> std::borrow::Cow<'_, DMatrix<f64>> {
    let d = s.nrows();
    if s.clone().cholesky().is_some() {
        return std::borrow::Cow::Borrowed(s);
    }
    let eig = s.clone().symmetric_eigen();
    if eig.eigenvalues.iter().all(|v| *v >= 0.0) {
        return std::borrow::Cow::Borrowed(s);
    }
    let lam = eig.eigenvalues.map(|v| v.max(0.0));
    let mut r = &eig.eigenvectors * DMatrix::from_diagonal(&lam) * eig.eigenvectors.transpose();
    for i in 0..d {
        for j in 0..i {
            let v = 0.5 * (r[(i, j)] + r[(j, i)]);
            r[(i, j)] = v;
            r[(j, i)] = v;
        }
    }
    std::borrow::Cow::Owned(r)
}

pub fn propagate(
    m: &DVector<f64>,
    s: &DMatrix<f64>,
    dynamics: &Dynamics,
    policy: &mut dyn PolicyModel,
    p: &[f64],
    want_jac: bool,
) -> Result<Step> {
    let s = &*repair_psd(s);
    let d = m.len();
    let np = policy.n_params();
    ensure!(
        p.len() == np,
        "policy parameters have length {}, the policy expects {np}",
        p.len()
    );
    let pol = policy.moments(p, m, s, want_jac)?;
    let u = pol.m.len();
    ensure!(
        dynamics.gp.d() == d + u,
        "the dynamics GP takes {} inputs, but state + control is {}",
        dynamics.gp.d(),
        d + u
    );
    ensure!(
        dynamics.gp.e() == d,
        "the dynamics GP predicts {} outputs, the state has {d}",
        dynamics.gp.e()
    );
    let f = 2 * d + u;
    let mut joint = Joint::new(m, s, f, np, want_jac);
    let xi: Vec<usize> = (0..d).collect();
    let ui: Vec<usize> = (d..d + u).collect();
    joint.fill_in(&xi, &ui, &pol, true);
    let xu: Vec<usize> = (0..d + u).collect();
    let di: Vec<usize> = (d + u..f).collect();
    let (mxu, sxu) = joint.marginal(&xu);
    let delta = dynamics.moments(&mxu, &sxu, want_jac)?;
    joint.fill_in(&xu, &di, &delta, false);
    // x' = x + Δ: entry a of x' is joint entries a and d+u+a.
    let pick = |a: usize| [a, d + u + a];
    let m_next = DVector::from_fn(d, |a, _| joint.m[a] + joint.m[d + u + a]);
    let mut s_next = DMatrix::zeros(d, d);
    for a in 0..d {
        for b in 0..d {
            s_next[(a, b)] = pick(a)
                .iter()
                .flat_map(|&x| pick(b).map(|y| joint.s[(x, y)]))
                .sum();
        }
    }
    let s_next = (&s_next + s_next.transpose()) * 0.5;
    let s_next = repair_psd(&s_next).into_owned();
    let jac = joint.jac.as_ref().map(|jj| {
        let mrow = |mat: &DMatrix<f64>, a: usize| mat.row(a) + mat.row(d + u + a);
        let srow = |mat: &DMatrix<f64>, a: usize, b: usize| {
            let mut r = mat.row(0) * 0.0;
            for x in pick(a) {
                for y in pick(b) {
                    r += mat.row(x + y * f);
                }
            }
            r
        };
        let build_m = |mat: &DMatrix<f64>| {
            let mut out = DMatrix::zeros(d, mat.ncols());
            for a in 0..d {
                out.row_mut(a).copy_from(&mrow(mat, a));
            }
            out
        };
        let build_s = |mat: &DMatrix<f64>| {
            let mut out = DMatrix::zeros(d * d, mat.ncols());
            for b in 0..d {
                for a in 0..d {
                    out.row_mut(a + b * d).copy_from(&srow(mat, a, b));
                }
            }
            sym_rows(&mut out, d);
            out
        };
        let mut sj = StepJac {
            dm_dm: build_m(&jj.mdm),
            dm_ds: build_m(&jj.mds),
            dm_dp: build_m(&jj.mdp),
            ds_dm: build_s(&jj.sdm),
            ds_ds: build_s(&jj.sds),
            ds_dp: build_s(&jj.sdp),
        };
        sym_cols(&mut sj.dm_ds, d);
        sym_cols(&mut sj.ds_ds, d);
        sj
    });
    Ok(Step {
        m: m_next,
        s: s_next,
        u_mean: pol.m.clone(),
        u_cov: pol.s.clone(),
        jac,
    })
}
