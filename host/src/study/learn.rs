//! The learning loop: random episode(s), then per episode {train the GP on all data, optimise
//! the policy on the model's long-term prediction, run it on the plant, save the episode}.
//! Every random draw is keyed by (seed, episode) and every learning step starts from what the
//! saved episodes hold, so a resumed run continues exactly as an uninterrupted one.

use super::config::{DEFAULT_WIDTH, StudyConfig};
use super::episode::{Controller, Episode, Learned, discounted, region_steps};
use super::optimum::Params;
use super::runfolder::{Manifest, PluginRecord, RunFolder};
use super::stabilizer::Lqr;
use super::summary::{self, OptimumSummary, RegionSummary, Summary};
use crate::bindings::cost::CostContext;
use crate::bindings::plant::PlantInfo;
use crate::bindings::policy::PolicyContext;
use crate::optim::{LbfgsParams, minimize};
use crate::pilco::{Dynamics, value};
use crate::plugin::{CostPlugin, PlantPlugin, PolicyPlugin, Runtime};
use anyhow::{Context, Result, anyhow, bail};
use pilco_gauss::rng::Rng;
use pilco_gauss::{DMatrix, DVector};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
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
    pub horizon: usize,
    pub target: Vec<f64>,
    pub episodes: Vec<Episode>,
    pub optimum: Option<OptimumSummary>,
    pub quiet: bool,
}

fn settings(table: &toml::Table, what: &str) -> Result<Vec<crate::bindings::types::Setting>> {
    crate::settings::from_table(table).map_err(|e| anyhow!("[{what}] {e}"))
}

fn record(file: &crate::plugin::PluginFile, name: &str, version: &str) -> PluginRecord {
    let path = std::fs::canonicalize(&file.path).unwrap_or_else(|_| file.path.clone());
    PluginRecord {
        path,
        sha256: file.hash.clone(),
        name: name.into(),
        version: version.into(),
    }
}

/// The study's optimum, if the plant has the double integrator's settings.
fn optimum_for(info: &PlantInfo, cfg: &StudyConfig) -> Option<OptimumSummary> {
    let get = |key: &str| -> Option<f64> {
        match cfg.plant.get(key) {
            Some(v) => v.as_float().or_else(|| v.as_integer().map(|i| i as f64)),
            None => info
                .settings
                .iter()
                .find(|s| s.key == key)
                .and_then(|s| match s.default {
                    crate::bindings::types::SettingValue::Number(x) => Some(x),
                    crate::bindings::types::SettingValue::Integer(i) => Some(i as f64),
                    _ => None,
                }),
        }
    };
    if info.state.len() != 2 || info.control.len() != 1 {
        return None;
    }
    let params = Params {
        m: get("mass")?,
        c: get("friction")?,
        u_max: info.control_max[0],
        length: info.target.as_ref()?[0],
        dt: info.dt,
    };
    let tol = [
        *cfg.target_region.tolerance.first()?,
        *cfg.target_region.tolerance.get(1)?,
    ];
    summary::optimum(params, tol)
}

