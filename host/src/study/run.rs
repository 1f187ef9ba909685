//! The study and its run, the learning loop: random episode(s), then per episode {train the
//! GP on all data, optimise the policy on the model's long-term prediction (`search.rs`), run
//! it on the plant, save the episode}.
//! Every random draw is keyed by (seed, episode) and every learning step starts from what the
//! saved episodes hold, so a resumed run continues exactly as an uninterrupted one.

use super::config::StudyConfig;
use super::episode::{Controller, Episode, discounted, region_steps};
use super::runfolder::RunFolder;
use super::stabilizer::Lqr;
use super::summary::{self, OptimumSummary, RegionSummary, Summary};
use super::transfer::InitPolicy;
use crate::bindings::plant::PlantInfo;
use crate::plugin::task::Task;
use crate::plugin::validate::num;
use crate::plugin::{CostPlugin, PlantPlugin, PolicyPlugin};
use anyhow::{Context, Result, bail};
use pilco_gauss::DMatrix;
use pilco_gauss::rng::Rng;
use std::path::PathBuf;
use std::time::Instant;

/// Paths of the three plugins.
#[derive(Clone, Debug)]
pub struct PluginPaths {
    pub plant: PathBuf,
    pub policy: PathBuf,
    pub cost: PathBuf,
}

/// A study in progress: plugins, configuration, run folder and the episodes so far.
pub struct Study {
    pub cfg: StudyConfig,
    pub folder: RunFolder,
    pub plant: PlantPlugin,
    pub policy: PolicyPlugin,
    pub cost: CostPlugin,
    pub info: PlantInfo,
    /// The plant's task (layout, target, scales).
    pub task: Task,
    /// The target region's half-widths in force.
    pub tolerance: Vec<f64>,
    pub horizon: usize,
    pub episodes: Vec<Episode>,
    /// Episodes cut short (kept in `aborted/`).
    pub aborted: Vec<Episode>,
    /// A policy learned elsewhere (`init-policy`): run in place of the random episodes, and
    /// the start of the first policy search.
    pub init_policy: Option<InitPolicy>,
    pub optimum: Option<OptimumSummary>,
    /// Plugins replaced on resume (from `run.json`).
    pub plugin_changes: Vec<super::runfolder::PluginChange>,
    pub quiet: bool,
    /// Learning episodes in a row whose search did not lower J, and whether that was noted.
    pub(super) stalled: u32,
    pub(super) stall_noted: bool,
    /// The limits in force (the plant's with `[[limit]]` over them).
    pub limits: Vec<super::limits::LimitInForce>,
    /// The constrained search's multipliers, carried from episode to episode (None before the
    /// first learning episode, or without limits).
    pub(super) search_penalty: Option<pilco_core::predict::Penalty>,
    /// The start split for the search under way (empty: the start itself; `start_split`).
    pub(super) search_split: Vec<pilco_core::predict::start::Component>,
    /// Transitions of other runs the model learns from where this run has none (`gp.prior-data`).
    pub prior: Option<super::prior::PriorData>,
}

impl Study {
    /// Number of episodes the configuration asks for.
    pub fn total_episodes(&self) -> usize {
        (self.cfg.random_episodes + self.cfg.learning_episodes) as usize
    }

    fn region(&self) -> RegionSummary {
        let truth = self
            .episodes
            .first()
            .map(|e| e.truth.is_some())
            .unwrap_or(true);
        RegionSummary {
            target: self.task.target.clone(),
            tolerance: self.tolerance.clone(),
            measured_on: if truth { "truth" } else { "observation" }.into(),
        }
    }

    /// The summary of the episodes so far.
    pub fn summary(&self) -> Summary {
        let mut s = summary::build(
            &self.episodes,
            self.optimum.clone(),
            self.region(),
            (self.info.control_min[0], self.info.control_max[0]),
            self.total_episodes(),
        );
        s.plugin_changes = self.plugin_changes.clone();
        s
    }

