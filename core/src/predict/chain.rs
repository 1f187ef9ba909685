//! The running parts of a prediction (pilco `value.m`'s loop): the trajectory of moments
//! ([`Trajectory`]) and the discounted cost with its chain rule ([`Chain`]), on whichever thread
//! runs them.

use super::cost_at::{CostAt, cost_at};
use super::layout::Layout;
use super::limits::{Penalty, violations};
use super::models::CostModel;
use super::propagate::{Step, StepJac, StepRecord};
use anyhow::Result;
use pilco_gauss::{DMatrix, DVector};

/// A step's record and moments, on their way to the chain rule (from the moments' thread to
/// the chain rule's, in the pipelined schedules).
pub(super) type Message = (StepRecord, DVector<f64>, DMatrix<f64>);

/// The predicted state moments (t = 0..) and control moments (t = 0..) so far.
pub(super) struct Trajectory {
    pub(super) means: Vec<DVector<f64>>,
    pub(super) covs: Vec<DMatrix<f64>>,
    pub(super) u_mean: Vec<DVector<f64>>,
    pub(super) u_cov: Vec<DMatrix<f64>>,
}

impl Trajectory {
    /// From x0 ~ N(m0, s0), room for `horizon` steps.
    pub(super) fn new(m0: &DVector<f64>, s0: &DMatrix<f64>, horizon: usize) -> Self {
        let mut means = Vec::with_capacity(horizon + 1);
        let mut covs = Vec::with_capacity(horizon + 1);
        means.push(m0.clone());
        covs.push(s0.clone());
        Trajectory {
            means,
            covs,
            u_mean: Vec::with_capacity(horizon),
            u_cov: Vec::with_capacity(horizon),
        }
    }

    /// The last state's mean and covariance.
    pub(super) fn state(&self) -> (&DVector<f64>, &DMatrix<f64>) {
        let last = "a trajectory starts with x0";
        (
            self.means.last().expect(last),
            self.covs.last().expect(last),
        )
    }

    /// Append one step's state and control moments.
    pub(super) fn push(&mut self, step: Step) {
        self.u_mean.push(step.u_mean);
        self.u_cov.push(step.u_cov);
        self.means.push(step.m);
        self.covs.push(step.s);
    }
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

/// The running sums along the prediction: J, dJ/dp and the state's parameter Jacobians.
pub(super) struct Chain {
    pub(super) risk: f64,
    pub(super) gamma: f64,
    pub(super) disc: f64,
    pub(super) j: f64,
    pub(super) grad: Vec<f64>,
    pub(super) dmdp: DMatrix<f64>,
    pub(super) dsdp: DMatrix<f64>,
    pub(super) cost_mean: Vec<f64>,
    pub(super) cost_var: Vec<f64>,
    /// The constraint term (None: no limits; J and dJ/dp are then exactly pilco's).
    pub(super) penalty: Option<Penalty>,
    /// Per step t = 1.. and limit the predicted probability of leaving it (with a penalty).
    pub(super) violation: Vec<Vec<f64>>,
    /// Σ_ℓ Σ_t ψ(p_tℓ − δ_ℓ): what the penalty adds to the searched objective (not to `j`).
    pub(super) penalty_value: f64,
}

impl Chain {
    pub(super) fn new(
        d: usize,
        np: usize,
        risk: f64,
        gamma: f64,
        c0: &CostAt,
        horizon: usize,
        penalty: Option<Penalty>,
    ) -> Self {
        let mut cost_mean = Vec::with_capacity(horizon + 1);
        let mut cost_var = Vec::with_capacity(horizon + 1);
        cost_mean.push(c0.mean);
        cost_var.push(c0.var);
        Chain {
            risk,
            gamma,
            disc: 1.0,
            j: 0.0,
            grad: vec![0.0; np],
            dmdp: DMatrix::zeros(d, np),
            dsdp: DMatrix::zeros(d * d, np),
            cost_mean,
            cost_var,
            penalty,
            violation: Vec::with_capacity(horizon),
            penalty_value: 0.0,
        }
    }

    /// Add step t's discounted cost at x_t ~ N(m, s) and, given the step's Jacobians, its
    /// share of dJ/dp.
    pub(super) fn step(
        &mut self,
        cost: &mut dyn CostModel,
        layout: &Layout,
        m: &DVector<f64>,
        s: &DMatrix<f64>,
        jac: Option<&StepJac>,
    ) -> Result<()> {
        self.disc *= self.gamma;
        let disc = self.disc;
        let c = cost_at(cost, layout, m, s, jac.is_some())?;
        let (rv, drv) = risk_term(self.risk, c.var);
        self.j += disc * (c.mean + rv);
        // the limits: p_tℓ and ψ(p_tℓ − δ_ℓ), undiscounted (a limit holds at every step)
        let limit = self.penalty.as_ref().map(|pen| {
            let t = self.violation.len() + 1;
            let v = violations(&pen.limits, &pen.extra_var, m.as_slice(), s);
            let terms: Vec<(f64, f64)> = v
                .iter()
                .enumerate()
                .map(|(l, (p, ..))| pen.term(l, t, *p))
                .collect();
            (v, terms)
        });
        if let Some((v, terms)) = &limit {
            self.violation.push(v.iter().map(|x| x.0).collect());
            self.penalty_value += terms.iter().map(|x| x.0).sum::<f64>();
        }
        if let Some(sj) = jac {
            let new_dmdp = &sj.dm_dm * &self.dmdp + &sj.dm_ds * &self.dsdp + &sj.dm_dp;
            let new_dsdp = &sj.ds_dm * &self.dmdp + &sj.ds_ds * &self.dsdp + &sj.ds_dp;
            let (dedm, deds) = c.grad.as_ref().expect("cost Jacobians were asked for");
            let mut g = dedm * &new_dmdp + deds * &new_dsdp;
            if drv != 0.0 {
                let (dvdm, dvds) = c.var_grad.as_ref().expect("cost Jacobians were asked for");
                g += (dvdm * &new_dmdp + dvds * &new_dsdp) * drv;
            }
            let g = g * disc;
            for (gi, v) in self.grad.iter_mut().zip(g.iter()) {
                *gi += v;
            }
            if let (Some((v, terms)), Some(pen)) = (&limit, &self.penalty) {
                // dψ/dp = dψ/dp_tℓ (dp_tℓ/dm_k dm_k/dp + dp_tℓ/ds_kk ds_kk/dp)
                let d = m.len();
                for ((l, (_, a, b)), (_, dpsi)) in pen.limits.iter().zip(v).zip(terms) {
                    if *dpsi == 0.0 {
                        continue;
                    }
                    let k = l.entry;
                    for (j, gi) in self.grad.iter_mut().enumerate() {
                        *gi += dpsi * (a * new_dmdp[(k, j)] + b * new_dsdp[(k + k * d, j)]);
                    }
                }
            }
            self.dmdp = new_dmdp;
            self.dsdp = new_dsdp;
        }
        self.cost_mean.push(c.mean);
        self.cost_var.push(c.var);
        Ok(())
    }
}
