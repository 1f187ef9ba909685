//! The chance-constrained policy search: every search of an episode minimises J plus the
//! limits' augmented-Lagrangian term (`pilco_core::predict::limits`); after the episode's
//! search, while the prediction still leaves a limit with more than its δ at some step, the
//! multipliers are updated (λ ← max(0, λ + ρ g)), ρ grows when the violation did not shrink
//! enough, and the search runs again from where it stopped. The multipliers are kept in the
//! episode's record and carried to the next episode (a resumed run reads them back, so it goes
//! on bit for bit). Before the first learning episode there is no model: the random episode
//! is not constrained (its exits are reported).

use super::episode::Multipliers;
use super::learn::Study;
use anyhow::Result;
use pilco_core::optim::Outcome;
use pilco_core::predict::{Dynamics, Options, Penalty, value_with};
use pilco_gauss::{DMatrix, DVector};

/// The largest ρ the updates reach.
const RHO_MAX: f64 = 1e5;

/// A constraint counts as met when no step's probability exceeds its δ by more than this
/// fraction of δ.
const EXCESS_TOL: f64 = 0.1;

impl Study {
    /// The penalty the episode's searches add: the multipliers carried from the last learning
    /// episode (or the run's first ones); None without limits or with `[constraints]` off.
    pub(super) fn penalty_for_search(&self) -> Option<Penalty> {
        if self.limits.is_empty() || !self.cfg.constraints.enabled {
            return None;
        }
        if let Some(p) = &self.search_penalty {
            return Some(p.clone());
        }
        let limits = self.limits.iter().map(|l| l.state_limit()).collect();
        let mut pen = Penalty::new(limits, self.horizon, self.cfg.constraints.rho);
        let stored = self
            .episodes
            .iter()
            .rev()
            .find_map(|e| e.learned.as_ref().and_then(|l| l.multipliers.as_ref()));
        if let Some(m) = stored
            && m.lambda.len() == pen.lambda.len()
        {
            pen.lambda = m.lambda.clone();
            pen.rho = m.rho;
        }
        Some(pen)
    }

    /// The prediction's probability of leaving each limit at each step under `pen`.
    pub(super) fn violations(
        &mut self,
        x: &[f64],
        dynamics: &Dynamics,
        m0: &DVector<f64>,
        s0: &DMatrix<f64>,
        risk: f64,
        pen: &Penalty,
    ) -> Result<pilco_core::predict::Prediction> {
        let opts = Options {
            gamma: self.cfg.learning.gamma,
            risk,
            penalty: Some(pen.clone()),
        };
        value_with(
            x,
            m0,
            s0,
            &self.task.layout,
            dynamics,
            &mut self.policy,
            &mut self.cost,
            self.horizon,
            &opts,
            false,
            pilco_core::predict::Threads::One,
        )
    }

    /// After the episode's search `out`: update the multipliers and search again while a
    /// constraint is violated (at most `[constraints] rounds` times); returns the final
    /// outcome, and keeps the multipliers for the next episode.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn constrained_rounds(
        &mut self,
        index: u32,
        mut out: Outcome,
        dynamics: &Dynamics,
        m0: &DVector<f64>,
        s0: &DMatrix<f64>,
        risk: f64,
    ) -> Result<Outcome> {
        let Some(mut pen) = self.search_penalty.clone() else {
            return Ok(out);
        };
        let mut last_excess = f64::INFINITY;
        for round in 0..=self.cfg.constraints.rounds {
            let pred = self.violations(&out.x, dynamics, m0, s0, risk, &pen)?;
            let excess = pen.worst_excess(&pred.violation);
            // the multipliers learn from every search, also a feasible one (they fall back
            // towards 0 where a constraint is slack)
            pen.update(&pred.violation);
            // met to a tenth of δ: a search cannot place a probability on δ more finely than
            // its own tolerances, and a ρ grown for such a miss only stiffens later searches
            if excess <= EXCESS_TOL || round == self.cfg.constraints.rounds {
                break;
            }
            if excess > 0.25 * last_excess {
                pen.rho = (pen.rho * 4.0).min(RHO_MAX);
            }
            last_excess = excess;
            self.search_penalty = Some(pen.clone());
            let budget = self.cfg.learning.max_evals.div_ceil(2);
            let (next, _) = self.optimise(
                index,
                &out.x,
                dynamics,
                m0,
                s0,
                budget,
                "keeping the limits",
                risk,
            )?;
            out.iters += next.iters;
            out.evals += next.evals;
            out.calls += next.calls;
            out.resets += next.resets;
            out.x = next.x;
            out.stop = next.stop;
        }
        self.search_penalty = Some(pen);
        Ok(out)
    }

    /// The multipliers to record with the episode.
    pub(super) fn multipliers(&self) -> Option<Multipliers> {
        self.search_penalty.as_ref().map(|p| Multipliers {
            lambda: p.lambda.clone(),
            rho: p.rho,
        })
    }
}
