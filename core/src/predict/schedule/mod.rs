//! The schedules of one evaluation of the objective: where the moments, the policy's Jacobians
//! and the chain rule run ([`Threads`]). Serially on the calling thread; pipelined, with the
//! chain rule (and, with a twin, the policy's Jacobians) on a second thread one step behind the
//! moments; or with a twin serving the policy's Jacobians (`served`). Every schedule does the
//! same operations in the same order: the same bits.

mod served;

use super::chain::{Chain, Message, Trajectory};
use super::layout::Layout;
use super::models::{CostModel, DynamicsModel, PolicyModel};
use super::propagate::{Record, propagate, propagate_values};
use anyhow::Result;
use served::served;

/// One evaluation's parts: the policy's parameters, the layout, the models and the horizon.
pub(super) struct Eval<'a, 'm> {
    pub p: &'a [f64],
    pub layout: &'a Layout,
    pub dynamics: &'a dyn DynamicsModel,
    pub policy: &'a mut (dyn PolicyModel + 'm),
    pub cost: &'a mut (dyn CostModel + Send + 'm),
    pub horizon: usize,
}

/// Where an evaluation runs the chain rule (with the gradient; without it, everything runs on
/// the calling thread).
pub enum Threads<'t> {
    /// Everything on the calling thread.
    One,
    /// Each step's Jacobians, the cost and dJ/dp on a second thread, one step behind the
    /// moments.
    Two,
    /// As [`Threads::Two`], and the policy's Jacobians there as well: the calling thread asks
    /// the policy for its moments without Jacobians; `twin`, a second instance of the same
    /// policy, gives them with their Jacobians on the second thread. Its values must equal the
    /// first's bit for bit ([`crate::predict::propagate::PolicyMismatch`] otherwise).
    TwoWithTwin(&'t mut (dyn PolicyModel + Send)),
    /// The policy's Jacobians from `twin` on a second thread, and nothing else there: the
    /// chain rule stays on the calling thread, one step behind the moments (for small models,
    /// where the chain rule and the policy's Jacobians together would keep the second thread
    /// the busier one).
    TwinServes(&'t mut (dyn PolicyModel + Send)),
}

/// Run the `horizon` steps of `e` from the start in `tr` into `chain` (with the chain rule when
/// `want_grad`), on the threads `threads` says.
pub(super) fn run(
    e: Eval<'_, '_>,
    mut chain: Chain,
    mut tr: Trajectory,
    want_grad: bool,
    threads: Threads<'_>,
) -> Result<(Chain, Trajectory)> {
    let Eval {
        p,
        layout,
        dynamics,
        policy,
        cost,
        horizon,
    } = e;
    let mut twin = match threads {
        Threads::TwinServes(twin) if want_grad => {
            served(
                &mut chain, &mut tr, p, layout, dynamics, policy, cost, horizon, twin,
            )?;
            return Ok((chain, tr));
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
            return Ok((chain, tr));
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
    Ok((chain, tr))
}
