//! The policy objective (pilco `value.m`): cascade the one-step predictions over the horizon
//! from x0 ~ N(m0, s0) and sum the discounted expected costs,
//! `J(p) = Σ_{t=1..H} γ^t E[c(x_t)]`, with dJ/dp by forward accumulation of the state
//! distribution's Jacobians: `dm_t/dp = dm/dm dm_{t-1}/dp + dm/ds ds_{t-1}/dp + dm/dp` (same for s).
//! The cost sees the augmented state (see [`Layout`]); its Jacobians are chained through the
//! augmentation back to the state. [`value_risk`] adds pilco's variance term (its loss
//! functions' `b`): `J = Σ γ^t (E[c(x_t)] + b √Var[c(x_t)])`, b > 0 averse to uncertain
//! predictions, b < 0 seeking them.

use super::chain::{Chain, Trajectory};
use super::layout::Layout;
use super::models::{CostModel, DynamicsModel, PolicyModel};
use super::propagate::{Record, StepRecord, propagate, propagate_values};
use anyhow::Result;
use pilco_gauss::{DMatrix, DVector, Moments};

/// A step's record and moments, on their way to the chain rule.
type Message = (StepRecord, DVector<f64>, DMatrix<f64>);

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
    cost: &mut (dyn CostModel + Send),
    horizon: usize,
    gamma: f64,
    want_grad: bool,
) -> Result<Prediction> {
    value_risk(
        p, m0, s0, layout, dynamics, policy, cost, horizon, gamma, 0.0, want_grad,
    )
}

/// Evaluate `J = Σ_{t=1..H} γ^t (E[c(x_t)] + risk · √Var[c(x_t)])` (and dJ/dp when
/// `want_grad`); `risk = 0` is [`value`]. With the gradient and more than one of rayon's
/// threads, the chain rule (each step's Jacobians, the cost's, dJ/dp) runs on a second thread
/// one step behind the moments: the same operations in the same order, so the same bits.
#[allow(clippy::too_many_arguments)]
pub fn value_risk(
    p: &[f64],
    m0: &DVector<f64>,
    s0: &DMatrix<f64>,
    layout: &Layout,
    dynamics: &dyn DynamicsModel,
    policy: &mut dyn PolicyModel,
    cost: &mut (dyn CostModel + Send),
    horizon: usize,
    gamma: f64,
    risk: f64,
    want_grad: bool,
) -> Result<Prediction> {
    let threads = if want_grad && rayon::current_num_threads() > 1 {
        Threads::Two
    } else {
        Threads::One
    };
    value_risk_with(
        p, m0, s0, layout, dynamics, policy, cost, horizon, gamma, risk, want_grad, threads,
    )
}

/// Where [`value_risk_with`] runs the chain rule (with the gradient; without it, everything
/// runs on the calling thread).
pub enum Threads<'t> {
    /// Everything on the calling thread.
    One,
    /// Each step's Jacobians, the cost and dJ/dp on a second thread, one step behind the
    /// moments.
    Two,
    /// As [`Threads::Two`], and the policy's Jacobians there as well: the calling thread asks
    /// the policy for its moments without Jacobians; `twin`, a second instance of the same
    /// policy, gives them with their Jacobians on the second thread. Its values must equal the
    /// first's bit for bit ([`super::propagate::PolicyMismatch`] otherwise).
    TwoWithTwin(&'t mut (dyn PolicyModel + Send)),
    /// The policy's Jacobians from `twin` on a second thread, and nothing else there: the
    /// chain rule stays on the calling thread, one step behind the moments (for small models,
    /// where the chain rule and the policy's Jacobians together would keep the second thread
    /// the busier one).
    TwinServes(&'t mut (dyn PolicyModel + Send)),
}

/// [`value_risk`] with the chain rule on the threads `threads` says (a second one with the
/// gradient only).
#[allow(clippy::too_many_arguments)]
pub fn value_risk_with(
    p: &[f64],
    m0: &DVector<f64>,
    s0: &DMatrix<f64>,
    layout: &Layout,
    dynamics: &dyn DynamicsModel,
    policy: &mut dyn PolicyModel,
    cost: &mut (dyn CostModel + Send),
    horizon: usize,
    gamma: f64,
    risk: f64,
    want_grad: bool,
    threads: Threads<'_>,
) -> Result<Prediction> {
    let (pipelined, mut twin) = match threads {
        Threads::One => (false, None),
        Threads::Two => (want_grad, None),
        Threads::TwoWithTwin(twin) => (want_grad, Some(twin)),
        Threads::TwinServes(twin) if want_grad => {
            return served(
                p, m0, s0, layout, dynamics, policy, cost, horizon, gamma, risk, twin,
            );
        }
        Threads::TwinServes(_) => (false, None),
    };
    let record = if twin.is_some() {
        Record::PolicyLater
    } else {
        Record::Full
    };
    let d = m0.len();
    let c0 = cost_at(cost, layout, m0, s0, false)?;
    let mut chain = Chain::new(d, p.len(), risk, gamma, &c0, horizon);
    let mut tr = Trajectory::new(m0, s0, horizon);
    if !pipelined {
        for _ in 0..horizon {
            let (m, s) = tr.state();
            let step = propagate(m, s, layout, dynamics, policy, p, want_grad)?;
            chain.step(cost, layout, &step.m, &step.s, step.jac.as_ref())?;
            tr.push(step);
        }
    } else {
        let (front, back) = std::thread::scope(|sc| {
            let (tx, rx) = std::sync::mpsc::channel::<Message>();
            let worker = sc.spawn(move || -> Result<Chain> {
                for (mut record, m, s) in rx {
                    if let Some(twin) = twin.as_deref_mut() {
                        record.complete_policy(twin, p)?;
                    }
                    chain.step(cost, layout, &m, &s, Some(&record.jacobians()))?;
                }
                Ok(chain)
            });
            let front = (|| -> Result<()> {
                for _ in 0..horizon {
                    let (m, s) = tr.state();
                    let (step, record) =
                        propagate_values(m, s, layout, dynamics, policy, p, record)?;
                    let record = record.expect("a record was asked for");
                    if tx.send((record, step.m.clone(), step.s.clone())).is_err() {
                        break; // the chain rule stopped at an error: it is reported below
                    }
                    tr.push(step);
                }
                Ok(())
            })();
            drop(tx);
            let back = worker
                .join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
            (front, back)
        });
        // the chain rule runs behind the moments: its error comes from an earlier step
        chain = back?;
        front?;
    }
    Ok(Prediction {
        j: chain.j,
        djdp: want_grad.then_some(chain.grad),
        means: tr.means,
        covs: tr.covs,
        cost_mean: chain.cost_mean,
        cost_var: chain.cost_var,
        u_mean: tr.u_mean,
        u_cov: tr.u_cov,
    })
}

/// The policy as the moments' thread sees it while a twin serves the Jacobians: each call
/// without Jacobians first hands its input to the twin's thread.
struct Announcing<'a, 'b> {
    inner: &'a mut (dyn PolicyModel + 'b),
    tx: std::sync::mpsc::Sender<(DVector<f64>, DMatrix<f64>)>,
}

