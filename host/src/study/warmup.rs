//! The warm-up stage of a policy search, while the target has not been reached: minimise J
//! under a cost widened by `learning.warmup-scale`, widen further while J is flat, and restart
//! from random policies (always, or only when the search stalls: `learning.restart-always`),
//! keeping the lowest J (docs/benchmarks-history.md, issue 12); a stuck first arrival
//! (`learning.stuck-after`) searches like one before it, leaving the warm-up in stages.

use super::config::StudyConfig;
use super::episode::Controller;
use super::optimise::{EpisodeSearch, Problem, configure_cost, optimise};
use super::run::Study;
use crate::plugin::task::Task;
use crate::plugin::{CostPlugin, PolicyPlugin};
use anyhow::Result;
use pilco_core::optim::{Outcome, Stop};
use pilco_core::predict::{Dynamics, value};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Each widening of a flat warm-up multiplies the cost's scales by this.
const WIDEN: f64 = 3.0;

/// The kept outcome of the warm-up stage.
pub(super) struct WarmUp {
    pub x: Vec<f64>,
    /// J at its start (under its cost).
    pub j_start: f64,
    /// Its factor on the task's scales.
    pub factor: f64,
    /// Which search it was: 0 from the previous policy, k from the k-th random restart.
    pub restarts: usize,
    /// L-BFGS memory resets over all its searches.
    pub resets: usize,
}

/// The 5 % by which a learning episode must beat the lowest cost before it not to count as
/// stuck (`learning.stuck-after`), relative to that cost's magnitude.
const STUCK_GAIN: f64 = 0.05;

impl Study {
    /// Whether the first arrival is stuck (`learning.stuck-after` = k): no episode has settled
    /// in the target region, at least max(3, k + 1) learning episodes ran, and none of the last
    /// k cost less than the lowest cost before them by `STUCK_GAIN` of its magnitude.
    pub(super) fn stuck(&self) -> bool {
        let k = self.cfg.learning.stuck_after;
        if k == 0 || self.episodes.iter().any(|e| e.settle_step.is_some()) {
            return false;
        }
        let costs: Vec<f64> = (self.episodes.iter())
            .filter(|e| e.controller != Controller::Random)
            .map(|e| e.cost)
            .collect();
        let n = costs.len();
        if n < (k + 1).max(3) {
            return false;
        }
        let best = costs[..n - k].iter().copied().fold(f64::INFINITY, f64::min);
        let bar = best - STUCK_GAIN * best.abs();
        costs[n - k..].iter().all(|&c| c >= bar)
    }