impl Study {
    /// Load and configure the plugins for `cfg`.
    fn setup(
        rt: &Arc<Runtime>,
        cfg: &StudyConfig,
        paths: &PluginPaths,
    ) -> Result<(
        PlantPlugin,
        PolicyPlugin,
        CostPlugin,
        PlantInfo,
        usize,
        Vec<f64>,
    )> {
        let sb =
            |s: &super::config::SandboxConfig, role| s.sandbox(role).map_err(anyhow::Error::msg);
        let file = rt.load(&paths.plant)?;
        file.expect_role(crate::plugin::Role::Plant)?;
        let mut plant = PlantPlugin::new(rt, &file, sb(&cfg.sandbox.plant, "plant")?)?;
        let info = plant
            .configure(&settings(&cfg.plant, "plant")?)
            .context("configuring the plant from [plant]")?;
        let d = info.state.len();
        let horizon = if cfg.learning.horizon > 0 {
            cfg.learning.horizon
        } else {
            info.horizon
        } as usize;
        let target: Vec<f64> = match (cfg.cost.get("target"), &info.target) {
            (Some(toml::Value::Array(a)), _) => a
                .iter()
                .map(|v| {
                    v.as_float()
                        .or_else(|| v.as_integer().map(|i| i as f64))
                        .unwrap_or(f64::NAN)
                })
                .collect(),
            (_, Some(t)) => t.clone(),
            _ => bail!(
                "plant `{}` defines no target state; give one as [cost] target = [...]",
                info.name
            ),
        };
        if target.len() != d {
            bail!(
                "the target has {} entries but the plant's state has {d}",
                target.len()
            );
        }
        if cfg.target_region.tolerance.len() != d {
            bail!(
                "target-region.tolerance has {} entries but the plant's state has {d} ({})",
                cfg.target_region.tolerance.len(),
                info.state
                    .iter()
                    .map(|v| v.name.clone())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        let pfile = rt.load(&paths.policy)?;
        pfile.expect_role(crate::plugin::Role::Policy)?;
        let mut policy = PolicyPlugin::new(rt, &pfile, sb(&cfg.sandbox.policy, "policy")?)?;
        let ctx = PolicyContext {
            state_dim: d as u32,
            control_min: info.control_min.clone(),
            control_max: info.control_max.clone(),
            initial_state: info.initial_state.clone(),
            target: Some(target.clone()),
        };
        policy
            .configure(&ctx, &settings(&cfg.policy, "policy")?)
            .context("configuring the policy from [policy]")?;
        let cfile = rt.load(&paths.cost)?;
        cfile.expect_role(crate::plugin::Role::Cost)?;
        let mut cost = CostPlugin::new(rt, &cfile, sb(&cfg.sandbox.cost, "cost")?)?;
        let mut ctable = cfg.cost.clone();
        if !ctable.contains_key("width") && cost.info().settings.iter().any(|s| s.key == "width") {
            ctable.insert("width".into(), toml::Value::Float(DEFAULT_WIDTH));
        }
        cost.configure(
            &CostContext {
                state_dim: d as u32,
                target: Some(target.clone()),
            },
            &settings(&ctable, "cost")?,
        )
        .context("configuring the cost from [cost]")?;
        Ok((plant, policy, cost, info, horizon, target))
    }

    /// Start a new study in `dir`.
    pub fn create(
        rt: &Arc<Runtime>,
        cfg: StudyConfig,
        paths: &PluginPaths,
        dir: &Path,
    ) -> Result<Self> {
        let (plant, policy, cost, info, horizon, target) = Self::setup(rt, &cfg, paths)?;
        let manifest = Manifest {
            host_version: env!("CARGO_PKG_VERSION").into(),
            wit_package: format!("{}@{}", crate::bindings::PACKAGE, crate::bindings::VERSION),
            plant: record(plant.file(), &info.name, &info.version),
            policy: record(policy.file(), &policy.info().name, &policy.info().version),
            cost: record(cost.file(), &cost.info().name, &cost.info().version),
            created_unix: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0),
        };
        let folder = RunFolder::create(dir, &cfg, &manifest)?;
        let optimum = optimum_for(&info, &cfg);
        Ok(Study {
            cfg,
            folder,
            plant,
            policy,
            cost,
            info,
            horizon,
            target,
            episodes: Vec::new(),
            optimum,
            quiet: false,
        })
    }

    /// Reopen the study in `dir`, checking that its plugins are unchanged.
    pub fn resume(rt: &Arc<Runtime>, dir: &Path) -> Result<Self> {
        let (folder, cfg, manifest) = RunFolder::open(dir)?;
        let paths = PluginPaths {
            plant: manifest.plant.path.clone(),
            policy: manifest.policy.path.clone(),
            cost: manifest.cost.path.clone(),
        };
        for (role, rec) in [
            ("plant", &manifest.plant),
            ("policy", &manifest.policy),
            ("cost", &manifest.cost),
        ] {
            let bytes = std::fs::read(&rec.path).with_context(|| {
                format!(
                    "the run's {role} plugin {} cannot be read",
                    rec.path.display()
                )
            })?;
            let hash = crate::plugin::runtime::sha256_hex(&bytes);
            if hash != rec.sha256 {
                bail!(
                    "the {role} plugin {} changed since the run started (sha256 {} now, {} then); a resumed run must use the same plugins",
                    rec.path.display(),
                    hash,
                    rec.sha256
                );
            }
        }
        let (plant, policy, cost, info, horizon, target) = Self::setup(rt, &cfg, &paths)?;
        let episodes = folder.load_episodes()?;
        let optimum = optimum_for(&info, &cfg);
        Ok(Study {
            cfg,
            folder,
            plant,
            policy,
            cost,
            info,
            horizon,
            target,
            episodes,
            optimum,
            quiet: false,
        })
    }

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
            target: self.target.clone(),
            tolerance: self.cfg.target_region.tolerance.clone(),
            measured_on: if truth { "truth" } else { "observation" }.into(),
        }
    }

    /// The summary of the episodes so far.
    pub fn summary(&self) -> Summary {
        summary::build(
            &self.episodes,
            self.optimum.clone(),
            self.region(),
            (self.info.control_min[0], self.info.control_max[0]),
            self.total_episodes(),
        )
    }

    /// Transitions of all episodes: inputs [x_t, u_t] and targets x_{t+1} − x_t.
    fn data(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        let d = self.info.state.len();
        let u = self.info.control.len();
        let n: usize = self.episodes.iter().map(|e| e.controls.len()).sum();
        let mut x = DMatrix::zeros(n, d + u);
        let mut y = DMatrix::zeros(n, d);
        let mut r = 0;
        for e in &self.episodes {
            for t in 0..e.controls.len() {
                for k in 0..d {
                    x[(r, k)] = e.states[t][k];
                    y[(r, k)] = e.states[t + 1][k] - e.states[t][k];
                }
                for k in 0..u {
                    x[(r, d + k)] = e.controls[t][k];
                }
                r += 1;
            }
        }
        (x, y)
    }

    fn stabilizer(&self) -> Option<Lqr> {
        let s = &self.cfg.stabilizer;
        if !s.enabled {
            return None;
        }
        let tol = &self.cfg.target_region.tolerance;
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
            for t in 0..e.controls.len() {
                xs.push(e.states[t].clone());
                us.push(e.controls[t].clone());
                nx.push(e.states[t + 1].clone());
            }
        }
        Lqr::fit(
            &xs,
            &us,
            &nx,
            &self.target,
            &q,
            s.r,
            &radius,
            &self.info.control_min,
            &self.info.control_max,
        )
    }

    /// Run one episode on the plant.
    fn rollout(&mut self, index: u32, params: Option<&[f64]>) -> Result<Episode> {
        let t0 = Instant::now();
        let stab = if params.is_some() {
            self.stabilizer()
        } else {
            None
        };
        let mut rng = Rng::with_stream(self.cfg.seed, 0x7a3d_0000 + index as u64);
        let obs = self.plant.reset(self.cfg.seed, index)?;
        let (mut states, mut times) = (vec![obs.state.clone()], vec![obs.time]);
        let mut truth = obs.truth.map(|t| vec![t]);
        let (mut controls, mut stabilized) = (Vec::new(), Vec::new());
        for t in 0..self.horizon {
            let x = states.last().expect("a state").clone();
            let (u, s) = match (params, stab.as_ref().and_then(|l| l.control(&x))) {
                (Some(_), Some(u)) => (u, true),
                (Some(p), None) => (
                    self.policy
                        .act(p, &x)
                        .with_context(|| format!("episode {index}, step {t}"))?,
                    false,
                ),
                (None, _) => (
                    self.info
                        .control_min
                        .iter()
                        .zip(&self.info.control_max)
                        .map(|(lo, hi)| rng.range(*lo, *hi))
                        .collect(),
                    false,
                ),
            };
            let o = self
                .plant
                .step(&u)
                .with_context(|| format!("episode {index}, step {t}"))?;
            states.push(o.state);
            times.push(o.time);
            if let (Some(tr), Some(ot)) = (truth.as_mut(), o.truth) {
                tr.push(ot);
            }
            controls.push(u);
            stabilized.push(s);
        }
        self.plant.stop()?;
        let costs = states
            .iter()
            .map(|x| self.cost.eval(x))
            .collect::<Result<Vec<_>, _>>()?;
        let measured = truth.as_ref().unwrap_or(&states);
        let (steps_to_target, settle_step) =
            region_steps(measured, &self.target, &self.cfg.target_region.tolerance);
        Ok(Episode {
            index,
            controller: if params.is_some() {
                Controller::Policy
            } else {
                Controller::Random
            },
            seed: self.cfg.seed,
            dt: self.info.dt,
            cost: discounted(&costs, self.cfg.learning.gamma),
            costs,
            states,
            truth,
            controls,
            stabilized,
            times,
            steps_to_target,
            settle_step,
            learned: None,
            rollout_seconds: t0.elapsed().as_secs_f64(),
            wall_seconds: 0.0,
        })
    }

    /// Train the model and optimise the policy for episode `index`.
    fn learn(&mut self, index: u32) -> Result<Learned> {
        let d = self.info.state.len();
        let (x, y) = self.data();
        let names: Vec<String> = self
            .info
            .state
            .iter()
            .chain(&self.info.control)
            .map(|v| v.name.clone())
            .collect();
        let outs: Vec<String> = self
            .info
            .state
            .iter()
            .map(|v| format!("change of {}", v.name))
            .collect();
        crate::gp::check_data(&x, &y, &names, &outs)?;
        let last = self.episodes.iter().rev().find_map(|e| e.learned.as_ref());
        let nin = d + self.info.control.len();
        let warm = last.map(|l| DMatrix::from_column_slice(nin + 2, d, &l.gp_hyp));
        let t_gp = Instant::now();
        let (gp, rep) = crate::gp::fit(&x, &y, warm.as_ref(), &self.cfg.gp_config())
            .map_err(|e| anyhow!("training the GP model for episode {index}: {e}"))?;
        let gp_seconds = t_gp.elapsed().as_secs_f64();
        let dynamics = Dynamics { gp };
        let start = match last {
            Some(l) => l.policy_params.clone(),
            None => self.policy.init_params(self.cfg.seed)?,
        };
        let m0 = DVector::from_column_slice(&self.info.initial_state.mean);
        let s0 = DMatrix::from_column_slice(d, d, &self.info.initial_state.cov);
        let (h, gamma) = (self.horizon, self.cfg.learning.gamma);
        let t_opt = Instant::now();
        let (pol0, cost0) = (self.policy.call_stats().1, self.cost.call_stats().1);
        // Warm-up: while the policy has not brought the plant into the target region, a narrow
        // cost is flat where the predictions are (its gradient vanishes far from the target);
        // optimise under the warm-up cost settings first, then under the configured ones.
        let reached = self
            .episodes
            .iter()
            .rev()
            .find(|e| e.controller == Controller::Policy)
            .and_then(|e| e.steps_to_target)
            .is_some();
        let warmup = !self.cfg.learning.warmup_cost.is_empty()
            && !reached
            && self
                .cfg
                .learning
                .warmup_cost
                .keys()
                .all(|k| self.cost.info().settings.iter().any(|s| &s.key == k));
        let mut start = start;
        let mut stages = 0;
        let mut j_start = f64::NAN;
        if warmup {
            self.configure_cost(true)?;
            let budget = (self.cfg.learning.max_evals / 2).max(1);
            let (out, j0) = self.optimise(index, &start, &dynamics, &m0, &s0, budget, "warm-up")?;
            self.configure_cost(false)?;
            j_start = j0;
            start = out.x;
            stages += 1;
        }
        let (out, j0) = self.optimise(
            index,
            &start,
            &dynamics,
            &m0,
            &s0,
            self.cfg.learning.max_evals,
            "optimising",
        )?;
        if j_start.is_nan() {
            j_start = j0;
        }
        let _ = stages;
        let opt_seconds = t_opt.elapsed().as_secs_f64();
        let (policy_call_seconds, cost_call_seconds) = (
            self.policy.call_stats().1 - pol0,
            self.cost.call_stats().1 - cost0,
        );
        let pred = value(
            &out.x,
            &m0,
            &s0,
            &dynamics,
            &mut self.policy,
            &mut self.cost,
            h,
            gamma,
            false,
        )?;
        Ok(Learned {
            gp_hyp: rep.hyp.clone(),
            gp_nlml: rep.nlml.clone(),
            gp_sparse: rep.sparse,
            gp_points: rep.n,
            policy_params: out.x.clone(),
            j_start,
            j_final: pred.j,
            opt_iters: out.iters,
            opt_evals: out.evals,
            opt_stop: format!("{:?}", out.stop),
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
        })
    }

    /// (Re)configure the cost plugin with [cost], plus `learning.warmup-cost` over it if `warmup`.
    fn configure_cost(&mut self, warmup: bool) -> Result<()> {
        let mut table = self.cfg.cost.clone();
        if !table.contains_key("width")
            && self.cost.info().settings.iter().any(|s| s.key == "width")
        {
            table.insert("width".into(), toml::Value::Float(DEFAULT_WIDTH));
        }
        if warmup {
            for (k, v) in &self.cfg.learning.warmup_cost {
                table.insert(k.clone(), v.clone());
            }
        }
        let ctx = CostContext {
            state_dim: self.info.state.len() as u32,
            target: Some(self.target.clone()),
        };
        let what = if warmup {
            "[learning.warmup-cost]"
        } else {
            "[cost]"
        };
        self.cost
            .configure(&ctx, &settings(&table, "cost")?)
            .with_context(|| format!("configuring the cost from {what}"))?;
        Ok(())
    }

    /// Minimise J from `start` with at most `budget` evaluations; returns the outcome and J at
    /// the start.
    #[allow(clippy::too_many_arguments)]
    fn optimise(
        &mut self,
        index: u32,
        start: &[f64],
        dynamics: &Dynamics,
        m0: &DVector<f64>,
        s0: &DMatrix<f64>,
        budget: usize,
        label: &str,
    ) -> Result<(crate::optim::Outcome, f64)> {
        let (h, gamma) = (self.horizon, self.cfg.learning.gamma);
        let mut last_err: Option<anyhow::Error> = None;
        let prm = LbfgsParams {
            max_iters: self.cfg.learning.max_iters,
            max_evals: budget,
            gtol: 1e-7,
            ftol: 1e-9,
            ..Default::default()
        };
        let tty = !self.quiet && std::io::stderr().is_terminal();
        let (policy, cost) = (&mut self.policy, &mut self.cost);
        let mut j_start = f64::NAN;
        let out = minimize(
            |p, g| match value(p, m0, s0, dynamics, policy, cost, h, gamma, true) {
                Ok(pred) => {
                    if j_start.is_nan() {
                        j_start = pred.j;
                    }
                    g.copy_from_slice(pred.djdp.as_ref().expect("gradient"));
                    pred.j
                }
                Err(e) => {
                    last_err = Some(e);
                    f64::NAN
                }
            },
            start,
            &prm,
            |it, f| {
                if tty {
                    let w = 30;
                    let done = (it * w / prm.max_iters.max(1)).min(w);
                    eprint!(
                        "\r  episode {index:>3}: {label} [{}{}] iteration {it:>3}/{} J = {f:.4}   ",
                        "#".repeat(done),
                        " ".repeat(w - done),
                        prm.max_iters
                    );
                    let _ = std::io::stderr().flush();
                }
            },
        );
        if tty {
            eprint!("\r{}\r", " ".repeat(100));
        }
        if out.stop == crate::optim::Stop::NonFiniteStart {
            return Err(last_err
                .unwrap_or_else(|| anyhow!("the objective is not finite at the start"))
                .context(format!("optimising the policy for episode {index}")));
        }
        Ok((out, j_start))
    }

    /// Run every remaining episode, saving each as it completes.
    pub fn run(&mut self, mut on_episode: impl FnMut(&Study, &Episode)) -> Result<()> {
        let total = self.total_episodes();
        while self.episodes.len() < total {
            let index = self.episodes.len() as u32;
            let t0 = Instant::now();
            let ep = if index < self.cfg.random_episodes {
                self.rollout(index, None)?
            } else {
                let learned = self.learn(index)?;
                let mut ep = self.rollout(index, Some(&learned.policy_params))?;
                ep.learned = Some(learned);
                ep
            };
            let mut ep = ep;
            ep.wall_seconds = t0.elapsed().as_secs_f64();
            self.folder.write_episode(&ep)?;
            self.episodes.push(ep);
            self.folder.write_json("summary.json", &self.summary())?;
            on_episode(self, self.episodes.last().expect("just pushed"));
        }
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
        .and_then(|o| o.discrete_min_steps_region)
        .map(|n| format!(", optimum {n}"))
        .unwrap_or_default();
    format!(
        "episode {:>3} {:<6} cost {:>8.3}{pred:<20} target at step {:>5}{opt}, settled from {:>5}  [{:.1} s]",
        e.index,
        if e.controller == Controller::Random {
            "random"
        } else {
            "policy"
        },
        e.cost,
        step(e.steps_to_target),
        step(e.settle_step),
        e.wall_seconds
    )
}
