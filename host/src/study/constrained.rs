//! The chance-constrained policy search: every search of an episode minimises J plus the
//! limits' augmented-Lagrangian term (`pilco_core::predict::limits`); after the episode's
//! search, while the prediction still leaves a limit with more than its δ at some step, the
//! multipliers are updated (λ ← max(0, λ + ρ g)), ρ grows when the violation did not shrink
//! enough, and the search runs again from where it stopped. The multipliers λ are kept in the
//! episode's record and carried to the next episode (a resumed run reads them back, so it goes
//! on bit for bit). Without a hard limit ρ starts each episode from `[constraints] rho` again:
//! a ρ grown by one episode's rounds (×64 by learning episode 3 of seed 407 under v-max 4) left
//! every later search so stiff that the slow policy the penalty had pushed it to stayed (a
//! 2.4 m/s cruise, 24 steps for 18, in 11 episodes, each search ending in a failed line
//! search). With a hard limit ρ is carried on: restarted, the car drove into its emergency
//! stop in five episodes of one simulation run (heavy car, seed 12), which a stiff penalty had
//! kept it from. Before the first learning episode there is no model: the random episode
//! is not constrained (its exits are reported). When the search keeps the limits, the last
//! learned policies are predicted on the new model too and one that keeps them at a lower J
//! runs instead (a search pushed off an infeasible start can end in a slow local optimum);
//! when no search kept a hard limit, the one predicted to leave it least.

use super::episode::Multipliers;
use super::optimise::EpisodeSearch;
use super::run::Study;
use anyhow::Result;
use pilco_core::optim::Outcome;
use pilco_core::predict::{Dynamics, Penalty};

/// The largest ρ the updates reach.
const RHO_MAX: f64 = 1e5;

/// A constraint counts as met when no step's probability exceeds its δ by more than this
/// fraction of δ.
const EXCESS_TOL: f64 = 0.1;

/// How much stiffer the first penalty is with a hard limit in force.
const HARD_RHO_FACTOR: f64 = 10.0;

/// Earlier learned policies a search that keeps no hard limit may fall back to.
const FALLBACK_POLICIES: usize = 5;

/// Learning episodes whose prediction errors widen the limits' predicted variances.
pub const CALIBRATION_EPISODES: usize = 2;

impl Study {
    /// The penalty the episode's searches add: the multipliers carried from the last learning
    /// episode (or the run's first ones); None without limits or with `[constraints]` off.
    pub(super) fn penalty_for_search(&self) -> Option<Penalty> {
        if self.limits.is_empty() || !self.cfg.constraints.enabled {
            return None;
        }
        // a hard limit (a wall) must hold from the first learning episode on: its penalty
        // starts stiffer than a soft one's
        let hard = self.limits.iter().any(|l| l.limit.hard);
        let rho = self.cfg.constraints.rho * if hard { HARD_RHO_FACTOR } else { 1.0 };
        if let Some(p) = &self.search_penalty {
            let mut p = p.clone();
            p.extra_var = self.missed_variance();
            if !hard {
                p.rho = rho;
            }
            return Some(p);
        }
        let limits = self.limits.iter().map(|l| l.state_limit()).collect();
        let mut pen = Penalty::new(limits, self.horizon, rho);
        pen.extra_var = self.missed_variance();
        let stored = self
            .episodes
            .iter()
            .rev()
            .find_map(|e| e.learned.as_ref().and_then(|l| l.multipliers.as_ref()));
        if let Some(m) = stored
            && m.lambda.len() == pen.lambda.len()
        {
            pen.lambda = m.lambda.clone();
            if hard {
                pen.rho = m.rho;
            }
        }
        Some(pen)
    }

