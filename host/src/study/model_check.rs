//! The model check (`learning.model-check`, docs/benchmarks-history.md, issue 12): once the target has been
//! reached, a newly trained model must reproduce what the last episode showed — its J of the
//! policy that episode ran may not exceed `model-check` times the cost the episode actually had.
//! A warm-started fit that fails is fitted again from pilco's initial values; if that one fails
//! too, the episode reruns the best policy so far (learned here or transferred: a policy from
//! `init-policy` is checked like a learned one) instead of a policy optimised on a model that
//! is wrong where it matters (the car: length-scales pulled to the spread of a plant at rest
//! predicted the policy that had just scored 17.1 at J = 40, and the search drove it backwards).

use super::episode::Controller;
use super::optimise::EpisodeSearch;
use super::run::Study;
use anyhow::Result;
use pilco_core::gp::FitReport;
use pilco_core::optim::{Outcome, Stop};
use pilco_core::predict::Dynamics;
use pilco_gauss::gp::GpSet;

/// The policy to rerun when the check failed.
pub(super) struct Kept {
    /// The best policy so far: the lowest actual cost of a learned or transferred episode.
    pub params: Vec<f64>,
    /// The model's J of the last episode's policy over that episode's cost.
    pub ratio: f64,
    /// That J.
    pub j_last: f64,
}

impl Study {
    /// Whether the last episode run with a policy reached the target region.
    pub(super) fn reached(&self) -> bool {
        self.episodes
            .iter()
            .rev()
            .find(|e| e.controller != Controller::Random)
            .and_then(|e| e.steps_to_target)
            .is_some()
    }

    /// Check `dynamics` against the last episode (which ran `last_params`); when it fails and
    /// the fit was warm-started, try `refit` (a fit from pilco's initial values) and keep it in
    /// `dynamics` / `rep` if it passes. Returns the policy to rerun if no model passed, and
    /// whether the refit replaced the model.
    pub(super) fn check_model(
        &mut self,
        ep: &EpisodeSearch<'_>,
        last_params: &[f64],
        dynamics: &mut Dynamics,
        rep: &mut FitReport,
        warm_started: bool,
        refit: impl FnOnce() -> Result<(GpSet, FitReport)>,
    ) -> Result<(Option<Kept>, bool)> {
        let Some(kept) = self.check(ep, last_params, dynamics)? else {
            return Ok((None, false));
        };
        if warm_started {
            let (gp, cold_rep) = refit()?;
            let cold = Dynamics { gp };
            if self.check(ep, last_params, &cold)?.is_none() {
                (*dynamics, *rep) = (cold, cold_rep);
                return Ok((None, true));
            }
        }
        Ok((Some(kept), false))
    }

    /// The check itself: None when `dynamics` passes (or the last episode did not run
    /// `last_params`).
    fn check(
        &mut self,
        ep: &EpisodeSearch<'_>,
        last_params: &[f64],
        dynamics: &Dynamics,
    ) -> Result<Option<Kept>> {
        let Some(last) = self.episodes.last() else {
            return Ok(None);
        };
        // a learned episode, or the transferred policy's (its parameters are init-policy's)
        let ran_it = match (&last.learned, last.controller, &self.init_policy) {
            (Some(l), _, _) => l.policy_params == last_params,
            (None, Controller::Transfer, Some(p)) => p.params == last_params,
            _ => false,
        };
        if !ran_it || last.cost <= 0.0 {
            return Ok(None);
        }
        let last_cost = last.cost;
        // (as the search judges it: of the split start where the search splits it; but from
        // the declared start, which the episode's start was drawn from, not a widened one)
        let declared = EpisodeSearch {
            s0: ep.s0_declared,
            ..*ep
        };
        let j_last = self.search_j(&declared, dynamics, last_params)?;
        let ratio = j_last / last_cost;
        // (a J that is not finite is left to the search, which reports it)
        if !ratio.is_finite() || ratio <= self.cfg.learning.model_check {
            return Ok(None);
        }
        let params = self
            .episodes
            .iter()
            .filter_map(|e| match (&e.learned, e.controller, &self.init_policy) {
                (Some(l), _, _) => Some((e.cost, &l.policy_params)),
                (None, Controller::Transfer, Some(p)) => Some((e.cost, &p.params)),
                _ => None,
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, p)| p.clone())
            .expect("the last episode ran a policy");
        Ok(Some(Kept {
            params,
            ratio,
            j_last,
        }))
    }
}

/// The outcome of a search that did not run (the model check kept the best policy).
pub(super) fn unmoved(x: &[f64]) -> Outcome {
    Outcome {
        x: x.to_vec(),
        f: f64::NAN,
        iters: 0,
        evals: 0,
        calls: 0,
        stop: Stop::MaxIterations,
        resets: 0,
        history: Vec::new(),
    }
}