impl PolicyModel for Announcing<'_, '_> {
    fn n_params(&self) -> usize {
        self.inner.n_params()
    }
    fn moments(
        &mut self,
        p: &[f64],
        m: &DVector<f64>,
        s: &DMatrix<f64>,
        want_jac: bool,
    ) -> Result<Moments> {
        if !want_jac {
            // the twin's thread ends on an error of its own, reported by its answer
            let _ = self.tx.send((m.clone(), s.clone()));
        }
        self.inner.moments(p, m, s, want_jac)
    }
}

/// [`value_risk_with`] with [`Threads::TwinServes`] and the gradient: the twin gives each
/// step's policy moments with Jacobians on a second thread while this one forms the step's
/// moments; the chain rule of step t runs here after the moments of step t + 1.
#[allow(clippy::too_many_arguments)]
fn served(
    p: &[f64],
    m0: &DVector<f64>,
    s0: &DMatrix<f64>,
    layout: &Layout,
    dynamics: &dyn DynamicsModel,
    policy: &mut dyn PolicyModel,
    cost: &mut (dyn CostModel + Send),
    horizon: usize,
    gamma: f64,
    risk: f64,
    twin: &mut (dyn PolicyModel + Send),
) -> Result<Prediction> {
    let c0 = cost_at(cost, layout, m0, s0, false)?;
    let mut chain = Chain::new(m0.len(), p.len(), risk, gamma, &c0, horizon);
    let mut tr = Trajectory::new(m0, s0, horizon);
    std::thread::scope(|sc| -> Result<()> {
        let (tx, inputs) = std::sync::mpsc::channel::<(DVector<f64>, DMatrix<f64>)>();
        let (answer, answers) = std::sync::mpsc::channel::<Result<Moments>>();
        sc.spawn(move || {
            for (m, s) in inputs {
                let r = twin.moments(p, &m, &s, true);
                let failed = r.is_err();
                if answer.send(r).is_err() || failed {
                    break;
                }
            }
        });
        let mut pol = Announcing { inner: policy, tx };
        let mut finish = |chain: &mut Chain, (mut record, m, s): Message| -> Result<()> {
            let full = answers
                .recv()
                .map_err(|_| anyhow::anyhow!("the policy's second instance stopped"))??;
            record.complete_policy_with(full)?;
            chain.step(cost, layout, &m, &s, Some(&record.jacobians()))
        };
        let mut pending: Option<Message> = None;
        let out = (|| -> Result<()> {
            for _ in 0..horizon {
                let (m, s) = tr.state();
                let (step, record) =
                    propagate_values(m, s, layout, dynamics, &mut pol, p, Record::PolicyLater)?;
                let next = (
                    record.expect("a record was asked for"),
                    step.m.clone(),
                    step.s.clone(),
                );
                tr.push(step);
                if let Some(prev) = pending.replace(next) {
                    finish(&mut chain, prev)?;
                }
            }
            match pending.take() {
                Some(prev) => finish(&mut chain, prev),
                None => Ok(()),
            }
        })();
        drop(pol); // the twin's thread ends with its inputs
        out
    })?;
    Ok(Prediction {
        j: chain.j,
        djdp: Some(chain.grad),
        means: tr.means,
        covs: tr.covs,
        cost_mean: chain.cost_mean,
        cost_var: chain.cost_var,
        u_mean: tr.u_mean,
        u_cov: tr.u_cov,
    })
}