    /// Per limit in force, the variance the model's predictions missed on its entry near the
    /// limit over the last [`CALIBRATION_EPISODES`] learning episodes: the mean of
    /// e_t² − s_t, at least 0, over the steps whose predicted mean was within one task scale of
    /// a bound and that the policy drove (before the stabiliser took over: its controls are not
    /// the prediction's); e_t = x_t − m_t (x the noise-free state where the plant reports it,
    /// m_t, s_t the prediction the episode's policy was searched on). A prediction sure of a
    /// plant it does not know (a mass that changes from episode to episode) would otherwise
    /// keep its limits only on paper. For a soft limit the steps whose plant ended more than a
    /// task scale further from the bound than predicted are left out: such an error says how
    /// badly the model knows the way away from the limit, not how far past it the plant may go
    /// (a first model that did not know the brakes, its predicted speed still at the limit
    /// while the mass slowed down, measured 1 m/s of missed spread at seed 506 under v-max 3,
    /// and the next two searches found no moving policy feasible and stood still; counting
    /// only the errors towards the bound, twice their semi-variance, freed it too but let the
    /// speed past the limit in 5 % of the episodes instead of 1–4 %). A hard limit keeps every
    /// error as margin.
    pub(super) fn missed_variance(&self) -> Vec<f64> {
        let recent: Vec<_> = self
            .episodes
            .iter()
            .rev()
            .filter(|e| e.learned.is_some())
            .take(CALIBRATION_EPISODES)
            .collect();
        self.limits
            .iter()
            .map(|l| {
                let k = l.limit.entry;
                let scale = self.task.scales[k];
                // the side of the bound the predicted mean m is near (+1 upper, −1 lower)
                let towards = |m: f64| {
                    let near = |b: Option<f64>| b.is_some_and(|b| (m - b).abs() <= scale);
                    match (near(l.limit.lower), near(l.limit.upper)) {
                        (_, true) => Some(1.0),
                        (true, false) => Some(-1.0),
                        (false, false) => None,
                    }
                };
                let hard = l.limit.hard;
                let (mut sum, mut n) = (0.0, 0usize);
                for e in &recent {
                    let lr = e.learned.as_ref().expect("filtered");
                    let xs = e.truth.as_ref().unwrap_or(&e.states);
                    let steps = xs
                        .len()
                        .min(lr.predicted_mean.len())
                        .min(lr.predicted_var.len());
                    for t in 1..steps {
                        if e.stabilized.get(t - 1).copied().unwrap_or(true) {
                            break;
                        }
                        let m = lr.predicted_mean[t][k];
                        if let Some(side) = towards(m) {
                            let d = xs[t][k] - m;
                            // (side · d ≤ −scale: a scale or more further from the bound)
                            if hard || side * d > -scale {
                                sum += d * d - lr.predicted_var[t][k];
                                n += 1;
                            }
                        }
                    }
                }
                if n > 0 {
                    (sum / n as f64).max(0.0)
                } else if l.limit.hard {
                    // nothing to calibrate against yet (the first learning episode, on a model
                    // of one random episode): keep a hard limit a task scale further in
                    scale * scale
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// The prediction's probability of leaving each limit at each step under `pen`.
    pub(super) fn violations(
        &mut self,
        ep: &EpisodeSearch<'_>,
        dynamics: &Dynamics,
        x: &[f64],
        pen: &Penalty,
    ) -> Result<pilco_core::predict::Prediction> {
        self.objective(ep, dynamics, Some(pen.clone())).eval(
            x,
            false,
            pilco_core::predict::Threads::One,
        )
    }

    /// After the episode's search `out`: update the multipliers and search again while a
    /// constraint is violated (at most `[constraints] rounds` times, twice that with a hard
    /// limit in force); returns the round's outcome whose prediction leaves the limits least
    /// (the last one when several keep them) — or an earlier learned policy the new model
    /// predicts to keep them at a lower J (then true) — and keeps the multipliers for the next
    /// episode.
    pub(super) fn constrained_rounds(
        &mut self,
        ep: &EpisodeSearch<'_>,
        dynamics: &Dynamics,
        mut out: Outcome,
    ) -> Result<(Outcome, bool)> {
        let Some(mut pen) = self.search_penalty.clone() else {
            return Ok((out, false));
        };
        let mut earlier = false;
        let hard = self.limits.iter().any(|l| l.limit.hard);
        let rounds = self.cfg.constraints.rounds * if hard { 2 } else { 1 };
        let mut last_excess = f64::INFINITY;
        // the least violating outcome so far: (its excess, its J, its x)
        let mut best: Option<(f64, f64, Vec<f64>)> = None;
        for round in 0..=rounds {
            let pred = self.violations(ep, dynamics, &out.x, &pen)?;
            let excess = pen.worst_excess(&pred.violation);
            if best.as_ref().is_none_or(|(e, _, _)| {
                excess.max(EXCESS_TOL) < e.max(EXCESS_TOL) || excess <= EXCESS_TOL
            }) {
                best = Some((excess, pred.j, out.x.clone()));
            }
            // the multipliers learn from every search, also a feasible one (they fall back
            // towards 0 where a constraint is slack)
            pen.update(&pred.violation);
            // met to a tenth of δ: a search cannot place a probability on δ more finely than
            // its own tolerances, and a ρ grown for such a miss only stiffens later searches
            if excess <= EXCESS_TOL || round == rounds {
                break;
            }
            if excess > 0.25 * last_excess {
                pen.rho = (pen.rho * 4.0).min(RHO_MAX);
            }
            last_excess = excess;
            self.search_penalty = Some(pen.clone());
            let budget = self.cfg.learning.max_evals.div_ceil(2);
            let (next, _) = self.optimise(ep, dynamics, &out.x, budget, "keeping the limits")?;
            out.iters += next.iters;
            out.evals += next.evals;
            out.calls += next.calls;
            out.resets += next.resets;
            out.x = next.x;
            out.stop = next.stop;
        }
        if let Some((excess, j, x)) = best {
            out.x = x;
            if excess <= EXCESS_TOL {
                // the search keeps the limits, but a search pushed off an infeasible start
                // can land in a slow local optimum (a cruise far below the limit, a policy
                // that chatters): an earlier policy the new model predicts to keep them at a
                // lower J runs instead
                if let Some(x) = self.better_feasible_policy(ep, dynamics, j, &pen)? {
                    out.x = x;
                    earlier = true;
                }
            } else if hard {
                // no search kept a hard limit: an earlier policy that the new model predicts
                // to keep it better runs instead
                if let Some(x) = self.safer_policy(ep, dynamics, excess, &pen)? {
                    out.x = x;
                }
            }
        }
        self.search_penalty = Some(pen);
        Ok((out, earlier))
    }

    /// Among the last [`FALLBACK_POLICIES`] learned policies, the one the new model predicts
    /// to keep the limits (to [`EXCESS_TOL`]) at the lowest J, if that J is below `j`.
    fn better_feasible_policy(
        &mut self,
        ep: &EpisodeSearch<'_>,
        dynamics: &Dynamics,
        j: f64,
        pen: &Penalty,
    ) -> Result<Option<Vec<f64>>> {
        let mut best: Option<(f64, Vec<f64>)> = None;
        for x in self.earlier_policies() {
            let pred = self.violations(ep, dynamics, &x, pen)?;
            if pen.worst_excess(&pred.violation) <= EXCESS_TOL
                && pred.j < best.as_ref().map_or(j, |(b, _)| *b)
            {
                best = Some((pred.j, x));
            }
        }
        Ok(best.map(|(_, x)| x))
    }

    /// The last [`FALLBACK_POLICIES`] learned policies, the latest first.
    fn earlier_policies(&self) -> Vec<Vec<f64>> {
        self.episodes
            .iter()
            .rev()
            .filter_map(|e| e.learned.as_ref().map(|l| l.policy_params.clone()))
            .take(FALLBACK_POLICIES)
            .collect()
    }

    /// Among the last [`FALLBACK_POLICIES`] learned policies, the one the new model predicts
    /// to leave the limits least, if it does so by less than `excess`.
    fn safer_policy(
        &mut self,
        ep: &EpisodeSearch<'_>,
        dynamics: &Dynamics,
        excess: f64,
        pen: &Penalty,
    ) -> Result<Option<Vec<f64>>> {
        let mut best: Option<(f64, Vec<f64>)> = None;
        for x in self.earlier_policies() {
            let e = pen.worst_excess(&self.violations(ep, dynamics, &x, pen)?.violation);
            if e < excess && best.as_ref().is_none_or(|(b, _)| e < *b) {
                best = Some((e, x));
            }
        }
        Ok(best.map(|(_, x)| x))
    }

    /// The multipliers to record with the episode.
    pub(super) fn multipliers(&self) -> Option<Multipliers> {
        self.search_penalty.as_ref().map(|p| Multipliers {
            lambda: p.lambda.clone(),
            rho: p.rho,
        })
    }
}
