//! `pilco-host sweep`: one study over seeds and configuration variants (see `crate::sweep`).

use crate::sweep::exec::{self, Plugins, Status};
use crate::sweep::table::{self, Bar};
use crate::sweep::{self as sw, Layout};
use anyhow::{Context, Result, bail};
use clap::Args;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
#[command(after_help = "\
Each run is an independent `pilco-host run` with its own run folder under OUT/runs/. Running
the same sweep again skips finished runs and resumes interrupted ones; with --print-commands
the runs can go to a batch scheduler instead (GNU parallel, a Slurm job array), after which the
same sweep command collects them. See the README's \"Sweeps\" section.")]
pub struct SweepArgs {
    #[command(flatten)]
    pub plugins: super::run::PluginArgs,
    /// The configuration every run starts from (TOML, as for `run`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Seeds: a range `1..20` (inclusive), a list `1,3,5`, or both (`1..5,9`).
    #[arg(long, default_value = "1..5")]
    pub seeds: String,
    /// A configuration key and the values to try, e.g. `plant.mass=0.48,0.52` (numbers, true/false,
    /// [lists] or words); repeat for more keys: every combination runs, for every seed.
    #[arg(long = "set", value_name = "KEY=V1,V2,...")]
    pub sets: Vec<String>,
    /// Learning episodes of every run (overrides the configuration).
    #[arg(long)]
    pub episodes: Option<u32>,
    /// Runs at a time (separate processes); default: the number of cores.
    #[arg(long)]
    pub jobs: Option<usize>,
    /// The sweep folder (default: sweeps/<date>-<time>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write the runs' configurations and print one independent command per run (for a batch
    /// scheduler), without running them.
    #[arg(long)]
    pub print_commands: bool,
    /// The bar: settled (in the target region to the end) within this many steps. Default: each
    /// run's into-region discrete-time minimum + 1 (under the limits in force) where the plant
    /// declares a linear model.
    #[arg(long, value_name = "STEPS")]
    pub settle_within: Option<usize>,
    /// ... by this learning episode, and in every learning episode after it.
    #[arg(long, default_value_t = 2, value_name = "EPISODE")]
    pub by_episode: u32,
    /// ... and without leaving a limit in force in those episodes (with limits declared).
    #[arg(long)]
    pub no_violations: bool,
    /// Do not keep compiled components on disk between runs.
    #[arg(long)]
    pub no_cache: bool,
}

fn absolute(p: &Path) -> Result<PathBuf> {
    std::fs::canonicalize(p).with_context(|| format!("cannot read plugin {}", p.display()))
}

pub fn run(a: SweepArgs) -> Result<i32> {
    let seeds = sw::parse_seeds(&a.seeds)?;
    let sets = a
        .sets
        .iter()
        .map(|s| sw::parse_set(s))
        .collect::<Result<Vec<_>>>()?;
    if let Some(dup) = sets
        .iter()
        .enumerate()
        .find(|(i, v)| sets[..*i].iter().any(|w| w.key == v.key))
    {
        bail!("--set {} is given twice", dup.1.key);
    }
    if a.by_episode == 0 {
        bail!("--by-episode must be at least 1 (learning episodes count from 1)");
    }
    let base: toml::Table = match &a.config {
        Some(p) => {
            let text = pilco_files::read_regular_text(p, crate::study::runfolder::MAX_META_BYTES)
                .with_context(|| format!("cannot read the configuration {}", p.display()))?;
            crate::study::StudyConfig::from_toml(&text, &p.display().to_string())
                .map_err(anyhow::Error::msg)?;
            toml::from_str(&text).with_context(|| p.display().to_string())?
        }
        None => toml::Table::new(),
    };
    let found = a.plugins.resolve()?;
    let plugins = Plugins {
        plant: absolute(&found.plant)?,
        policy: absolute(&found.policy)?,
        cost: absolute(&found.cost)?,
    };
    let runs = sw::plan(&seeds, &sets)?;
    // every configuration is checked before anything runs
    let texts = runs
        .iter()
        .map(|r| sw::config_for(&base, r, a.episodes))
        .collect::<Result<Vec<_>>>()?;
    // ... and every plugin setting: each distinct configuration (seeds aside) configures the
    // plugins once, as its runs would, before any run starts
    let rt = super::runtime(a.no_cache)?;
    let paths = crate::study::PluginPaths {
        plant: plugins.plant.clone(),
        policy: plugins.policy.clone(),
        cost: plugins.cost.clone(),
    };
    let mut checked = std::collections::BTreeSet::new();
    for (r, text) in runs.iter().zip(&texts) {
        let mut cfg =
            crate::study::StudyConfig::from_toml(text, &r.label).map_err(anyhow::Error::msg)?;
        cfg.seed = 0;
        if checked.insert(cfg.to_toml()) {
            crate::study::Study::check_setup(&rt, &cfg, &paths)
                .with_context(|| format!("the configuration of run {}", r.label))?;
        }
    }
    let dir = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("sweeps").join(crate::study::runfolder::stamp()));
    let layout = Layout::create(&dir)?;
    for (r, text) in runs.iter().zip(&texts) {
        let path = layout.config(r);
        match std::fs::read_to_string(&path) {
            Ok(old) if old == *text => {}
            Ok(_) if layout.run_dir(r).join("run.json").exists() => bail!(
                "{} already holds run {} with another configuration; use another --out",
                dir.display(),
                r.label
            ),
            _ => std::fs::write(&path, text)
                .with_context(|| format!("writing {}", path.display()))?,
        }
    }
    let exe = std::env::current_exe().context("locating the pilco-host binary")?;
    if a.print_commands {
        for r in &runs {
            println!(
                "{}",
                exec::shell_line(&exe, &exec::args(&plugins, &layout, r, a.no_cache))
            );
        }
        return Ok(0);
    }
    let jobs = a.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    if jobs == 0 || jobs > 256 {
        bail!("--jobs must be 1 to 256, got {jobs}");
    }
    println!(
        "pilco-host sweep: {} runs, {jobs} at a time -> {}",
        runs.len(),
        dir.display()
    );
    let total = runs.len();
    let statuses = exec::execute(
        &exe,
        &plugins,
        &layout,
        &runs,
        jobs,
        a.no_cache,
        &|n, r, st| {
            let what = match st {
                Status::Finished => "already finished".to_string(),
                Status::Done { seconds } => format!("done in {seconds:.1} s"),
                Status::Failed { code, reason } => format!(
                    "FAILED (exit {}): {reason}",
                    code.map(|c| c.to_string()).unwrap_or("-".into())
                ),
            };
            println!("  [{n}/{total}] {}: {what}", r.label);
        },
    );
    let results = table::collect(
        &layout,
        &runs,
        &statuses,
        Bar {
            settle_within: a.settle_within,
            by_episode: a.by_episode,
            no_violations: a.no_violations,
        },
    );
    results.write(&layout)?;
    crate::sweep::figure::write(&layout.dir, &results).context("drawing settle.svg")?;
    println!("{}", results.describe());
    println!(
        "results: {} and {}",
        dir.join("results.csv").display(),
        dir.join("results.json").display()
    );
    Ok(
        if statuses.iter().any(|s| matches!(s, Status::Failed { .. })) {
            1
        } else {
            0
        },
    )
}
