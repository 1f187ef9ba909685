//! The policy's Jacobians beside its moments: a policy search may ask the policy plugin for
//! each step's moments without Jacobians on the prediction's thread and take the Jacobians from
//! a sibling instance on the chain rule's thread ([`Threads::TwoWithTwin`]) — the policy's
//! Jacobian work leaves the critical path, at the price of computing its values twice. Whether
//! that pays depends on how busy the chain rule's thread already is (small models: it is the
//! slower one), so [`Split`] times the search's first evaluations both ways and keeps the
//! faster. The bits are the same either way (the sibling's values are checked against the
//! policy's), so the choice changes only the wall time.

use crate::plugin::PolicyPlugin;
use anyhow::Result;
use pilco_core::predict::{PolicyMismatch, Threads};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Evaluations timed at a search's start, alternately with and without the twin.
const TRIALS: usize = 4;

/// Where one search takes its policy's Jacobians from.
pub(super) struct Split {
    /// The sibling instance, if one was wanted and could be made.
    twin: Option<PolicyPlugin>,
    /// The plugin's values depend on want-jacobians: no twin for the rest of the search.
    broken: bool,
    /// The fastest evaluation seen with the twin (0) and without (1), seconds.
    best: [f64; 2],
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
            best: [f64::INFINITY; 2],
            trials: 0,
            name: policy.name().to_string(),
            quiet,
        }
    }

    /// Whether the next evaluation uses the twin.
    fn with_twin(&self) -> bool {
        if self.twin.is_none() || self.broken {
            false
        } else if self.trials < TRIALS {
            self.trials.is_multiple_of(2)
        } else {
            self.best[0] <= self.best[1]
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
        let with = self.with_twin();
        let t0 = Instant::now();
        let out = match self.twin.as_mut().filter(|_| with) {
            Some(twin) => value(p, Threads::TwoWithTwin(twin)),
            None => value(p, Threads::Two),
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
            let k = usize::from(!with);
            self.best[k] = self.best[k].min(t0.elapsed().as_secs_f64());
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
