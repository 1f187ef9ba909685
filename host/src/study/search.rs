//! Policy search for one episode: train the GP model on all data so far, then minimise the
//! predicted long-term cost J(p) with L-BFGS on analytic gradients (first under the warm-up cost
//! while the target has not been reached, then under the configured cost).

use super::episode::Learned;
use super::model_check::unmoved;
use super::optimise::{EpisodeSearch, Problem, configure_cost, optimise};
use super::run::Study;
use anyhow::{Result, anyhow};
use pilco_core::predict::Dynamics;
use pilco_gauss::{DMatrix, DVector};
use std::time::Instant;

impl Study {
    /// Train the model and optimise the policy for episode `index`.
    pub(super) fn learn(&mut self, index: u32) -> Result<Learned> {
        let d = self.info.state.len();
        let (x, y, prior_from) = self.data();
        let layout = &self.task.layout;
        let names: Vec<String> = layout
            .model_inputs
            .iter()
            .map(|&i| self.task.entries[i].name.clone())
            .chain(self.info.control.iter().map(|v| v.name.clone()))
            .collect();
        let outs: Vec<String> = (0..d)
            .map(|k| {
                if layout.differences.contains(&k) {
                    format!("change of {}", self.task.names[k])
                } else {
                    format!("next {}", self.task.names[k])
                }
            })
            .collect();
        pilco_core::gp::check_data(&x, &y, &names, &outs)?;
        let last = self.episodes.iter().rev().find_map(|e| e.learned.as_ref());
        let nin = names.len();
        let warm = last.map(|l| DMatrix::from_column_slice(nin + 2, d, &l.gp_hyp));
        let t_gp = Instant::now();
        let gp_cfg = self.cfg.gp_config();
        // with `gp.prior-noise`, the prior transitions are a second source with their own
        // noise level, trained with the hyper-parameters
        let warm_prior = last.map(|l| l.gp_prior_noise.clone()).unwrap_or_default();
        let sourced = prior_from.filter(|_| self.cfg.gp.prior_noise);
        let fit = |warm: Option<&DMatrix<f64>>| {
            let prior = sourced.map(|from| pilco_core::gp::Sourced {
                from,
                warm: (warm.is_some() && !warm_prior.is_empty()).then_some(&warm_prior[..]),
            });
            pilco_core::gp::fit_sourced(&x, &y, warm, prior, &gp_cfg)
                .map_err(|e| anyhow!("training the GP model for episode {index}: {e}"))
        };
        let (gp, mut rep) = fit(warm.as_ref())?;
        let mut gp_seconds = t_gp.elapsed().as_secs_f64();
        let mut dynamics = Dynamics { gp };
        let start = match (last, &self.init_policy) {
            (Some(l), _) => l.policy_params.clone(),
            (None, Some(p)) => p.params.clone(),
            (None, None) => self.policy.init_params(self.cfg.seed)?,
        };
        let m0 = DVector::from_column_slice(&self.info.initial_state.mean);
        let s0_declared = DMatrix::from_column_slice(d, d, &self.info.initial_state.cov);
        // a stuck first arrival searches as one before it (with the warm-up in stages)
        let stuck = self.stuck();
        let reached = self.reached() && !stuck;
        // once the target was reached, the searches plan from the widened start: before, a
        // wider start only hides the first way there (the cart-pole of seed 25 never swung up
        // with it); the model check judges the model against an episode that started from the
        // declared start
        let widen = if reached {
            self.cfg.learning.start_widen
        } else {
            1.0
        };
        let s0 = &s0_declared * widen; // (× 1 keeps every bit)
        // the variance term guards a policy that reaches the target against exploiting the
        // model's errors; before that it would only hold the plant where it is well known
        let risk = if reached { self.cfg.learning.risk } else { 0.0 };
        let ep = EpisodeSearch {
            index,
            m0: &m0,
            s0: &s0,
            s0_declared: &s0_declared,
            risk,
        };
        let (kept, gp_refit) = if reached && self.cfg.learning.model_check > 0.0 {
            let t = Instant::now();
            let refit = || fit(None);
            let c =
                self.check_model(&ep, &start, &mut dynamics, &mut rep, warm.is_some(), refit)?;
            gp_seconds += t.elapsed().as_secs_f64();
            c
        } else {
            (None, false)
        };
        // the limits' multipliers for this episode's searches (carried, or read back on resume)
        self.search_penalty = self.penalty_for_search();
        let t_opt = Instant::now();
        let (pol0, cost0) = (self.policy.call_stats().1, self.cost.call_stats().1);
        // Warm-up: while the policy has not brought the plant into the target region, a narrow
        // cost is flat where the predictions are (its gradient vanishes far from the target);
        // optimise under the warm-up cost settings first, then under the configured ones.
        // (its configuration was checked against the cost plugin when the study was set up)
        let warmup = self.cfg.warmup_enabled() && !reached;
        let mut start = start;
        let mut j_start = f64::NAN;
        let mut resets = 0;
        let mut warmup_factor = None;
        let mut warmup_restarts = 0;
        let mut warmup_stages = Vec::new();
        if warmup {
            let w = self.warm_up(&ep, &start, &dynamics)?;
            resets += w.resets;
            j_start = w.j_start;
            warmup_factor = Some(w.factor);
            warmup_restarts = w.restarts;
            let n = match stuck {
                true => self.cfg.learning.warmup_stages.max(2),
                false => self.cfg.learning.warmup_stages,
            };
            let (x, r, stages) = self.leave_warm_up(&ep, &dynamics, w.x, w.factor, n)?;
            start = x;
            resets += r;
            warmup_stages = stages;
        }
        // the start split into a mixture where moment matching from all of it misjudges J
        let split = match &kept {
            None => self.start_split(&ep, &dynamics, &start)?,
            Some(_) => None,
        };
        self.search_split = split
            .as_ref()
            .map(|s| s.components.clone())
            .unwrap_or_default();
        let searched = match &kept {
            Some(k) => Ok((unmoved(&k.params), k.j_last)),
            None => self.optimise(
                &ep,
                &dynamics,
                &start,
                self.cfg.learning.max_evals,
                "optimising",
            ),
        };
        self.search_split.clear();
        let (out, j0) = searched?;
        if j_start.is_nan() {
            j_start = j0;
        }
        let (out, earlier) = if kept.is_none() {
            self.constrained_rounds(&ep, &dynamics, out)?
        } else {
            (out, false)
        };
        let opt_seconds = t_opt.elapsed().as_secs_f64();
        let (policy_call_seconds, cost_call_seconds) = (
            self.policy.call_stats().1 - pol0,
            self.cost.call_stats().1 - cost0,
        );
        let penalty = self.search_penalty.clone();
        let mut objective = self.objective(&ep, &dynamics, penalty);
        // J as the search judged it: of the split or widened start, if so (the predicted
        // trajectory below is the declared start's)
        let j_widened = if widen == 1.0 {
            None
        } else {
            let j = objective
                .eval(&out.x, false, pilco_core::predict::Threads::One)?
                .j;
            objective.s0 = &s0_declared;
            Some(j)
        };
        let pred = objective.eval(&out.x, false, pilco_core::predict::Threads::One)?;
        objective.s0 = &s0;
        let j_final = match &split {
            Some(s) if !s.components.is_empty() => {
                objective
                    .eval_mixture(
                        &s.components,
                        &out.x,
                        false,
                        pilco_core::predict::Threads::One,
                    )?
                    .j
            }
            _ => j_widened.unwrap_or(pred.j),
        };
        let learned = Learned {
            gp_hyp: rep.hyp.clone(),
            gp_nlml: rep.nlml.clone(),
            gp_sparse: rep.sparse,
            gp_points: rep.n,
            gp_inducing: rep.inducing.clone(),
            gp_prior_noise: rep.prior_noise.clone(),
            policy_params: out.x.clone(),
            j_start,
            j_final,
            opt_iters: out.iters,
            opt_evals: out.evals,
            opt_calls: out.calls,
            opt_stop: match kept {
                Some(_) => "ModelCheck".into(),
                None if earlier => "EarlierPolicy".into(),
                None => format!("{:?}", out.stop),
            },
            model_check: kept.as_ref().map(|k| k.ratio),
            start_split: split
                .as_ref()
                .map(|s| s.columns.clone())
                .unwrap_or_default(),
            start_split_change: split.map(|s| s.change).unwrap_or_default(),
            gp_refit,
            opt_resets: resets + out.resets,
            warmup_factor,
            warmup_restarts,
            warmup_stages,
            stuck,
            predicted_mean: pred
                .means
                .iter()
                .map(|m| m.iter().copied().collect())
                .collect(),
            predicted_var: pred
                .covs
                .iter()
                .map(|s| (0..d).map(|k| s[(k, k)]).collect())
                .collect(),
            predicted_cost: pred.cost_mean.clone(),
            gp_seconds,
            opt_seconds,
            policy_call_seconds,
            cost_call_seconds,
            predicted_violation: pred
                .violation
                .iter()
                .map(|v| v.iter().cloned().fold(0.0, f64::max))
                .collect(),
            multipliers: self.multipliers(),
        };
        // a non-finite prediction cannot be saved and means the search went wrong: say so
        // before running the policy on the plant
        learned
            .check_finite()
            .map_err(|e| anyhow!("the policy search of episode {index} produced {e}"))?;
        // (under limits the search minimises J plus the penalty: J itself may rise; after a
        // warm-up, j_start is J under the widened cost, so the search under the task's cost is
        // judged from its own start, j0)
        if kept.is_none() && self.search_penalty.is_none() {
            self.note_if_search_stalls(index, j0, learned.j_final);
        }
        Ok(learned)
    }

