//! The policy objective (pilco `value.m`): cascade the one-step predictions over the horizon
//! from x0 ~ N(m0, s0) and sum the discounted expected costs,
//! `J(p) = Σ_{t=1..H} γ^t E[c(x_t)]`, with dJ/dp by forward accumulation of the state
//! distribution's Jacobians: `dm_t/dp = dm/dm dm_{t-1}/dp + dm/ds ds_{t-1}/dp + dm/dp` (same for s).
//! The cost sees the augmented state (see [`Layout`]); its Jacobians are chained through the
//! augmentation back to the state. [`Options`] add pilco's variance term (its loss functions'
//! `b`): `J = Σ γ^t (E[c(x_t)] + b √Var[c(x_t)])`, b > 0 averse to uncertain predictions, b < 0
//! seeking them; and, for a constrained search, the limits' penalty. [`Objective`] holds what J
//! is a function of besides θ; its schedules are in `schedule`.

use super::chain::{Chain, Trajectory};
use super::cost_at::cost_at;
use super::layout::Layout;
use super::models::{CostModel, DynamicsModel, PolicyModel};
use super::schedule::{Eval, Threads, run};
use anyhow::Result;
use pilco_gauss::{DMatrix, DVector};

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

/// The policy objective: everything J is a function of besides the policy's parameters θ —
/// the start x0 ~ N(m0, s0), the state layout, the dynamics model, the policy and the cost
/// (stateful models, hence borrowed mutably), the horizon and the [`Options`].
pub struct Objective<'a, 'm> {
    pub m0: &'a DVector<f64>,
    pub s0: &'a DMatrix<f64>,
    pub layout: &'a Layout,
    pub dynamics: &'a dyn DynamicsModel,
    pub policy: &'a mut (dyn PolicyModel + 'm),
    pub cost: &'a mut (dyn CostModel + Send + 'm),
    pub horizon: usize,
    pub options: Options,
}

impl Objective<'_, '_> {
    /// J at `p` (and dJ/dp when `want_grad`), with the chain rule on the threads `threads`
    /// says; with limits, also each step's probability of leaving them and the penalty.
    pub fn eval(&mut self, p: &[f64], want_grad: bool, threads: Threads<'_>) -> Result<Prediction> {
        let o = &self.options;
        let c0 = cost_at(self.cost, self.layout, self.m0, self.s0, false)?;
        let chain = Chain::new(
            self.m0.len(),
            p.len(),
            o.risk,
            o.gamma,
            &c0,
            self.horizon,
            o.penalty.clone(),
        );
        let tr = Trajectory::new(self.m0, self.s0, self.horizon);
        let e = Eval {
            p,
            layout: self.layout,
            dynamics: self.dynamics,
            policy: &mut *self.policy,
            cost: &mut *self.cost,
            horizon: self.horizon,
        };
        let (chain, tr) = run(e, chain, tr, want_grad, threads)?;
        Ok(prediction(chain, tr, want_grad))
    }

    /// J (and dJ/dp) of the mixture `split` of starts ([`super::start`]) in place of the start
    /// N(m0, s0): the mean of the components' J and gradients, summed in the components'
    /// order (the same bits every time). The first component's chain rule runs on
    /// `threads`, the others' on rayon's second thread. The returned trajectory and per-step
    /// figures are the first component's; `j`, `djdp` and `penalty` are the mixture's.
    pub fn eval_mixture(
        &mut self,
        split: &[super::start::Component],
        p: &[f64],
        want_grad: bool,
        threads: Threads<'_>,
    ) -> Result<Prediction> {
        let w = 1.0 / split.len() as f64;
        let mut threads = Some(threads);
        let mut acc: Option<Prediction> = None;
        let mut failed = None;
        for c in split {
            let pred = Objective {
                m0: &c.m,
                s0: &c.s,
                layout: self.layout,
                dynamics: self.dynamics,
                policy: &mut *self.policy,
                cost: &mut *self.cost,
                horizon: self.horizon,
                options: self.options.clone(),
            }
            .eval(p, want_grad, threads.take().unwrap_or(Threads::Two));
            let pred = match pred {
                Ok(pred) => pred,
                Err(e) => {
                    failed = Some(e);
                    break;
                }
            };
            match acc.as_mut() {
                None => {
                    let mut a = pred;
                    a.j *= w;
                    a.penalty *= w;
                    if let Some(g) = a.djdp.as_mut() {
                        g.iter_mut().for_each(|x| *x *= w);
                    }
                    acc = Some(a);
                }
                Some(a) => {
                    a.j += w * pred.j;
                    a.penalty += w * pred.penalty;
                    if let (Some(g), Some(h)) = (a.djdp.as_mut(), pred.djdp.as_ref()) {
                        g.iter_mut().zip(h).for_each(|(x, y)| *x += w * y);
                    }
                }
            }
        }
        if let Some(e) = failed {
            return Err(e);
        }
        match acc {
            Some(a) => Ok(a),
            None => self.eval(p, want_grad, threads.unwrap_or(Threads::One)),
        }
    }

    /// J alone, on the calling thread.
    pub fn value(&mut self, p: &[f64]) -> Result<Prediction> {
        self.eval(p, false, Threads::One)
    }

    /// J and dJ/dp, with the chain rule on a second thread when rayon has more than one: one
    /// step behind the moments, the same operations in the same order, so the same bits.
    pub fn value_and_grad(&mut self, p: &[f64]) -> Result<Prediction> {
        let threads = if rayon::current_num_threads() > 1 {
            Threads::Two
        } else {
            Threads::One
        };
        self.eval(p, true, threads)
    }
}

/// pilco's `value.m`: J (and dJ/dp when `want_grad`) with discount `gamma` and nothing else in
/// the [`Options`] (see [`Objective`] for the rest).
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
    let mut o = Objective {
        m0,
        s0,
        layout,
        dynamics,
        policy,
        cost,
        horizon,
        options: Options {
            gamma,
            ..Options::default()
        },
    };
    if want_grad {
        o.value_and_grad(p)
    } else {
        o.value(p)
    }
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
