//! Opening a study: loading and configuring its plugins, creating a new run folder or
//! reopening one to resume (refusing plugins that changed since), and taking over a policy
//! from another run (`init-policy`).

use super::config::StudyConfig;
use super::episode_check::EpisodeShape;
use super::prior::{self, PriorData};
use super::run::{PluginPaths, Study};
use super::runfolder::{Manifest, PluginChange, PluginRecord, RunFolder};
use super::summary::OptimumSummary;
use super::transfer::{self, InitPolicy};
use crate::bindings::plant::PlantInfo;
use crate::plugin::task::Task;
use crate::plugin::{CostPlugin, PlantPlugin, PolicyPlugin, Runtime};
use anyhow::{Context, Result, anyhow, bail};
use std::path::Path;
use std::sync::Arc;

pub(super) fn settings(
    table: &toml::Table,
    what: &str,
) -> Result<Vec<crate::bindings::types::Setting>> {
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

/// The optimum, when the scenario module recognises the plant.
/// The references of the plant from what it declares (its linear model, the limits in force),
/// for the target region in force.
fn optimum_for(
    info: &PlantInfo,
    task: &Task,
    tolerance: &[f64],
    limits: &[super::limits::LimitInForce],
    horizon: usize,
) -> Option<OptimumSummary> {
    let lim: Vec<_> = limits.iter().map(|l| (l.limit.clone(), l.text())).collect();
    crate::linear::summary(
        task,
        &info.initial_state.mean,
        &info.control_min,
        &info.control_max,
        info.dt,
        tolerance,
        &lim,
        crate::linear::MAX_STEPS.min(4 * horizon.max(10)),
    )
}

/// What `setup` makes of a configuration: the configured plugins and the plant's task.
pub(super) struct Setup {
    pub plant: PlantPlugin,
    pub policy: PolicyPlugin,
    pub cost: CostPlugin,
    pub info: PlantInfo,
    pub task: Task,
    pub horizon: usize,
    /// The target region in force: `[target-region] tolerance`, else the plant's.
    pub tolerance: Vec<f64>,
    /// `[policy]` and `[cost]` as used: the configuration's, plus what the plant suggests
    /// (`task.suggested`) for keys it does not give.
    pub policy_table: toml::Table,
    pub cost_table: toml::Table,
    /// The limits in force: the plant's, with the configuration's `[[limit]]` over them.
    pub limits: Vec<super::limits::LimitInForce>,
}

/// `table` plus the plant's suggestions for `role` that it does not give, when the plugin in
/// use declares the key.
fn with_suggestions(
    table: &toml::Table,
    info: &PlantInfo,
    role: crate::bindings::plant::SuggestedFor,
    specs: &[crate::bindings::types::SettingSpec],
) -> toml::Table {
    let mut t = table.clone();
    for s in info.task.suggested.iter().filter(|s| s.role == role) {
        let key = &s.setting.key;
        if !t.contains_key(key) && specs.iter().any(|sp| &sp.key == key) {
            t.insert(
                key.clone(),
                crate::settings::value_to_toml(&s.setting.value),
            );
        }
    }
    t
}

impl Study {
    /// Load and configure the plugins for `cfg`: the plant first, then the policy and the cost
    /// with the contexts its task gives (no setting is passed to any plugin by name).
    pub(super) fn setup(
        rt: &Arc<Runtime>,
        cfg: &StudyConfig,
        paths: &PluginPaths,
    ) -> Result<Setup> {
        let sb =
            |s: &super::config::SandboxConfig, role| s.sandbox(role).map_err(anyhow::Error::msg);
        let file = rt.load(&paths.plant)?;
        file.expect_role(crate::plugin::Role::Plant)?;
        let mut plant = PlantPlugin::new(rt, &file, sb(&cfg.sandbox.plant, "plant")?)?;
        let info = plant
            .configure(&settings(&cfg.plant, "plant")?)
            .context("configuring the plant from [plant]")?;
        let (limit, note) = super::reset_limit::reset_limit(cfg, &info);
        if let Some(note) = note {
            eprintln!("{note}");
        }
        if let Some(limit) = limit {
            plant.set_limit("reset", limit);
        }
        let task = plant.task().clone();
        let d = info.state.len();
        let horizon = if cfg.learning.horizon > 0 {
            cfg.learning.horizon
        } else {
            info.horizon
        } as usize;
        cfg.validate_for(d, &task.names)
            .map_err(anyhow::Error::msg)?;
        let limits = super::limits::in_force(&task, &cfg.limits, &cfg.constraints)
            .map_err(anyhow::Error::msg)?;
        let tolerance = if cfg.target_region.tolerance.is_empty() {
            task.tolerance.clone()
        } else {
            cfg.target_region.tolerance.clone()
        };
        let pfile = rt.load(&paths.policy)?;
        pfile.expect_role(crate::plugin::Role::Policy)?;
        let mut policy = PolicyPlugin::new(rt, &pfile, sb(&cfg.sandbox.policy, "policy")?)?;
        use crate::bindings::plant::SuggestedFor;
        let policy_table = with_suggestions(
            &cfg.policy,
            &info,
            SuggestedFor::Policy,
            &policy.info().settings,
        );
        policy
            .configure(
                &task.policy_context(&info),
                &settings(&policy_table, "policy")?,
            )
            .with_context(|| {
                if policy_table == cfg.policy {
                    "configuring the policy from [policy]".to_string()
                } else {
                    format!(
                        "configuring the policy from [policy] and the settings plant `{}` suggests",
                        info.name
                    )
                }
            })?;
        let cfile = rt.load(&paths.cost)?;
        cfile.expect_role(crate::plugin::Role::Cost)?;
        let mut cost = CostPlugin::new(rt, &cfile, sb(&cfg.sandbox.cost, "cost")?)?;
        let cost_table =
            with_suggestions(&cfg.cost, &info, SuggestedFor::Cost, &cost.info().settings);
        if cfg.warmup_enabled() {
            // the warm-up's configuration is checked by the cost plugin now, not found wrong
            // (or silently skipped) episodes later
            let mut warm = cost_table.clone();
            warm.extend(cfg.learning.warmup_cost.clone());
            cost.configure(
                &task.cost_context(cfg.learning.warmup_scale),
                &settings(&warm, "learning.warmup-cost")?,
            )
            .context("checking the warm-up cost ([cost] with [learning] warmup-cost over it)")?;
        }
        cost.configure(&task.cost_context(1.0), &settings(&cost_table, "cost")?)
            .context("configuring the cost from [cost]")?;
        Ok(Setup {
            plant,
            policy,
            cost,
            info,
            task,
            horizon,
            tolerance,
            policy_table,
            cost_table,
            limits,
        })
    }

    /// Load and configure the plugins for `cfg` as a run would, and drop them: every plugin
    /// setting checked before anything runs (`sweep` does this for each configuration).
    pub fn check_setup(rt: &Arc<Runtime>, cfg: &StudyConfig, paths: &PluginPaths) -> Result<()> {
        Self::setup(rt, cfg, paths).map(drop)
    }

    /// Start a new study in `dir`.
    pub fn create(
        rt: &Arc<Runtime>,
        mut cfg: StudyConfig,
        paths: &PluginPaths,
        dir: &Path,
    ) -> Result<Self> {
        let Setup {
            plant,
            policy,
            cost,
            info,
            task,
            horizon,
            tolerance,
            policy_table,
            cost_table,
            limits,
        } = Self::setup(rt, &cfg, paths)?;
        // the run's configuration records the region it measures and every plugin setting
        // with the value used (the configuration's, else the plant's suggestion, else the
        // plugin's declared default)
        cfg.target_region.tolerance = tolerance.clone();
        cfg.policy = policy_table;
        cfg.cost = cost_table;
        super::reference::fill_defaults(&mut cfg.plant, &info.settings);
        super::reference::fill_defaults(&mut cfg.policy, &policy.info().settings);
        super::reference::fill_defaults(&mut cfg.cost, &cost.info().settings);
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
            config_sha256: None,
            config: None,
            changes: Vec::new(),
        };
        let init_policy = match &cfg.init_policy {
            Some(src) => {
                let p = transfer::from_run(src)?;
                p.check(&policy.info().name, policy.param_count())?;
                Some(p)
            }
            None => None,
        };
        let fit = prior::Fit::of(&info);
        let prior = if cfg.gp.prior_data.is_empty() {
            None
        } else {
            Some(prior::from_runs(&cfg.gp.prior_data, &fit)?)
        };
        let folder = RunFolder::create(dir, &cfg, &manifest)?;
        if let Some(p) = &init_policy {
            folder.write_json(transfer::FILE, p)?;
        }
        if let Some(p) = &prior {
            folder.write_json(prior::FILE, p)?;
        }
        let optimum = optimum_for(&info, &task, &tolerance, &limits, horizon);
        Ok(Study {
            cfg,
            folder,
            plant,
            policy,
            cost,
            info,
            task,
            tolerance,
            horizon,
            episodes: Vec::new(),
            aborted: Vec::new(),
            init_policy,
            optimum,
            plugin_changes: Vec::new(),
            quiet: false,
            stalled: 0,
            stall_noted: false,
            search_penalty: None,
            search_split: Vec::new(),
            limits,
            prior,
        })
    }

    /// Reopen the study in `dir`, checking that its plugins are unchanged — except for the
    /// roles in `accept` (`plant`, `policy`, `cost`): a changed build of the same plugin is
    /// taken and the change recorded in `run.json` (and so in the summary).
    pub fn resume(rt: &Arc<Runtime>, dir: &Path, accept: &[&str]) -> Result<Self> {
        let (mut folder, mut cfg, mut manifest) = RunFolder::open(dir)?;
        folder.lock()?;
        let paths = PluginPaths {
            plant: manifest.plant.path.clone(),
            policy: manifest.policy.path.clone(),
            cost: manifest.cost.path.clone(),
        };
        let mut changed: Vec<(&'static str, String)> = Vec::new();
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
            if hash == rec.sha256 {
                continue;
            }
            if !accept.contains(&role) {
                bail!(
                    "the {role} plugin {} changed since the run started (sha256 {} now, {} then); a resumed run uses the same plugins — if you fixed a bug in it, continue with `pilco-host resume {} --accept-changed {role}` (the change is recorded in run.json and the summary)",
                    rec.path.display(),
                    hash,
                    rec.sha256,
                    dir.display()
                );
            }
            // the same plugin (by name) before anything is configured with the run's settings
            let file = rt.load(&rec.path)?;
            let name = match role {
                "plant" => PlantPlugin::new(rt, &file, Default::default())?
                    .info()
                    .name
                    .clone(),
                "policy" => PolicyPlugin::new(rt, &file, Default::default())?
                    .info()
                    .name
                    .clone(),
                _ => CostPlugin::new(rt, &file, Default::default())?
                    .info()
                    .name
                    .clone(),
            };
            if name != rec.name {
                bail!(
                    "--accept-changed {role}: {} is now the {role} `{name}`, the run started with `{}`; a resumed run may take a fixed build of the same plugin, not another one",
                    rec.path.display(),
                    rec.name
                );
            }
            changed.push((role, hash));
        }
        let Setup {
            plant,
            policy,
            cost,
            info,
            task,
            horizon,
            tolerance,
            policy_table,
            cost_table,
            limits,
        } = Self::setup(rt, &cfg, &paths)?;
        // (a run folder written since suggestions exist holds them already)
        cfg.policy = policy_table;
        cfg.cost = cost_table;
        let episodes = folder.load_episodes()?;
        if !changed.is_empty() {
            accept_changes(
                &folder,
                &mut manifest,
                &changed,
                &episodes,
                &info,
                &policy,
                &cost,
            )?;
        }
        let shape = EpisodeShape {
            d: info.state.len(),
            u: info.control.len(),
            control_min: &info.control_min,
            control_max: &info.control_max,
            dt: info.dt,
            horizon,
            seed: cfg.seed,
            policy_params: policy.param_count(),
        };
        for (k, e) in episodes.iter().enumerate() {
            shape.check(e, k).map_err(|m| {
                anyhow!(
                    "{}: {m}; not learning from it (restore the file, or remove it and the episodes after it to run them again)",
                    folder.episode_path(k as u32).display()
                )
            })?;
        }
        let aborted = folder.load_aborted()?;
        let init_policy = InitPolicy::load(&folder)?;
        if let Some(p) = &init_policy {
            p.check(&policy.info().name, policy.param_count())?;
        }
        let fit = prior::Fit::of(&info);
        let prior = PriorData::load(&folder, &fit)?;
        if prior.is_none() && !cfg.gp.prior_data.is_empty() {
            bail!(
                "{}: the configuration lists gp.prior-data but the run folder has no {} (its copy of them): restore it",
                folder.dir.display(),
                prior::FILE
            );
        }
        let optimum = optimum_for(&info, &task, &tolerance, &limits, horizon);
        Ok(Study {
            cfg,
            folder,
            plant,
            policy,
            cost,
            info,
            task,
            tolerance,
            horizon,
            episodes,
            aborted,
            init_policy,
            optimum,
            plugin_changes: manifest.changes.clone(),
            quiet: false,
            stalled: 0,
            stall_noted: false,
            search_penalty: None,
            search_split: Vec::new(),
            limits,
            prior,
        })
    }
}