    /// The warm-up stage: minimise J under the widened cost from `start`, widening further while
    /// J is flat there; then search again from `learning.restarts` random policies — in the
    /// first learning episode always with `restart-always` (a search that converged may sit in
    /// a slow local optimum), else only while the searches stall (stop within a fifth of their
    /// iterations, e.g. a policy that stops short and creeps). Candidates are compared by J
    /// under the cost at `warmup-scale`; the lowest wins (the first of equals). Searches that
    /// all run anyway (the first episode's) run two at a time, the second on sibling instances
    /// of the policy and the cost: the same searches, so the same bits, in less wall time.
    pub(super) fn warm_up(
        &mut self,
        ep: &EpisodeSearch<'_>,
        start: &[f64],
        dynamics: &Dynamics,
    ) -> Result<WarmUp> {
        let index = ep.index;
        let budget = warm_up_budget(&self.cfg);
        // the first policy search (on the random episodes' data, the cheapest) restarts even
        // when it converged; later warm-ups only when they stall
        let always =
            self.cfg.learning.restart_always && self.episodes.iter().all(|e| e.learned.is_none());
        let restarts = self.cfg.learning.restarts;
        let from = |study: &mut Study, restart: usize| -> Result<Vec<f64>> {
            if restart == 0 {
                return Ok(start.to_vec());
            }
            let seed = study
                .cfg
                .seed
                .wrapping_mul(0x9e37_79b9_7f4a_7c15)
                .wrapping_add(((index as u64) << 16) | restart as u64);
            Ok(study.policy.init_params(seed)?)
        };
        let mut found: Vec<Candidate> = Vec::new();
        if always && restarts > 0 && rayon::current_num_threads() > 1 {
            let starts = (0..=restarts)
                .map(|r| from(self, r))
                .collect::<Result<Vec<_>>>()?;
            let (mut policy2, mut cost2) = (self.policy.sibling()?, self.cost.sibling()?);
            let mut pr = Problem::new(ep, dynamics, &self.task, self.horizon, &self.cfg, true);
            pr.penalty = self.search_penalty.clone();
            pr.progress_file = Some(self.folder.dir.join(super::progress::PROGRESS_FILE));
            pr.twin = false; // both cores are busy with the searches
            let pr = pr;
            let (cfg, task) = (&self.cfg, &self.task);
            let next = AtomicUsize::new(0);
            let slots: Vec<Mutex<Option<Result<Candidate>>>> =
                starts.iter().map(|_| Mutex::new(None)).collect();
            let work = |policy: &mut PolicyPlugin, cost: &mut CostPlugin| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(x) = starts.get(k) else { break };
                let c = search_from(&pr, cfg, task, policy, cost, x, budget);
                *slots[k].lock().expect("a search panicked") = Some(c);
            };
            std::thread::scope(|sc| {
                let (policy, cost) = (&mut self.policy, &mut self.cost);
                let h = sc.spawn(|| work(policy, cost));
                work(&mut policy2, &mut cost2);
                h.join().expect("a warm-up search panicked");
            });
            for slot in slots {
                found.push(
                    slot.into_inner()
                        .expect("a search panicked")
                        .expect("every search ran")?,
                );
            }
            // the siblings' calls count as the study's plugins' calls
            self.policy.absorb(policy2);
            self.cost.absorb(cost2);
        } else {
            for restart in 0..=restarts {
                let x = from(self, restart)?;
                let mut pr = Problem::new(
                    ep,
                    dynamics,
                    &self.task,
                    self.horizon,
                    &self.cfg,
                    self.quiet,
                );
                pr.penalty = self.search_penalty.clone();
                pr.progress_file = Some(self.folder.dir.join(super::progress::PROGRESS_FILE));
                let c = search_from(
                    &pr,
                    &self.cfg,
                    &self.task,
                    &mut self.policy,
                    &mut self.cost,
                    &x,
                    budget,
                )?;
                let stalled = c.stalled(self.cfg.learning.max_iters);
                found.push(c);
                if !stalled && !always {
                    break;
                }
            }
        }
        self.configure_cost(None)?;
        let resets = found.iter().map(|c| c.resets).sum();
        let mut best = 0;
        for (k, c) in found.iter().enumerate() {
            if c.j_cmp < found[best].j_cmp {
                best = k;
            }
        }
        let c = found.swap_remove(best);
        Ok(WarmUp {
            x: c.out.x,
            j_start: c.j0,
            factor: c.factor,
            restarts: best,
            resets,
        })
    }

    /// The `n` stages between the warm-up's cost (at `factor`) and the task's
    /// (`learning.warmup-stages`, at least 2 when stuck): searches from `x` under the scales
    /// × factor^((n−k)/n), k = 1..n−1, each with the warm-up's budget and from the last one's
    /// policy. Returns the last policy, the L-BFGS memory resets and per stage [factor,
    /// objective at its end]; the cost is left configured as the task's.
    pub(super) fn leave_warm_up(
        &mut self,
        ep: &EpisodeSearch<'_>,
        dynamics: &Dynamics,
        mut x: Vec<f64>,
        factor: f64,
        n: usize,
    ) -> Result<(Vec<f64>, usize, Vec<[f64; 2]>)> {
        let budget = warm_up_budget(&self.cfg);
        let mut resets = 0;
        let mut stages = Vec::new();
        for k in 1..n {
            let f = factor.powf((n - k) as f64 / n as f64);
            configure_cost(&mut self.cost, &self.cfg, &self.task, Some(f))?;
            let (out, _) = self.optimise(ep, dynamics, &x, budget, "warm-up")?;
            resets += out.resets;
            stages.push([f, out.f]);
            x = out.x;
        }
        if n > 1 {
            self.configure_cost(None)?;
        }
        Ok((x, resets, stages))
    }
}

/// The evaluations of one warm-up search (and of each stage after it): half a search's.
fn warm_up_budget(cfg: &StudyConfig) -> usize {
    (cfg.learning.max_evals / 2).max(1)
}

/// One warm-up search and what the choice between them needs.
struct Candidate {
    out: Outcome,
    /// L-BFGS memory resets, over the widened searches too.
    resets: usize,
    /// J at its start, under its cost.
    j0: f64,
    factor: f64,
    /// J of its outcome under the cost at `warmup-scale`.
    j_cmp: f64,
}

impl Candidate {
    /// Stopped early for want of progress (within a fifth of the iterations).
    fn stalled(&self, max_iters: usize) -> bool {
        matches!(
            self.out.stop,
            Stop::LineSearchFailed | Stop::NoProgress | Stop::GradientSmall
        ) && self.out.iters * 5 < max_iters
    }
}

/// Search from `from` under the warm-up cost, widened while J is flat, on `policy` and `cost`.
fn search_from(
    pr: &Problem<'_>,
    cfg: &StudyConfig,
    task: &Task,
    policy: &mut PolicyPlugin,
    cost: &mut CostPlugin,
    from: &[f64],
    budget: usize,
) -> Result<Candidate> {
    let base = cfg.learning.warmup_scale;
    let mut factor = base;
    let mut resets = 0;
    let (out, j0) = loop {
        configure_cost(cost, cfg, task, Some(factor))?;
        let (out, j0) = optimise(pr, policy, cost, from, budget, "warm-up", 0.0)?;
        resets += out.resets;
        // flat: the policy keeps the predictions where even this cost is saturated (e.g. a
        // first policy pushing away from the target), so L-BFGS stops at once
        let flat = out.iters == 0 || j0 - out.f <= 1e-3 * j0.abs().max(1.0);
        if flat && factor < base * WIDEN.powi(cfg.learning.warmup_widen as i32) {
            factor *= WIDEN;
            continue;
        }
        break (out, j0);
    };
    let j_cmp = if factor == base {
        out.f
    } else {
        configure_cost(cost, cfg, task, Some(base))?;
        let (h, gamma) = (pr.horizon, pr.learning.gamma);
        value(
            &out.x,
            pr.m0,
            pr.s0,
            pr.layout,
            pr.dynamics,
            policy,
            cost,
            h,
            gamma,
            false,
        )?
        .j
    };
    Ok(Candidate {
        out,
        resets,
        j0,
        factor,
        j_cmp,
    })
}
