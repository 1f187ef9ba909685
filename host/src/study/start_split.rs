//! Which columns of the start to split for an episode's search under the task's cost
//! (`learning.start-split`, off by default; [`pilco_core::predict::start`]). Moment matching
//! from the whole start can call a policy good that fails from part of it: the pendulum of
//! seed 24 learned a two-pump swing-up that failed from 11–14 of 100 initial draws while the
//! model predicted success from all of them. A column is split when splitting along it alone
//! changes J at the search's start by more than `learning.start-split-above` (relative): the
//! double integrator's narrow start changes J by < 10⁻⁵, so its study is not split even when
//! the split is on; the pendulum's changes it by 10⁻³–0.5. Where the search splits the start,
//! the model check judges the last policy by the same mixture.

use super::optimise::EpisodeSearch;
use super::run::Study;
use anyhow::{Result, anyhow};
use pilco_core::predict::start::{Component, factor, split};
use pilco_core::predict::{Dynamics, Objective, Options, Threads};

/// What the episode's search minimises J over.
pub(super) struct StartSplit {
    /// Per Cholesky column: the relative change of J when the start is split along it alone.
    pub change: Vec<f64>,
    /// The columns split (those whose change exceeds the threshold).
    pub columns: Vec<usize>,
    /// The mixture the search minimises the mean J of (empty: the start itself).
    pub components: Vec<Component>,
    /// J of that mixture at the search's start (J from the whole start when nothing is split).
    pub j_mixture: f64,
}

impl Study {
    /// The split for a search from `params` on `dynamics` (None: off, or limits in the search,
    /// whose penalty is a function of each step's probability under one Gaussian).
    pub(super) fn start_split(
        &mut self,
        ep: &EpisodeSearch<'_>,
        dynamics: &Dynamics,
        params: &[f64],
    ) -> Result<Option<StartSplit>> {
        let (f, above) = (
            self.cfg.learning.start_split,
            self.cfg.learning.start_split_above,
        );
        if f == 0.0 || (!self.limits.is_empty() && self.cfg.constraints.enabled) {
            return Ok(None);
        }
        let Ok(l) = factor(ep.s0) else {
            // a degenerate start (a zero std) has nothing to split along some column; split
            // none rather than guess
            return Ok(None);
        };
        // each column's two components, split along it alone
        let single = (0..ep.m0.len())
            .map(|col| split(ep.m0, ep.s0, &l, &[col], f))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| anyhow!("splitting the start of episode {}: {e}", ep.index))?;
        let mut objective = self.objective(ep, dynamics, None);
        let j = objective.value(params)?.j;
        let mut change = Vec::with_capacity(ep.m0.len());
        for comps in &single {
            let mut jc = 0.0;
            for c in comps {
                objective.m0 = &c.m;
                objective.s0 = &c.s;
                jc += objective.value(params)?.j / comps.len() as f64;
            }
            change.push((jc - j) / j.abs().max(f64::MIN_POSITIVE));
        }
        let columns: Vec<usize> = (0..change.len())
            .filter(|&c| change[c].abs() > above)
            .collect();
        let components = split(ep.m0, ep.s0, &l, &columns, f)
            .map_err(|e| anyhow!("splitting the start of episode {}: {e}", ep.index))?;
        objective.m0 = ep.m0;
        objective.s0 = ep.s0;
        let j_mixture = if components.is_empty() {
            j
        } else {
            objective
                .eval_mixture(&components, params, false, Threads::One)?
                .j
        };
        Ok(Some(StartSplit {
            change,
            columns,
            components,
            j_mixture,
        }))
    }

    /// J of `params` on `dynamics` as the episode's search would judge it: of the split start
    /// where [`Study::start_split`] splits it, else of the start itself.
    pub(super) fn search_j(
        &mut self,
        ep: &EpisodeSearch<'_>,
        dynamics: &Dynamics,
        params: &[f64],
    ) -> Result<f64> {
        if let Some(s) = self.start_split(ep, dynamics, params)? {
            return Ok(s.j_mixture);
        }
        Ok(self.objective(ep, dynamics, None).value(params)?.j)
    }

    /// J of the episode `ep` on `dynamics` with the study's policy, cost, horizon and discount,
    /// pilco's variance weight of the episode, and the limits' penalty `penalty` (None: none).
    pub(super) fn objective<'s>(
        &'s mut self,
        ep: &EpisodeSearch<'s>,
        dynamics: &'s Dynamics,
        penalty: Option<pilco_core::predict::Penalty>,
    ) -> Objective<'s, 's> {
        Objective {
            m0: ep.m0,
            s0: ep.s0,
            layout: &self.task.layout,
            dynamics,
            policy: &mut self.policy,
            cost: &mut self.cost,
            horizon: self.horizon,
            options: Options {
                gamma: self.cfg.learning.gamma,
                risk: ep.risk,
                penalty,
            },
        }
    }
}
