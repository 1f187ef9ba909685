//! The `pilco-host` command line.

mod config;
mod conform;
mod inspect;
mod new;
mod optimum;
mod profile;
mod report;
pub mod run;
mod sweep;

use crate::plugin::{Runtime, Sandbox, default_cache_dir};
use clap::{Args, Parser, Subcommand};
use std::sync::Arc;

/// Learn near time-optimal motion with PILCO; plants, policies, costs and profile transforms are
/// sandboxed WebAssembly components.
#[derive(Parser, Debug)]
#[command(name = "pilco-host", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Show what a plugin is: role, name, version, dimensions, settings.
    Inspect(inspect::InspectArgs),
    /// Check a plugin against its WIT interface's conformance suite.
    Conform(conform::ConformArgs),
    /// Learn a policy for a plant (the seed study with only --plant).
    Run(run::RunArgs),
    /// Continue a run that was interrupted.
    Resume(run::ResumeArgs),
    /// Run the same study over seeds and configuration variants, then tabulate the results.
    Sweep(sweep::SweepArgs),
    /// The time optimum of the double integrator with friction, and its discrete-time minimum.
    Optimum(optimum::OptimumArgs),
    /// Rescale a learned (or the optimal) triangular velocity profile into trapezoids.
    Profile(profile::ProfileArgs),
    /// Create a plugin (plant, policy, cost or profile: a Rust crate; a plant or cost also in
    /// Python, `--lang python`) that builds and conforms as made.
    New(new::NewArgs),
    /// Print the full run configuration with every default, commented, including every setting
    /// the given plugins declare.
    Config(config::ConfigArgs),
    /// Write a self-contained HTML page of a run (or sweep) folder: `report.html` in it.
    Report(report::ReportArgs),
    /// Serve a live page of a run folder on 127.0.0.1 that updates while the run goes.
    Watch(report::WatchArgs),
}

/// Sandbox and cache options shared by the commands that load plugins.
#[derive(Args, Debug, Clone)]
pub struct SandboxArgs {
    /// Per-call time limit for the plugin (milliseconds, 1 to 3600000).
    #[arg(long, default_value_t = 10_000)]
    pub timeout_ms: u64,
    /// Memory cap for the plugin (MiB, 16 to 4096).
    #[arg(long, default_value_t = 512)]
    pub memory_mib: u64,
    /// Do not keep compiled components on disk between runs.
    #[arg(long)]
    pub no_cache: bool,
}

impl SandboxArgs {
    pub fn sandbox(&self) -> anyhow::Result<Sandbox> {
        Sandbox::with_limits("--", self.timeout_ms, self.memory_mib).map_err(anyhow::Error::msg)
    }
    pub fn runtime(&self) -> anyhow::Result<Arc<Runtime>> {
        runtime(self.no_cache)
    }
}

/// The runtime, with the on-disk component cache unless `no_cache`.
pub fn runtime(no_cache: bool) -> anyhow::Result<Arc<Runtime>> {
    Ok(Arc::new(Runtime::new(if no_cache {
        None
    } else {
        default_cache_dir()
    })?))
}

/// Run the command; the exit code is 0 on success, 1 on errors, 2 when a check failed.
pub fn main(cli: Cli) -> i32 {
    let result = match cli.command {
        Command::Inspect(a) => inspect::run(a),
        Command::Conform(a) => conform::run(a),
        Command::Run(a) => run::run(a),
        Command::Resume(a) => run::resume(a),
        Command::Sweep(a) => sweep::run(a),
        Command::Optimum(a) => optimum::run(a),
        Command::Profile(a) => profile::run(a),
        Command::New(a) => new::run(a),
        Command::Config(a) => config::run(a),
        Command::Report(a) => report::report(a),
        Command::Watch(a) => report::watch(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", crate::settings::redact(&format!("{e:#}")));
            1
        }
    }
}
