//! The policy objective (pilco `value.m`): cascade the one-step predictions over the horizon
//! from x0 ~ N(m0, s0) and sum the discounted expected costs,
//! `J(p) = Σ_{t=1..H} γ^t E[c(x_t)]`, with dJ/dp by forward accumulation of the state
//! distribution's Jacobians: `dm_t/dp = dm/dm dm_{t-1}/dp + dm/ds ds_{t-1}/dp + dm/dp` (same for s).
//! The cost sees the augmented state (see [`Layout`]); its Jacobians are chained through the
//! augmentation back to the state. [`value_risk`] adds pilco's variance term (its loss
//! functions' `b`): `J = Σ γ^t (E[c(x_t)] + b √Var[c(x_t)])`, b > 0 averse to uncertain
//! predictions, b < 0 seeking them.

use super::layout::Layout;
use super::models::{CostModel, DynamicsModel, PolicyModel};
use super::propagate::propagate;
use anyhow::Result;
use pilco_gauss::{DMatrix, DVector};

/// The expected cost of x ~ N(m, s), its variance, dE/dm (1 x D), dE/ds (1 x D²), and
/// dVar/dm, dVar/ds (same shapes).
pub struct CostAt {
    pub mean: f64,
    pub var: f64,
    pub grad: Option<(DMatrix<f64>, DMatrix<f64>)>,
    pub var_grad: Option<(DMatrix<f64>, DMatrix<f64>)>,
}

/// The cost's moments for the state x ~ N(m, s): on the augmented state when the layout has
/// angles (Jacobians chained through the augmentation), on x itself otherwise.
pub fn cost_at(
    cost: &mut dyn CostModel,
    layout: &Layout,
    m: &DVector<f64>,
    s: &DMatrix<f64>,
    want_jac: bool,
) -> Result<CostAt> {
    if layout.angles.is_empty() {
        let c = cost.expected(m, s, want_jac)?;
        let (grad, var_grad) = match c.jac {
            Some(j) => (Some((j.dm_dm, j.dm_ds)), Some((j.ds_dm, j.ds_ds))),
            None => (None, None),
        };
        return Ok(CostAt {
            mean: c.m[0],
            var: c.s[(0, 0)],
            grad,
            var_grad,
        });
    }
    let aug = layout.augment_gaussian(m, s, want_jac);
    let c = cost.expected(&aug.m, &aug.s, want_jac)?;
    let (grad, var_grad) = match (c.jac, aug.jac) {
        (Some(cj), Some([mdm, mds, sdm, sds])) => (
            Some((
                &cj.dm_dm * &mdm + &cj.dm_ds * &sdm,
                &cj.dm_dm * &mds + &cj.dm_ds * &sds,
            )),
            Some((
                &cj.ds_dm * &mdm + &cj.ds_ds * &sdm,
                &cj.ds_dm * &mds + &cj.ds_ds * &sds,
            )),
        ),
        _ => (None, None),
    };
    Ok(CostAt {
        mean: c.m[0],
        var: c.s[(0, 0)],
        grad,
        var_grad,
    })
}

/// The predicted trajectory and cost.
#[derive(Clone, Debug)]
pub struct Prediction {
    /// J = Σ_{t=1..H} γ^t E[c(x_t)].
    pub j: f64,
    /// dJ/dp (P), when asked.
    pub djdp: Option<Vec<f64>>,
    /// State means, covariances (t = 0..H, t = 0 is x0), expected cost and its variance
    /// (undiscounted) per step, control means and variances (t = 0..H-1).
    pub means: Vec<DVector<f64>>,
    pub covs: Vec<DMatrix<f64>>,
    pub cost_mean: Vec<f64>,
    pub cost_var: Vec<f64>,
    pub u_mean: Vec<DVector<f64>>,
    pub u_cov: Vec<DMatrix<f64>>,
}

