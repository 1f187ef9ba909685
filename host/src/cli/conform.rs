//! `pilco-host conform PLUGIN`.

use super::SandboxArgs;
use crate::conform::{Cases, run as run_suites};
use crate::plugin::Role;
use clap::Args;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ConformArgs {
    /// The component (.wasm) to check.
    pub plugin: PathBuf,
    /// Only check this role (default: every role the component exports).
    #[arg(long, value_parser = parse_role)]
    pub role: Option<Role>,
    /// Case data (TOML) instead of the built-in cases.
    #[arg(long)]
    pub cases: Option<PathBuf>,
    /// Bind policies and costs to this plant's description instead of the cases' context.
    #[arg(long)]
    pub plant: Option<PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub sandbox: SandboxArgs,
}

pub(crate) fn parse_role(s: &str) -> Result<Role, String> {
    Role::ALL
        .into_iter()
        .find(|r| r.interface() == s)
        .ok_or_else(|| format!("unknown role `{s}` (plant, policy, cost, profile)"))
}

pub fn run(a: ConformArgs) -> anyhow::Result<i32> {
    let rt = a.sandbox.runtime()?;
    let cases = match &a.cases {
        Some(p) => Cases::from_file(p)?,
        None => Cases::default(),
    };
    let reports = run_suites(
        &rt,
        &a.plugin,
        a.role,
        &cases,
        &a.sandbox.sandbox()?,
        a.plant.as_deref(),
    )?;
    let ok = reports.iter().all(|r| r.passed());
    for r in reports.iter().filter(|r| r.passed()) {
        crate::conform::record::mark(&r.hash, r.role);
    }
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({"passed": ok, "reports": reports}))?
        );
    } else {
        for r in &reports {
            print!("{}", r.render());
        }
    }
    Ok(if ok { 0 } else { 2 })
}
