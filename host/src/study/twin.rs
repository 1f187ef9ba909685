//! The policy's Jacobians beside its moments: a policy search may ask the policy plugin for
//! each step's moments without Jacobians on the prediction's thread and take the Jacobians from
//! a sibling instance on the second thread — with the chain rule there too
//! ([`Threads::TwoWithTwin`]) or with the chain rule back on the prediction's thread
//! ([`Threads::TwinServes`]) — so that the policy's Jacobian work leaves the critical path, at
//! the price of computing its values twice. Which of these and the plain pipeline
//! ([`Threads::Two`]) is fastest depends on the model's size against the policy's, so [`Split`]
//! times the search's first evaluations each way and keeps the fastest. The bits are the same
//! every way (the sibling's values are checked against the policy's), so the choice changes
//! only the wall time.

use crate::plugin::PolicyPlugin;
use anyhow::Result;
use pilco_core::predict::{PolicyMismatch, Threads};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// The ways an evaluation can run, in the order they are tried.
const WAYS: usize = 3;
/// Evaluations timed at a search's start: each way twice, in turn.
const TRIALS: usize = 2 * WAYS;

/// Where one search takes its policy's Jacobians from.
pub(super) struct Split {
    /// The sibling instance, if one was wanted and could be made.
    twin: Option<PolicyPlugin>,
    /// The plugin's values depend on want-jacobians: no twin for the rest of the search.
    broken: bool,
    /// The fastest evaluation seen each way (0: twin and chain rule on the second thread, 1:
    /// no twin, 2: the twin alone there), seconds.
    best: [f64; WAYS],
    /// Evaluations timed so far (at most [`TRIALS`]).
    trials: usize,
    /// The policy's name, for the note on a mismatch.
    name: String,
    quiet: bool,
}

impl Split {
    /// A split for searches of `policy` (`wanted`: more than one thread and no searches side by
    /// side); without a sibling (e.g. a resource limit) the Jacobians stay with the moments.
    pub fn new(policy: &PolicyPlugin, wanted: bool, quiet: bool) -> Self {
        Split {
            twin: if wanted { policy.sibling().ok() } else { None },
            broken: false,
            best: [f64::INFINITY; WAYS],
            trials: 0,
            name: policy.name().to_string(),
            quiet,
        }
    }

    /// The way of the next evaluation (see `best`).
    fn way(&self) -> usize {
        if self.twin.is_none() || self.broken {
            1
        } else if self.trials < TRIALS {
            self.trials % WAYS
        } else {
            // the first of the fastest
            (0..WAYS).fold(0, |b, k| if self.best[k] < self.best[b] { k } else { b })
        }
    }

    /// One evaluation through `value` with the threads the split picks; a [`PolicyMismatch`]
    /// ends the twin (noted once per run on stderr unless quiet) and redoes the evaluation
    /// without it.
    pub fn evaluate<R>(
        &mut self,
        p: &[f64],
        mut value: impl FnMut(&[f64], Threads<'_>) -> Result<R>,
    ) -> Result<R> {
        let way = self.way();
        let t0 = Instant::now();
        let out = match (self.twin.as_mut(), way) {
            (Some(twin), 0) => value(p, Threads::TwoWithTwin(twin)),
            (Some(twin), 2) => value(p, Threads::TwinServes(twin)),
            _ => value(p, Threads::Two),
        };
        if let Err(e) = &out
            && let Some(mismatch) = e.downcast_ref::<PolicyMismatch>()
        {
            // each search finds it again at its first evaluation; say it once per run
            static NOTED: AtomicBool = AtomicBool::new(false);
            if !self.quiet && !NOTED.swap(true, Ordering::Relaxed) {
                eprintln!(
                    "note: policy plugin `{}`: {mismatch}; its Jacobians are computed with its \
                     moments from now on (on one thread)",
                    self.name
                );
            }
            self.broken = true;
            return value(p, Threads::Two);
        }
        if self.trials < TRIALS && out.is_ok() && self.twin.is_some() && !self.broken {
            self.best[way] = self.best[way].min(t0.elapsed().as_secs_f64());
            self.trials += 1;
        }
        out
    }

    /// Count the twin's calls as `policy`'s.
    pub fn finish(self, policy: &mut PolicyPlugin) {
        if let Some(twin) = self.twin {
            policy.absorb(twin);
        }
    }
}