    /// A search that did not lower J twice in a row, with a policy or cost that never passed
    /// `conform` here: say so once, and name the command (a wrong Jacobian looks like this).
    fn note_if_search_stalls(&mut self, index: u32, j_start: f64, j_final: f64) {
        use crate::plugin::Role;
        self.stalled = if j_final < j_start {
            0
        } else {
            self.stalled + 1
        };
        if self.stalled < 2 || self.stall_noted {
            return;
        }
        self.stall_noted = true;
        let unchecked: Vec<String> = [
            (Role::Policy, self.policy.file()),
            (Role::Cost, self.cost.file()),
        ]
        .iter()
        .filter(|(role, f)| !crate::conform::record::conformed(&f.hash, *role))
        .map(|(role, f)| {
            format!(
                "`pilco-host conform {} --plant {}` ({role})",
                f.path.display(),
                self.plant.file().path.display()
            )
        })
        .collect();
        if !unchecked.is_empty() {
            eprintln!(
                "note: episode {index}: the policy search did not lower J in two episodes running ({j_start:.4} -> {j_final:.4}); a wrong Jacobian in a plugin looks like this, and these have not passed conformance on this machine: {}",
                unchecked.join(", ")
            );
        }
    }

    /// (Re)configure the cost plugin: for the warm-up, with the task's scales widened by
    /// `factor` and `learning.warmup-cost` over `[cost]`; else (None) with `[cost]`.
    pub(super) fn configure_cost(&mut self, warmup: Option<f64>) -> Result<()> {
        configure_cost(&mut self.cost, &self.cfg, &self.task, warmup)
    }

    /// Minimise J from `start` with at most `budget` evaluations on the study's own plugin
    /// instances; returns the outcome and J at the start.
    pub(super) fn optimise(
        &mut self,
        ep: &EpisodeSearch<'_>,
        dynamics: &Dynamics,
        start: &[f64],
        budget: usize,
        label: &str,
    ) -> Result<(pilco_core::optim::Outcome, f64)> {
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
        pr.split = &self.search_split;
        optimise(
            &pr,
            &mut self.policy,
            &mut self.cost,
            start,
            budget,
            label,
            ep.risk,
        )
    }
}