    /// Transitions of all episodes as the model learns them (see `pilco_core::predict::Layout::transition`):
    /// inputs [model inputs of x_t, u_t], targets the change (or the next value) of each entry.
    /// Also the first row of the prior transitions (`gp.prior-data`; they come after this
    /// run's own), when there are any.
    pub(super) fn data(&self) -> (DMatrix<f64>, DMatrix<f64>, Option<usize>) {
        let layout = &self.task.layout;
        let d = layout.d;
        let extra: &[Episode] = if self.cfg.learning.use_aborted {
            &self.aborted
        } else {
            &[]
        };
        let all: Vec<&Episode> = self.episodes.iter().chain(extra).collect();
        let mut rows: Vec<(&[f64], &[f64], &[f64])> = Vec::new();
        for e in all {
            for t in 0..e.learnable() {
                rows.push((&e.states[t], &e.controls[t], &e.states[t + 1]));
            }
        }
        let own = rows.len();
        // the prior transitions where this run has none near them
        if let Some(p) = &self.prior {
            let own: Vec<(&[f64], &[f64])> = rows.iter().map(|(x, u, _)| (*x, *u)).collect();
            let half: Vec<f64> = (self.info.control_min.iter().zip(&self.info.control_max))
                .map(|(lo, hi)| 0.5 * (hi - lo))
                .collect();
            // as a second source with its own noise (`gp.prior-noise`) every prior transition
            // is kept: where the sources overlap is where the model learns how far to trust it
            let keep = if self.cfg.gp.prior_noise {
                (0..p.states.len()).collect()
            } else {
                p.unvisited(&own, &self.task.scales, &half, self.cfg.gp.prior_radius)
            };
            for i in keep {
                rows.push((&p.states[i], &p.controls[i], &p.next[i]));
            }
        }
        let nin = layout.model_inputs.len() + layout.u;
        let mut x = DMatrix::zeros(rows.len(), nin);
        let mut y = DMatrix::zeros(rows.len(), d);
        for (r, (xt, ut, next)) in rows.iter().enumerate() {
            let (input, target) = layout.transition(xt, ut, next);
            for (k, v) in input.iter().enumerate() {
                x[(r, k)] = *v;
            }
            for (k, v) in target.iter().enumerate() {
                y[(r, k)] = *v;
            }
        }
        let prior_from = (rows.len() > own).then_some(own);
        (x, y, prior_from)
    }

    /// `x` with every angle entry in (target − π, target + π].
    pub(super) fn around_target(&self, x: &[f64]) -> Vec<f64> {
        x.iter()
            .zip(&self.task.target)
            .zip(&self.task.angle)
            .map(|((v, t), a)| if *a { t + wrap(v - t) } else { *v })
            .collect()
    }

    /// A transition x → next for a linear model: angles in the branch around the target, the
    /// next state continuous with the state.
    pub(super) fn transition(&self, x: &[f64], next: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let x0 = self.around_target(x);
        let next = (0..x0.len())
            .map(|k| {
                let step = next[k] - x[k];
                x0[k] + if self.task.angle[k] { wrap(step) } else { step }
            })
            .collect();
        (x0, next)
    }

    /// The stabiliser for the next episode, and its linear model's one-step RMS error near the
    /// target per state entry relative to the region's half-width (None: off, no fit, or too
    /// few transitions near the target to tell). It is used only if every relative error is
    /// within `stabilizer.max-fit-error`.
    fn stabilizer(&self) -> (Option<Lqr>, Option<Vec<f64>>) {
        let s = &self.cfg.stabilizer;
        if !s.enabled {
            return (None, None);
        }
        let tol = &self.tolerance;
        let radius: Vec<f64> = if s.radius.is_empty() {
            tol.iter().map(|t| 2.0 * t).collect()
        } else {
            s.radius.clone()
        };
        let q: Vec<f64> = if s.q.is_empty() {
            tol.iter().map(|t| 1.0 / (t * t)).collect()
        } else {
            s.q.clone()
        };
        let (mut xs, mut us, mut nx) = (Vec::new(), Vec::new(), Vec::new());
        for e in &self.episodes {
            for t in 0..e.learnable() {
                let (x, next) = self.transition(&e.states[t], &e.states[t + 1]);
                xs.push(x);
                us.push(e.controls[t].clone());
                nx.push(next);
            }
        }
        let Some(lqr) = Lqr::fit(
            &xs,
            &us,
            &nx,
            &self.task.target,
            &q,
            s.r,
            &radius,
            &self.info.control_min,
            &self.info.control_max,
        ) else {
            return (None, None);
        };
        let Some(rms) = &lqr.fit_rms else {
            // no transitions near the target yet: the model is not known to hold there
            return (None, None);
        };
        let rel: Vec<f64> = rms.iter().zip(tol).map(|(e, t)| e / t).collect();
        if rel.iter().all(|e| *e <= s.max_fit_error) {
            (Some(lqr), Some(rel))
        } else {
            (None, Some(rel))
        }
    }

