//! `pilco-host inspect PLUGIN`.

use super::SandboxArgs;
use crate::bindings::types::SettingSpec;
use crate::plugin::{CostPlugin, PlantPlugin, PolicyPlugin, ProfilePlugin, Role};
use clap::Args;
use serde_json::{Value, json};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct InspectArgs {
    /// The component (.wasm) to inspect.
    pub plugin: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub sandbox: SandboxArgs,
}

fn settings_json(specs: &[SettingSpec]) -> Value {
    Value::Array(
        specs
            .iter()
            .map(|s| json!({"key": s.key, "default": crate::settings::show(&s.default), "unit": s.unit, "doc": s.doc}))
            .collect(),
    )
}

pub fn run(a: InspectArgs) -> anyhow::Result<i32> {
    let rt = a.sandbox.runtime()?;
    let file = rt.load(&a.plugin)?;
    let sb = a.sandbox.sandbox()?;
    let mut out = Vec::new();
    for role in &file.roles {
        let v = match role {
            Role::Plant => {
                let p = PlantPlugin::new(&rt, &file, sb.clone())?;
                let i = p.info();
                let task = p.task();
                let region = task.region_text(&task.tolerance);
                let limits: Vec<String> = task
                    .limits
                    .iter()
                    .map(|l| l.text(&task.names[l.entry], &task.units[l.entry]))
                    .collect();
                let linear = task.linear.as_ref().map(|l| {
                    format!(
                        "{} A ({}x{}), B ({}x{})",
                        if l.continuous {
                            "continuous"
                        } else {
                            "discrete"
                        },
                        l.a.nrows(),
                        l.a.ncols(),
                        l.b.nrows(),
                        l.b.ncols()
                    )
                });
                json!({
                    "target_region": region,
                    "limits": limits,
                    "linear_model": linear,
                    "role": "plant", "name": i.name, "version": i.version, "description": i.description,
                    "state": i.state.iter().map(|v| format!("{} [{}]{}, scale {}", v.name, v.unit, if v.angle { " (angle)" } else { "" }, v.scale)).collect::<Vec<_>>(),
                    "control": i.control.iter().map(|v| format!("{} [{}]", v.name, v.unit)).collect::<Vec<_>>(),
                    "dt": i.dt, "control_min": i.control_min, "control_max": i.control_max,
                    "initial_mean": i.initial_state.mean, "initial_cov": i.initial_state.cov,
                    "target": i.task.target, "tolerance": i.task.tolerance,
                    "policy_inputs": i.task.policy_inputs, "model_inputs": i.task.model_inputs, "differences": i.task.differences,
                    "reset_limit_ms": i.reset_limit_ms, "horizon": i.horizon, "settings": settings_json(&i.settings),
                    "suggested": i.task.suggested.iter().map(|s| format!("{}.{} = {}",
                        match s.role { crate::bindings::plant::SuggestedFor::Policy => "policy", crate::bindings::plant::SuggestedFor::Cost => "cost" },
                        s.setting.key, crate::settings::show(&s.setting.value))).collect::<Vec<_>>(),
                })
            }
            Role::Policy => {
                let p = PolicyPlugin::new(&rt, &file, sb.clone())?;
                let i = p.info();
                json!({"role": "policy", "name": i.name, "version": i.version, "description": i.description,
                       "note": "dimensions and parameter count are set when the policy is bound to a plant",
                       "settings": settings_json(&i.settings)})
            }
            Role::Cost => {
                let c = CostPlugin::new(&rt, &file, sb.clone())?;
                let i = c.info();
                json!({"role": "cost", "name": i.name, "version": i.version, "description": i.description,
                       "range": [i.range.0, i.range.1], "settings": settings_json(&i.settings)})
            }
            Role::Profile => {
                let p = ProfilePlugin::new(&rt, &file, sb.clone())?;
                let i = p.info();
                json!({"role": "profile", "name": i.name, "version": i.version, "description": i.description,
                       "request_keys": settings_json(&i.settings)})
            }
        };
        out.push(v);
    }
    // What the component asks of the host: WASI interfaces and the host's own services
    // (`pilco:plugin/kernels`: the host's native n² kernels).
    let imports: Vec<String> = file
        .component
        .component_type()
        .imports(rt.engine())
        .map(|(name, _)| name.to_string())
        .collect();
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(
                &json!({"path": file.path, "sha256": file.hash, "exports": out, "imports": imports})
            )?
        );
        return Ok(0);
    }
    println!("{}  sha256 {}", file.path.display(), file.hash);
    let (wasi, host): (Vec<&String>, Vec<&String>) =
        imports.iter().partition(|n| n.starts_with("wasi:"));
    let mut uses: Vec<String> = host
        .iter()
        .map(|n| match n.split('@').next() {
            Some("pilco:plugin/kernels") => format!("{n} (the host's native n² kernels)"),
            _ => n.to_string(),
        })
        .collect();
    if !wasi.is_empty() {
        uses.push(format!("{} WASI interfaces", wasi.len()));
    }
    if !uses.is_empty() {
        println!("  imports:     {}", uses.join(", "));
    }
    for v in out {
        println!("  role:        {}", v["role"].as_str().unwrap_or(""));
        println!(
            "  name:        {} {}",
            v["name"].as_str().unwrap_or(""),
            v["version"].as_str().unwrap_or("")
        );
        println!("  description: {}", v["description"].as_str().unwrap_or(""));
        for key in [
            "state",
            "control",
            "dt",
            "control_min",
            "control_max",
            "initial_mean",
            "target",
            "target_region",
            "limits",
            "linear_model",
            "horizon",
            "suggested",
            "range",
            "note",
        ] {
            if !v[key].is_null() && v[key].as_array().is_none_or(|a| !a.is_empty()) {
                println!("  {key:<12} {}", v[key]);
            }
        }
        let list = if v["settings"].is_null() {
            &v["request_keys"]
        } else {
            &v["settings"]
        };
        let title = if v["settings"].is_null() {
            "request keys"
        } else {
            "settings"
        };
        println!("  {title}:");
        for s in list.as_array().into_iter().flatten() {
            println!(
                "    {:<18} default {:<14} {:<8} {}",
                s["key"].as_str().unwrap_or(""),
                s["default"].as_str().unwrap_or(""),
                s["unit"].as_str().unwrap_or(""),
                s["doc"].as_str().unwrap_or("")
            );
        }
    }
    Ok(0)
}
