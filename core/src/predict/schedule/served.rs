//! The schedule with the policy's Jacobians served from a twin ([`super::Threads::TwinServes`]):
//! the moments' thread asks the policy for values only and hands each input to a second thread,
//! where a second instance of the policy gives the moments with their Jacobians; the chain rule
//! stays on the moments' thread, one step behind.

use crate::predict::chain::{Chain, Message, Trajectory};
use crate::predict::layout::Layout;
use crate::predict::models::{CostModel, DynamicsModel, PolicyModel};
use crate::predict::propagate::{Record, propagate_values};
use anyhow::Result;
use pilco_gauss::{DMatrix, DVector, Moments};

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

/// With [`super::Threads::TwinServes`] and the gradient: the twin gives each step's policy
/// moments with Jacobians on a second thread while this one forms the step's moments; the
/// chain rule of step t runs here after the moments of step t + 1, into `chain` and `tr`.
#[allow(clippy::too_many_arguments)]
pub(super) fn served(
    chain: &mut Chain,
    tr: &mut Trajectory,
    p: &[f64],
    layout: &Layout,
    dynamics: &dyn DynamicsModel,
    policy: &mut dyn PolicyModel,
    cost: &mut (dyn CostModel + Send),
    horizon: usize,
    twin: &mut (dyn PolicyModel + Send),
) -> Result<()> {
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
                    finish(chain, prev)?;
                }
            }
            match pending.take() {
                Some(prev) => finish(chain, prev),
                None => Ok(()),
            }
        })();
        drop(pol); // the twin's thread ends with its inputs
        out
    })
}