    /// Run one episode on the plant with `params` (None: random controls). A failure of the
    /// plant or the policy mid-episode does not lose the data: the episode comes back cut
    /// short, with `aborted` set.
    fn rollout(
        &mut self,
        index: u32,
        params: Option<&[f64]>,
        controller: Controller,
    ) -> Result<Episode> {
        let t0 = Instant::now();
        let (stab, stabilizer_fit) = if params.is_some() {
            self.stabilizer()
        } else {
            (None, None)
        };
        let mut rng = Rng::with_stream(self.cfg.seed, 0x7a3d_0000 + index as u64);
        let (mut states, mut times, mut truth) = (Vec::new(), Vec::new(), None);
        let (mut controls, mut stabilized) = (Vec::new(), Vec::new());
        let mut halted_from = None;
        let mut shield = self.shield();
        let (mut shielded, mut reflect) = (Vec::new(), None::<Vec<f64>>);
        let mut run = || -> Result<()> {
            let obs = self
                .plant
                .reset(self.cfg.seed, index)
                .context("resetting the plant")?;
            states.push(obs.state.clone());
            times.push(obs.time);
            truth = obs.truth.map(|t| vec![t]);
            if obs.halted {
                halted_from = Some(0);
            }
            for t in 0..self.horizon {
                let x = states.last().expect("a state").clone();
                let near = stab
                    .as_ref()
                    .and_then(|l| l.control(&self.around_target(&x)));
                let (mut u, s) = match (params, near) {
                    (Some(_), Some(u)) => (u, true),
                    (Some(p), None) => (
                        self.policy
                            .act(p, &self.task.layout.policy_input(&x))
                            .with_context(|| format!("step {t}"))?,
                        false,
                    ),
                    // with a shield and no model for it yet: each draw, then its reflection
                    (None, _) => match reflect.take() {
                        Some(r) => (r, false),
                        None => {
                            let (lo, hi) = (&self.info.control_min, &self.info.control_max);
                            let u: Vec<f64> =
                                lo.iter().zip(hi).map(|(l, h)| rng.range(*l, *h)).collect();
                            if let Some(sh) = shield.as_mut()
                                && !sh.ready()
                            {
                                reflect = Some(
                                    u.iter()
                                        .zip(lo.iter().zip(hi))
                                        .map(|(v, (l, h))| l + h - v)
                                        .collect(),
                                );
                            }
                            (u, false)
                        }
                    },
                };
                if let (Some(sh), None) = (shield.as_mut(), halted_from)
                    && let Some(b) = sh.replacement(&self.around_target(&x), &u)
                {
                    u = b;
                    shielded.push(t);
                }
                let o = self.plant.step(&u).with_context(|| format!("step {t}"))?;
                let last = *times.last().expect("a time");
                if o.time < last {
                    bail!(
                        "step {t}: plant `{}` reports time {} s, before the previous observation's {last} s (its clock runs backwards)",
                        self.info.name,
                        o.time
                    );
                }
                if o.halted && halted_from.is_none() {
                    halted_from = Some(states.len());
                }
                if let (Some(sh), None) = (shield.as_mut(), halted_from) {
                    let (xm, next) = self.transition(&x, &o.state);
                    sh.add(&xm, &u, &next);
                }
                states.push(o.state);
                times.push(o.time);
                if let (Some(tr), Some(ot)) = (truth.as_mut(), o.truth) {
                    tr.push(ot);
                }
                controls.push(u);
                stabilized.push(s);
            }
            self.plant.stop().context("stopping the plant")?;
            Ok(())
        };
        let mut aborted = run().err().map(|e| {
            // try to leave the plant safe; its own error is the one reported
            let _ = self.plant.stop();
            super::episode::Aborted {
                step: controls.len(),
                error: crate::settings::redact(&format!("{e:#}")),
            }
        });
        // The trajectory is kept whatever the cost plugin does: a failing `eval` makes the
        // episode an aborted one (saved with the costs computed so far), not a lost one.
        let mut costs = Vec::with_capacity(states.len());
        for (t, x) in states.iter().enumerate() {
            match self.cost.eval(&self.task.layout.augment(x)) {
                Ok(c) => costs.push(c),
                Err(e) => {
                    if aborted.is_none() {
                        aborted = Some(super::episode::Aborted {
                            step: controls.len(),
                            error: format!("evaluating the cost of the state at step {t}: {e}"),
                        });
                    }
                    break;
                }
            }
        }
        // A sum that overflows (a cost declaring a range of ±1e308) keeps the steps whose
        // partial sum is finite; the episode is aborted, and saved, naming the cost plugin.
        let gamma = self.cfg.learning.gamma;
        if !discounted(&costs, gamma).is_finite() {
            let keep = (1..=costs.len())
                .take_while(|k| discounted(&costs[..*k], gamma).is_finite())
                .last()
                .unwrap_or(0);
            if aborted.is_none() {
                aborted = Some(super::episode::Aborted {
                    step: controls.len(),
                    error: format!(
                        "cost plugin `{}`: the episode's cost Σ γ^t c(x_t) overflows at step {keep} (its declared range is [{}, {}])",
                        self.cost.info().name,
                        num(self.cost.info().range.0),
                        num(self.cost.info().range.1)
                    ),
                });
            }
            costs.truncate(keep);
        }
        let measured = truth.as_ref().unwrap_or(&states);
        let (steps_to_target, settle_step) = region_steps(measured, &self.task, &self.tolerance);
        let limit_exits =
            (!self.limits.is_empty()).then(|| super::limits::exits(&self.limits, measured));
        Ok(Episode {
            index,
            controller,
            seed: self.cfg.seed,
            dt: self.info.dt,
            cost: discounted(&costs, gamma),
            costs,
            states,
            truth,
            controls,
            stabilized,
            stabilizer_fit,
            shielded,
            times,
            steps_to_target,
            settle_step,
            learned: None,
            rollout_seconds: t0.elapsed().as_secs_f64(),
            wall_seconds: 0.0,
            aborted,
            halted_from,
            limit_exits,
        })
    }