/// Evaluate J (and dJ/dp when `want_grad`).
#[allow(clippy::too_many_arguments)]
pub fn value(
    p: &[f64],
    m0: &DVector<f64>,
    s0: &DMatrix<f64>,
    layout: &Layout,
    dynamics: &dyn DynamicsModel,
    policy: &mut dyn PolicyModel,
    cost: &mut dyn CostModel,
    horizon: usize,
    gamma: f64,
    want_grad: bool,
) -> Result<Prediction> {
    value_risk(
        p, m0, s0, layout, dynamics, policy, cost, horizon, gamma, 0.0, want_grad,
    )
}

/// The variance term `b √v` of one step and its derivative with respect to v (0 where v <= 0:
/// a numerically negative variance counts as none).
fn risk_term(b: f64, v: f64) -> (f64, f64) {
    if b == 0.0 || v <= 0.0 {
        return (0.0, 0.0);
    }
    let r = v.sqrt();
    (b * r, b / (2.0 * r))
}

/// Evaluate `J = Σ_{t=1..H} γ^t (E[c(x_t)] + risk · √Var[c(x_t)])` (and dJ/dp when
/// `want_grad`); `risk = 0` is [`value`].
#[allow(clippy::too_many_arguments)]
pub fn value_risk(
    p: &[f64],
    m0: &DVector<f64>,
    s0: &DMatrix<f64>,
    layout: &Layout,
    dynamics: &dyn DynamicsModel,
    policy: &mut dyn PolicyModel,
    cost: &mut dyn CostModel,
    horizon: usize,
    gamma: f64,
    risk: f64,
    want_grad: bool,
) -> Result<Prediction> {
    let d = m0.len();
    let np = p.len();
    let (mut m, mut s) = (m0.clone(), s0.clone());
    let mut dmdp = DMatrix::zeros(d, np);
    let mut dsdp = DMatrix::zeros(d * d, np);
    let mut grad = vec![0.0; np];
    let c0 = cost_at(cost, layout, &m, &s, false)?;
    let mut out = Prediction {
        j: 0.0,
        djdp: None,
        means: vec![m.clone()],
        covs: vec![s.clone()],
        cost_mean: vec![c0.mean],
        cost_var: vec![c0.var],
        u_mean: Vec::with_capacity(horizon),
        u_cov: Vec::with_capacity(horizon),
    };
    let mut disc = 1.0;
    for _ in 0..horizon {
        let step = propagate(&m, &s, layout, dynamics, policy, p, want_grad)?;
        disc *= gamma;
        let c = cost_at(cost, layout, &step.m, &step.s, want_grad)?;
        let (rv, drv) = risk_term(risk, c.var);
        out.j += disc * (c.mean + rv);
        if let Some(sj) = &step.jac {
            let new_dmdp = &sj.dm_dm * &dmdp + &sj.dm_ds * &dsdp + &sj.dm_dp;
            let new_dsdp = &sj.ds_dm * &dmdp + &sj.ds_ds * &dsdp + &sj.ds_dp;
            let (dedm, deds) = c.grad.as_ref().expect("cost Jacobians were asked for");
            let mut g = dedm * &new_dmdp + deds * &new_dsdp;
            if drv != 0.0 {
                let (dvdm, dvds) = c.var_grad.as_ref().expect("cost Jacobians were asked for");
                g += (dvdm * &new_dmdp + dvds * &new_dsdp) * drv;
            }
            let g = g * disc;
            for (gi, v) in grad.iter_mut().zip(g.iter()) {
                *gi += v;
            }
            dmdp = new_dmdp;
            dsdp = new_dsdp;
        }
        out.u_mean.push(step.u_mean);
        out.u_cov.push(step.u_cov);
        out.cost_mean.push(c.mean);
        out.cost_var.push(c.var);
        m = step.m;
        s = step.s;
        out.means.push(m.clone());
        out.covs.push(s.clone());
    }
    if want_grad {
        out.djdp = Some(grad);
    }
    Ok(out)
}
