//! Opening a study: loading and configuring its plugins, creating a new run folder or
//! reopening one to resume (refusing plugins that changed since), and taking over a policy
//! from another run (`init-policy`).

use super::config::{DEFAULT_WIDTH, StudyConfig};
use super::learn::{PluginPaths, Study};
use super::optimum::Params;
use super::runfolder::{Manifest, PluginRecord, RunFolder};
use super::summary::{self, OptimumSummary};
use super::transfer::{self, InitPolicy};
use crate::bindings::cost::CostContext;
use crate::bindings::plant::PlantInfo;
use crate::bindings::policy::PolicyContext;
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
    pub(super) fn setup(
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
        let names: Vec<String> = info.state.iter().map(|v| v.name.clone()).collect();
        cfg.validate_for(d, &names).map_err(anyhow::Error::msg)?;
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
        let cctx = CostContext {
            state_dim: d as u32,
            target: Some(target.clone()),
        };
        if !cfg.learning.warmup_cost.is_empty() {
            // the warm-up's settings are checked by the cost plugin now, not found wrong (or
            // silently skipped) episodes later
            let mut warm = ctable.clone();
            warm.extend(cfg.learning.warmup_cost.clone());
            cost.configure(&cctx, &settings(&warm, "learning.warmup-cost")?)
                .context("checking [learning] warmup-cost (cost settings over [cost])")?;
        }
        cost.configure(&cctx, &settings(&ctable, "cost")?)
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
            config_sha256: None,
            config: None,
        };
        let init_policy = match &cfg.init_policy {
            Some(src) => {
                let p = transfer::from_run(src)?;
                p.check(&policy.info().name, policy.param_count())?;
                Some(p)
            }
            None => None,
        };
        let folder = RunFolder::create(dir, &cfg, &manifest)?;
        if let Some(p) = &init_policy {
            folder.write_json(transfer::FILE, p)?;
        }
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
            aborted: Vec::new(),
            init_policy,
            optimum,
            quiet: false,
        })
    }

    /// Reopen the study in `dir`, checking that its plugins are unchanged.
    pub fn resume(rt: &Arc<Runtime>, dir: &Path) -> Result<Self> {
        let (mut folder, cfg, manifest) = RunFolder::open(dir)?;
        folder.lock()?;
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
        let aborted = folder.load_aborted()?;
        let init_policy = InitPolicy::load(&folder)?;
        if let Some(p) = &init_policy {
            p.check(&policy.info().name, policy.param_count())?;
        }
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
            aborted,
            init_policy,
            optimum,
            quiet: false,
        })
    }
}
