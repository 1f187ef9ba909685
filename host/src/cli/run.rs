//! `pilco-host run` and `pilco-host resume`.

use crate::study::run::episode_line;
use crate::study::runfolder::default_dir;
use crate::study::{PluginPaths, Study, StudyConfig};
use anyhow::{Context, Result, bail};
use clap::Args;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
#[command(after_help = "\
Plugins: --policy and --cost default to rbf_policy.wasm and saturating_cost.wasm, looked for in
this order: next to the plant, in $PILCO_PLUGIN_DIR, in plugins/ next to the pilco-host binary
and one level up, and in the checkout's target/plugins/ (`cargo xtask plugins` builds them).

Configuration: `pilco-host config --plant PLANT.wasm` prints every field with its default and
every setting the plugins declare, commented; the README's \"Configuration\" section explains
them. The run folder's config.toml records the configuration used, every default filled in.")]
pub struct RunArgs {
    #[command(flatten)]
    pub plugins: PluginArgs,
    /// Run configuration (TOML); every field optional.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Learning episodes after the random one(s) (overrides the configuration).
    #[arg(long)]
    pub episodes: Option<u32>,
    /// Seed (overrides the configuration).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Run folder (default: runs/<date>-<time>-seed<S>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Start from the best learned policy of this run folder (e.g. a simulation run): it runs
    /// in place of the random episode(s) and learning starts from it (overrides init-policy).
    #[arg(long, value_name = "RUN_DIR")]
    pub init_policy: Option<PathBuf>,
    /// Learn the model also from this run folder's transitions where this run has none of its
    /// own (e.g. the simulation a car was trained in; repeatable; adds to gp.prior-data).
    #[arg(long, value_name = "RUN_DIR")]
    pub prior_data: Vec<PathBuf>,
    #[command(flatten)]
    pub output: OutputArgs,
}

/// Flags shared by `run` and `resume`.
/// The study's plugins (`run` and `sweep`): the plant, and the policy and cost with their
/// defaults.
#[derive(Args, Debug)]
pub struct PluginArgs {
    /// The plant plugin (e.g. double_integrator.wasm).
    #[arg(long)]
    pub plant: PathBuf,
    /// The policy plugin (default: rbf_policy.wasm next to the plant or in the plugin folder).
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// The cost plugin (default: saturating_cost.wasm, found likewise).
    #[arg(long)]
    pub cost: Option<PathBuf>,
}

impl PluginArgs {
    /// The three plugins' paths, the defaults found (see [`find_plugin`]); the plant must exist.
    pub fn resolve(&self) -> Result<PluginPaths> {
        if !self.plant.exists() {
            bail!("cannot read plugin {}: no such file", self.plant.display());
        }
        let or_find = |given: &Option<PathBuf>, name: &str| match given {
            Some(p) => Ok(p.clone()),
            None => find_plugin(name, &self.plant),
        };
        Ok(PluginPaths {
            plant: self.plant.clone(),
            policy: or_find(&self.policy, "rbf_policy.wasm")?,
            cost: or_find(&self.cost, "saturating_cost.wasm")?,
        })
    }
}

#[derive(Args, Debug)]
pub struct OutputArgs {
    /// Only the summary line at the end (no per-episode lines).
    #[arg(long)]
    pub quiet: bool,
    /// Do not keep compiled components on disk between runs (compile every plugin afresh).
    #[arg(long)]
    pub no_cache: bool,
    /// Serve a live page of the run on 127.0.0.1 while it goes (`pilco-host watch` from
    /// another terminal does the same); `report.html` is written when it ends.
    #[arg(long)]
    pub watch: bool,
    /// The live page's port (0: any free port).
    #[arg(long, default_value_t = 8765, requires = "watch")]
    pub port: u16,
}

impl OutputArgs {
    /// The live page's server for the run in `dir`, when asked for.
    fn serve(&self, dir: &std::path::Path) -> Result<Option<crate::report::live::Server>> {
        if !self.watch {
            return Ok(None);
        }
        let server = crate::report::live::Server::start(dir, self.port)?;
        println!("live page: {}", server.url());
        Ok(Some(server))
    }