    /// Run every remaining episode, saving each as it completes.
    pub fn run(&mut self, mut on_episode: impl FnMut(&Study, &Episode)) -> Result<()> {
        let total = self.total_episodes();
        while self.episodes.len() < total {
            let index = self.episodes.len() as u32;
            let t0 = Instant::now();
            let mut ep = if index < self.cfg.random_episodes {
                match self.init_policy.as_ref().map(|p| p.params.clone()) {
                    Some(p) => self.rollout(index, Some(&p), Controller::Transfer)?,
                    None => self.rollout(index, None, Controller::Random)?,
                }
            } else {
                let learned = self.learn(index)?;
                let mut ep =
                    self.rollout(index, Some(&learned.policy_params), Controller::Policy)?;
                ep.learned = Some(learned);
                ep
            };
            ep.wall_seconds = t0.elapsed().as_secs_f64();
            if ep.aborted.is_none() {
                match self.folder.write_episode(&ep) {
                    Ok(()) => {
                        self.episodes.push(ep);
                        self.folder.write_json("summary.json", &self.summary())?;
                        on_episode(self, self.episodes.last().expect("just pushed"));
                        continue;
                    }
                    // the trajectory is saved whatever happened: as an aborted episode
                    Err(e) => {
                        ep.aborted = Some(super::episode::Aborted {
                            step: ep.controls.len(),
                            error: format!("{e:#}"),
                        })
                    }
                }
            }
            if let Some(a) = ep.aborted.clone() {
                let path = self.folder.write_aborted(&ep)?;
                self.aborted.push(ep);
                bail!(
                    "episode {index} was aborted after {} steps: {}\nits data is saved in {} ({}); fix the cause and continue with `pilco-host resume {}` (if the fix was to a plugin, add `--accept-changed plant|policy|cost`)",
                    a.step,
                    a.error,
                    path.display(),
                    if self.cfg.learning.use_aborted {
                        "learning will use it"
                    } else {
                        "not used for learning; set learning.use-aborted = true to use it"
                    },
                    self.folder.dir.display()
                );
            }
        }
        // also when nothing was left to run (a resumed, finished run whose summary was lost)
        self.folder.write_json("summary.json", &self.summary())?;
        Ok(())
    }
}

/// One line per episode for people.
pub fn episode_line(study: &Study, e: &Episode) -> String {
    let step = |s: Option<usize>| s.map(|v| v.to_string()).unwrap_or_else(|| "never".into());
    let pred = e
        .learned
        .as_ref()
        .map(|l| format!(" (predicted {:.3})", l.j_final))
        .unwrap_or_default();
    let opt = study
        .optimum
        .as_ref()
        .and_then(|o| match o.limited_min_steps_region {
            Some(n) => Some(format!(", optimum {n} under the limits")),
            None => o
                .discrete_min_steps_region
                .map(|n| format!(", optimum {n}")),
        })
        .unwrap_or_default();
    format!(
        "episode {:>3} {:<8} cost {:>8.3}{pred:<20} target at step {:>5}{opt}, settled from {:>5}  [{:.1} s]",
        e.index,
        match e.controller {
            Controller::Random => "random",
            Controller::Policy => "policy",
            Controller::Transfer => "transfer",
        },
        e.cost,
        step(e.steps_to_target),
        step(e.settle_step),
        e.wall_seconds
    )
}

/// An angle difference in (−π, π].
fn wrap(a: f64) -> f64 {
    use std::f64::consts::PI;
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w == -PI { PI } else { w }
}
