//! Which columns of the start to split for an episode's search under the task's cost
//! (`learning.start-split`, [`pilco_core::predict::start`]). Moment matching from the whole
//! start can call a policy good that fails from part of it: the pendulum of seed 24 learned a
//! two-pump swing-up that failed from 11–14 of 100 initial draws while the model predicted
//! success from all of them, and relapsed in 2 of its 14 learning episodes. Splitting shows
//! the search the parts. A column is split when splitting along it alone changes J at the
//! search's start by more than `learning.start-split-above` (relative): the double
//! integrator's tiny start changes J by < 10⁻⁶, so its study is not split and keeps its bits;
//! the pendulum's changes it by 10⁻³.

use super::optimise::EpisodeSearch;
use super::run::Study;
use anyhow::{Result, anyhow};
use pilco_core::predict::start::{Component, factor, split};
use pilco_core::predict::{Dynamics, Objective, Options};

/// What the episode's search minimises J over.
pub(super) struct StartSplit {
    /// J from the whole start, at the search's start.
    pub j: f64,
    /// Per Cholesky column: the relative change of J when the start is split along it alone.
    pub change: Vec<f64>,
    /// The columns split (those whose change exceeds the threshold).
    pub columns: Vec<usize>,
    /// The mixture the search minimises the mean J of (empty: the start itself).
    pub components: Vec<Component>,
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
        if f == 0.0 || self.search_penalty.is_some() {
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
        let mut objective = Objective {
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
                penalty: None,
            },
        };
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
        Ok(Some(StartSplit {
            j,
            change,
            columns,
            components,
        }))
    }
}