    /// After the run: the report page beside it, when the run was watched.
    fn report(&self, dir: &std::path::Path) -> Result<()> {
        if self.watch {
            let out = crate::report::write(dir)?;
            println!("report: {}", out.display());
        }
        Ok(())
    }
}

/// A plugin role whose changed build `resume` may take.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq)]
pub enum ChangedRole {
    Plant,
    Policy,
    Cost,
}

impl ChangedRole {
    fn name(self) -> &'static str {
        match self {
            ChangedRole::Plant => "plant",
            ChangedRole::Policy => "policy",
            ChangedRole::Cost => "cost",
        }
    }
}

#[derive(Args, Debug)]
pub struct ResumeArgs {
    /// The run folder to continue.
    pub dir: PathBuf,
    /// Take a changed build of this plugin (e.g. after fixing a bug in it) instead of refusing
    /// it: it must be the same plugin (name) and fit the recorded episodes; the old and new
    /// sha256 and the episode from which it ran go into run.json and summary.json. Repeatable.
    #[arg(long, value_enum, value_name = "ROLE")]
    pub accept_changed: Vec<ChangedRole>,
    #[command(flatten)]
    pub output: OutputArgs,
}

/// Where shipped plugins are looked for, in order.
pub fn plugin_search_path(near: &Path) -> Vec<PathBuf> {
    let mut dirs = Vec::new();
    if let Some(p) = near.parent() {
        dirs.push(if p.as_os_str().is_empty() {
            PathBuf::from(".")
        } else {
            p.to_path_buf()
        });
    }
    if let Some(d) = std::env::var_os("PILCO_PLUGIN_DIR") {
        dirs.push(PathBuf::from(d));
    }
    if let Ok(exe) = std::env::current_exe()
        && let Some(bin) = exe.parent()
    {
        dirs.push(bin.join("plugins"));
        if let Some(up) = bin.parent() {
            dirs.push(up.join("plugins"));
        }
    }
    dirs.push(Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/plugins"));
    dirs
}

/// Find a shipped plugin by file name; the error lists every place looked in.
pub fn find_plugin(file: &str, near: &Path) -> Result<PathBuf> {
    let dirs = plugin_search_path(near);
    for d in &dirs {
        let p = d.join(file);
        if p.is_file() {
            return Ok(p);
        }
    }
    bail!(
        "cannot find the default plugin {file}; looked in:\n{}\nbuild the plugins with `cargo plugins`, set PILCO_PLUGIN_DIR, or pass its path explicitly",
        dirs.iter()
            .map(|d| format!("  {}", d.display()))
            .collect::<Vec<_>>()
            .join("\n")
    )
}

fn finish(study: &Study) -> Result<i32> {
    let s = study.summary();
    crate::study::figures::write_all(study).context("drawing the figures")?;
    let best = s
        .best_episode
        .and_then(|b| s.episodes.iter().find(|e| e.index == b));
    if let Some(b) = best {
        let opt = s
            .optimum
            .as_ref()
            .map(|o| {
                let cont = match (o.t_star, o.t_star_steps) {
                    (Some(t), Some(n)) => format!("; optimum T* = {t:.4} s ({n:.2} steps)"),
                    _ => String::new(),
                };
                let limited = match (o.limited_min_steps_region, o.limited_t_star) {
                    (Some(n), t) => format!(
                        "; under the limits ({}){}: fewest steps into the region {n}",
                        o.limits.join("; "),
                        t.map(|t| format!(", time optimum {t:.4} s"))
                            .unwrap_or_default()
                    ),
                    (None, _) if !o.limits.is_empty() => {
                        format!(
                            "; under the limits ({}): no minimum found",
                            o.limits.join("; ")
                        )
                    }
                    _ => String::new(),
                };
                format!(
                    "{cont}; fewest steps into the region {}{limited}",
                    o.discrete_min_steps_region
                        .map(|n| n.to_string())
                        .unwrap_or("-".into())
                )
            })
            .unwrap_or_default();
        println!(
            "best episode {} (cost {:.3}): target at step {}, settled from {}{opt}",
            b.index,
            b.cost,
            b.steps_to_target
                .map(|v| v.to_string())
                .unwrap_or("never".into()),
            b.settle_step
                .map(|v| v.to_string())
                .unwrap_or("never".into())
        );
    }
    println!(
        "run folder: {} ({:.1} s of learning)",
        study.folder.dir.display(),
        s.total_wall_s
    );
    Ok(0)
}

pub fn run(a: RunArgs) -> Result<i32> {
    let mut cfg = match &a.config {
        Some(p) => StudyConfig::from_toml(
            &pilco_files::read_regular_text(p, crate::study::runfolder::MAX_META_BYTES)
                .with_context(|| format!("cannot read the configuration {}", p.display()))?,
            &p.display().to_string(),
        )
        .map_err(anyhow::Error::msg)?,
        None => StudyConfig::default(),
    };
    if let Some(e) = a.episodes {
        cfg.learning_episodes = e;
    }
    if let Some(s) = a.seed {
        cfg.seed = s;
    }
    if let Some(p) = a.init_policy {
        cfg.init_policy = Some(p);
    }
    cfg.gp.prior_data.extend(a.prior_data);
    let paths = a.plugins.resolve()?;
    let rt = crate::cli::runtime(a.output.no_cache)?;
    let dir = a.out.unwrap_or_else(|| default_dir(cfg.seed));
    let mut study = Study::create(&rt, cfg, &paths, &dir)?;
    study.quiet = a.output.quiet;
    if !a.output.quiet {
        println!(
            "pilco-host: {} episodes ({} random) of {} steps on {} -> {}",
            study.total_episodes(),
            study.cfg.random_episodes,
            study.horizon,
            study.info.name,
            dir.display()
        );
        if let Some(p) = &study.init_policy {
            println!(
                "  starting from the policy of episode {} of {}",
                p.episode,
                p.source.display()
            );
        }
        if let Some(p) = &study.prior {
            println!(
                "  the model learns also from {} transitions of {} run(s) where this run has none of its own",
                p.states.len(),
                p.sources.len()
            );
        }
    }
    let quiet = a.output.quiet;
    let server = a.output.serve(&dir)?;
    study.run(|s, e| {
        if !quiet {
            println!("{}", episode_line(s, e));
        }
    })?;
    drop(server);
    a.output.report(&dir)?;
    finish(&study)
}

pub fn resume(a: ResumeArgs) -> Result<i32> {
    let rt = crate::cli::runtime(a.output.no_cache)?;
    let accept: Vec<&str> = a.accept_changed.iter().map(|r| r.name()).collect();
    let mut study = Study::resume(&rt, &a.dir, &accept)?;
    if !a.output.quiet {
        for c in study
            .plugin_changes
            .iter()
            .filter(|c| c.from_episode as usize == study.episodes.len())
        {
            println!(
                "note: the {} plugin changed (sha256 {} -> {}, version {} -> {}); episodes from {} on run with the new build",
                c.role,
                &c.from_sha256[..12.min(c.from_sha256.len())],
                &c.to_sha256[..12.min(c.to_sha256.len())],
                c.from_version,
                c.to_version,
                c.from_episode
            );
        }
    }
    study.quiet = a.output.quiet;
    if !a.output.quiet {
        println!(
            "resuming {} at episode {} of {}",
            a.dir.display(),
            study.episodes.len(),
            study.total_episodes()
        );
    }
    let quiet = a.output.quiet;
    let server = a.output.serve(&a.dir)?;
    study.run(|s, e| {
        if !quiet {
            println!("{}", episode_line(s, e));
        }
    })?;
    drop(server);
    a.output.report(&a.dir)?;
    finish(&study)
}
