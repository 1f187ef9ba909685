//! `pilco-host config`: the full run configuration with every default, commented, for the
//! plugins given (their declared settings) — a starting point for `run --config`.

use super::run::find_plugin;
use crate::plugin::{CostPlugin, PlantPlugin, PolicyPlugin, Role};
use crate::study::reference::{PluginSection, reference};
use anyhow::{Context, Result};
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ConfigArgs {
    /// The plant plugin whose settings to list (without it, `[plant]` stays empty).
    #[arg(long)]
    pub plant: Option<PathBuf>,
    /// The policy plugin (default with --plant: rbf_policy.wasm, looked for as `run` does).
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// The cost plugin (default with --plant: saturating_cost.wasm, looked for likewise).
    #[arg(long)]
    pub cost: Option<PathBuf>,
    /// Write the configuration to this file instead of standard output (it must not exist).
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    pub sandbox: super::SandboxArgs,
}

pub fn run(a: ConfigArgs) -> Result<i32> {
    let rt = a.sandbox.runtime()?;
    let sb = a.sandbox.sandbox()?;
    let pick = |given: &Option<PathBuf>, default: &str| -> Result<Option<PathBuf>> {
        Ok(match (given, &a.plant) {
            (Some(p), _) => Some(p.clone()),
            (None, Some(plant)) => Some(find_plugin(default, plant)?),
            (None, None) => None,
        })
    };
    let policy = pick(&a.policy, "rbf_policy.wasm")?;
    let cost = pick(&a.cost, "saturating_cost.wasm")?;
    let mut found = Vec::new();
    let mut plant_notes: Vec<String> = Vec::new();
    let mut suggested: Vec<(
        crate::bindings::plant::SuggestedFor,
        crate::bindings::types::Setting,
    )> = Vec::new();
    let title = |name: &str, version: &str, path: &std::path::Path| {
        format!("{name} {version} ({})", path.display())
    };
    if let Some(p) = &a.plant {
        let file = rt.load(p)?;
        file.expect_role(Role::Plant)?;
        let plant = PlantPlugin::new(&rt, &file, sb.clone())?;
        let (i, task) = (plant.info().clone(), plant.task());
        suggested = i
            .task
            .suggested
            .iter()
            .map(|s| (s.role, s.setting.clone()))
            .collect();
        {
            plant_notes.push(format!(
                "the plant's target region: {} (override with [target-region] tolerance)",
                task.region_text(&task.tolerance)
            ));
            for l in &task.limits {
                plant_notes.push(format!(
                    "the plant's limit: {} (kept with [constraints] risk; a [[limit]] on `{}` replaces it)",
                    l.text(&task.names[l.entry], &task.units[l.entry]),
                    task.names[l.entry]
                ));
            }
        }
        found.push(("plant", title(&i.name, &i.version, p), i.settings));
    }
    if let Some(p) = &policy {
        let file = rt.load(p)?;
        file.expect_role(Role::Policy)?;
        let i = PolicyPlugin::new(&rt, &file, sb.clone())?.info().clone();
        found.push(("policy", title(&i.name, &i.version, p), i.settings));
    }
    if let Some(p) = &cost {
        let file = rt.load(p)?;
        file.expect_role(Role::Cost)?;
        let i = CostPlugin::new(&rt, &file, sb.clone())?.info().clone();
        found.push(("cost", title(&i.name, &i.version, p), i.settings));
    }
    let sections: Vec<PluginSection> = found
        .iter()
        .map(|(role, title, specs)| {
            use crate::bindings::plant::SuggestedFor;
            let want = match *role {
                "policy" => Some(SuggestedFor::Policy),
                "cost" => Some(SuggestedFor::Cost),
                _ => None,
            };
            PluginSection {
                role,
                title: title.clone(),
                notes: if *role == "plant" {
                    plant_notes.clone()
                } else {
                    Vec::new()
                },
                specs,
                suggested: suggested
                    .iter()
                    .filter(|(r, _)| Some(*r) == want)
                    .map(|(_, s)| s.clone())
                    .collect(),
            }
        })
        .collect();
    let text = reference(&sections);
    // what is printed must be a configuration `run --config` accepts
    crate::study::reference::parse(&text).map_err(anyhow::Error::msg)?;
    match &a.out {
        Some(path) => {
            std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(path)
                .and_then(|mut f| std::io::Write::write_all(&mut f, text.as_bytes()))
                .with_context(|| format!("writing {} (it must not exist yet)", path.display()))?;
            eprintln!("wrote {}", path.display());
        }
        None => print!("{text}"),
    }
    Ok(0)
}