/// Take changed builds of the run's plugins: each must still be the same plugin (name) and
/// fit the episodes recorded so far (the plant's dimensions, the policy's parameter count).
fn accept_changes(
    folder: &RunFolder,
    manifest: &mut Manifest,
    changed: &[(&'static str, String)],
    episodes: &[super::episode::Episode],
    info: &PlantInfo,
    policy: &PolicyPlugin,
    cost: &CostPlugin,
) -> Result<()> {
    let unix_time = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    for (role, hash) in changed {
        let (name, version) = match *role {
            "plant" => (info.name.clone(), info.version.clone()),
            "policy" => (policy.info().name.clone(), policy.info().version.clone()),
            _ => (cost.info().name.clone(), cost.info().version.clone()),
        };
        let rec = match *role {
            "plant" => &mut manifest.plant,
            "policy" => &mut manifest.policy,
            _ => &mut manifest.cost,
        };
        if name != rec.name {
            bail!(
                "--accept-changed {role}: the {role} `{name}` described itself as `{}` before configuration",
                rec.name
            );
        }
        if *role == "plant" {
            if let Some(e) = episodes.first() {
                let (d, u) = (
                    e.states.first().map(|x| x.len()).unwrap_or(0),
                    e.controls.first().map(|x| x.len()).unwrap_or(0),
                );
                if d != info.state.len() || (u != 0 && u != info.control.len()) {
                    bail!(
                        "--accept-changed plant: `{name}` now has D={} U={}, the run's episodes D={d} U={u}; the recorded data would not fit",
                        info.state.len(),
                        info.control.len()
                    );
                }
            }
        }
        if *role == "policy" {
            if let Some(p) = episodes.iter().rev().find_map(|e| e.learned.as_ref()) {
                if p.policy_params.len() != policy.param_count() {
                    bail!(
                        "--accept-changed policy: `{name}` now has {} parameters, the run's learned policies {}",
                        policy.param_count(),
                        p.policy_params.len()
                    );
                }
            }
        }
        manifest.changes.push(PluginChange {
            role: role.to_string(),
            from_sha256: rec.sha256.clone(),
            to_sha256: hash.clone(),
            from_version: rec.version.clone(),
            to_version: version.clone(),
            from_episode: episodes.last().map(|e| e.index + 1).unwrap_or(0),
            unix_time,
        });
        rec.sha256 = hash.clone();
        rec.version = version;
    }
    folder.write_manifest(manifest)
}
