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
use super::served::served;
use anyhow::Result;
use pilco_gauss::{DMatrix, DVector};

/// A step's record and moments, on their way to the chain rule.
pub(super) type Message = (StepRecord, DVector<f64>, DMatrix<f64>);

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
    /// With limits ([`Options::penalty`]): per step t = 1..H (index t − 1) and limit the
    /// predicted probability of leaving it, and the penalty Σ ψ the search adds to J (dJ/dp
    /// includes its gradient; `j` does not include it). Empty and 0 without limits.
    pub violation: Vec<Vec<f64>>,
    pub penalty: f64,
}

impl Prediction {
    /// What a search minimises: J plus the limits' penalty.
    pub fn objective(&self) -> f64 {
        if self.violation.is_empty() {
            self.j
        } else {
            self.j + self.penalty
        }
    }
}

/// What J is, besides the model, the policy, the cost and the horizon: the discount, pilco's
/// variance term and, for a constrained search, the limits' penalty.
#[derive(Clone, Debug, Default)]
pub struct Options {
    /// γ in J = Σ_{t=1..H} γ^t (E[c(x_t)] + risk √Var[c(x_t)]).
    pub gamma: f64,
    /// pilco's variance term's weight `b` (0: none).
    pub risk: f64,
    /// The limits and the augmented Lagrangian's state (None: unconstrained).
    pub penalty: Option<super::limits::Penalty>,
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
    let opts = Options {
        gamma,
        risk,
        penalty: None,
    };
    value_with(
        p, m0, s0, layout, dynamics, policy, cost, horizon, &opts, want_grad, threads,
    )
}

/// J (and dJ/dp when `want_grad`) under `opts`, with the chain rule on the threads `threads`
/// says; with limits, also each step's probability of leaving them and the penalty.
#[allow(clippy::too_many_arguments)]
pub fn value_with(
    p: &[f64],
    m0: &DVector<f64>,
    s0: &DMatrix<f64>,
    layout: &Layout,
    dynamics: &dyn DynamicsModel,
    policy: &mut dyn PolicyModel,
    cost: &mut (dyn CostModel + Send),
    horizon: usize,
    opts: &Options,
    want_grad: bool,
    threads: Threads<'_>,
) -> Result<Prediction> {
    let c0 = cost_at(cost, layout, m0, s0, false)?;
    let mut chain = Chain::new(
        m0.len(),
        p.len(),
        opts.risk,
        opts.gamma,
        &c0,
        horizon,
        opts.penalty.clone(),
    );
    let mut tr = Trajectory::new(m0, s0, horizon);
    let mut twin = match threads {
        Threads::TwinServes(twin) if want_grad => {
            served(
                &mut chain, &mut tr, p, layout, dynamics, policy, cost, horizon, twin,
            )?;
            return Ok(prediction(chain, tr, true));
        }
        Threads::TwoWithTwin(twin) if want_grad => Some(twin),
        Threads::Two if want_grad => None,
        _ => {
            for _ in 0..horizon {
                let (m, s) = tr.state();
                let step = propagate(m, s, layout, dynamics, policy, p, want_grad)?;
                chain.step(cost, layout, &step.m, &step.s, step.jac.as_ref())?;
                tr.push(step);
            }
            return Ok(prediction(chain, tr, want_grad));
        }
    };
    let record = if twin.is_some() {
        Record::PolicyLater
    } else {
        Record::Full
    };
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
                let (step, record) = propagate_values(m, s, layout, dynamics, policy, p, record)?;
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
    Ok(prediction(chain, tr, true))
}

/// The prediction from its finished parts (dJ/dp with `want_grad`).
fn prediction(chain: Chain, tr: Trajectory, want_grad: bool) -> Prediction {
    Prediction {
        j: chain.j,
        djdp: want_grad.then_some(chain.grad),
        means: tr.means,
        covs: tr.covs,
        cost_mean: chain.cost_mean,
        cost_var: chain.cost_var,
        u_mean: tr.u_mean,
        u_cov: tr.u_cov,
        violation: chain.violation,
        penalty: chain.penalty_value,
    }
}
