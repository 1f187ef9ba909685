//! The warm-up stage of a policy search, while the target has not been reached: minimise J
//! under a cost widened by `learning.warmup-scale`, widen further while J is flat, and restart
//! from random policies (always, or only when the search stalls: `learning.restart-always`),
//! keeping the lowest J (BENCHMARKS.md, issue 12).

use super::learn::Study;
use anyhow::Result;
use pilco_core::optim::Stop;
use pilco_core::predict::{Dynamics, value};
use pilco_gauss::{DMatrix, DVector};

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

impl Study {
    /// The warm-up stage: minimise J under the widened cost from `start`, widening further while
    /// J is flat there; then search again from `learning.restarts` random policies — in the
    /// first learning episode always with `restart-always` (a search that converged may sit in
    /// a slow local optimum), else only while the searches stall (stop within a fifth of their iterations, e.g. a policy
    /// that stops short and creeps). Candidates are compared by J under the cost at
    /// `warmup-scale`; the lowest wins.
    pub(super) fn warm_up(
        &mut self,
        index: u32,
        start: &[f64],
        dynamics: &Dynamics,
        m0: &DVector<f64>,
        s0: &DMatrix<f64>,
    ) -> Result<WarmUp> {
        let budget = (self.cfg.learning.max_evals / 2).max(1);
        let base = self.cfg.learning.warmup_scale;
        let (h, gamma) = (self.horizon, self.cfg.learning.gamma);
        let mut best: Option<(f64, WarmUp)> = None;
        // the first policy search (on the random episodes' data, the cheapest) restarts even
        // when it converged; later warm-ups only when they stall
        let always =
            self.cfg.learning.restart_always && self.episodes.iter().all(|e| e.learned.is_none());
        let mut resets = 0;
        for restart in 0..=self.cfg.learning.restarts {
            let from = if restart == 0 {
                start.to_vec()
            } else {
                let seed = self
                    .cfg
                    .seed
                    .wrapping_mul(0x9e37_79b9_7f4a_7c15)
                    .wrapping_add(((index as u64) << 16) | restart as u64);
                self.policy.init_params(seed)?
            };
            let mut factor = base;
            let (out, j0) = loop {
                self.configure_cost(Some(factor))?;
                let (out, j0) =
                    self.optimise(index, &from, dynamics, m0, s0, budget, "warm-up", 0.0)?;
                resets += out.resets;
                // flat: the policy keeps the predictions where even this cost is saturated
                // (e.g. a first policy pushing away from the target), so L-BFGS stops at once
                let flat = out.iters == 0 || j0 - out.f <= 1e-3 * j0.abs().max(1.0);
                if flat && factor < base * WIDEN.powi(self.cfg.learning.warmup_widen as i32) {
                    factor *= WIDEN;
                    continue;
                }
                break (out, j0);
            };
            let j_cmp = if factor == base {
                out.f
            } else {
                self.configure_cost(Some(base))?;
                let (policy, cost, layout) = (&mut self.policy, &mut self.cost, &self.task.layout);
                value(
                    &out.x, m0, s0, layout, dynamics, policy, cost, h, gamma, false,
                )?
                .j
            };
            let stalled = matches!(
                out.stop,
                Stop::LineSearchFailed | Stop::NoProgress | Stop::GradientSmall
            ) && out.iters * 5 < self.cfg.learning.max_iters;
            let w = WarmUp {
                x: out.x,
                j_start: j0,
                factor,
                restarts: restart,
                resets: 0,
            };
            if best.as_ref().is_none_or(|(j, _)| j_cmp < *j) {
                best = Some((j_cmp, w));
            }
            if !stalled && !always {
                break;
            }
        }
        self.configure_cost(None)?;
        let (_, mut w) = best.expect("at least one warm-up search");
        w.resets = resets;
        Ok(w)
    }
}
