//! The run folder: `config.toml` (the exact configuration used), `run.json` (plugins with
//! their hashes, versions), `episodes/ep-NNN.json` (one per episode, each written atomically:
//! to a temporary file, synced, then renamed), `summary.json` and the figures. A run killed at
//! any moment leaves only whole episode files behind, so `resume` can continue it.

use super::config::StudyConfig;
use super::episode::Episode;
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// One plugin of the run.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PluginRecord {
    pub path: PathBuf,
    pub sha256: String,
    pub name: String,
    pub version: String,
}

/// `run.json`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Manifest {
    pub host_version: String,
    pub wit_package: String,
    pub plant: PluginRecord,
    pub policy: PluginRecord,
    pub cost: PluginRecord,
    pub created_unix: u64,
}

pub struct RunFolder {
    pub dir: PathBuf,
}

/// Write `data` to `path` atomically (temporary file in the same folder, fsync, rename).
pub fn write_atomic(path: &Path, data: &[u8]) -> Result<()> {
    let dir = path.parent().context("a file path has a parent")?;
    let tmp = dir.join(format!(
        ".{}.tmp",
        path.file_name().and_then(|n| n.to_str()).unwrap_or("file")
    ));
    let mut f =
        std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    f.write_all(data)
        .with_context(|| format!("writing {}", tmp.display()))?;
    f.sync_all()
        .with_context(|| format!("syncing {}", tmp.display()))?;
    drop(f);
    std::fs::rename(&tmp, path)
        .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

impl RunFolder {
    /// Create a new run folder (it must not hold a run already).
    pub fn create(dir: &Path, cfg: &StudyConfig, manifest: &Manifest) -> Result<Self> {
        if dir.join("run.json").exists() {
            bail!(
                "{} already holds a run; continue it with `pilco-host resume {}` or choose another --out",
                dir.display(),
                dir.display()
            );
        }
        std::fs::create_dir_all(dir.join("episodes"))
            .with_context(|| format!("creating the run folder {}", dir.display()))?;
        let rf = RunFolder {
            dir: dir.to_path_buf(),
        };
        write_atomic(&dir.join("config.toml"), cfg.to_toml().as_bytes())?;
        write_atomic(
            &dir.join("run.json"),
            serde_json::to_string_pretty(manifest)?.as_bytes(),
        )?;
        Ok(rf)
    }

    /// Open an existing run folder; returns it with its configuration and manifest.
    pub fn open(dir: &Path) -> Result<(Self, StudyConfig, Manifest)> {
        let cfg_path = dir.join("config.toml");
        let text = std::fs::read_to_string(&cfg_path).with_context(|| {
            format!(
                "{} is not a run folder (no readable config.toml)",
                dir.display()
            )
        })?;
        let cfg = StudyConfig::from_toml(&text, &cfg_path.display().to_string())
            .map_err(anyhow::Error::msg)?;
        let man_path = dir.join("run.json");
        let manifest: Manifest = serde_json::from_str(
            &std::fs::read_to_string(&man_path)
                .with_context(|| format!("reading {}", man_path.display()))?,
        )
        .with_context(|| format!("{} is damaged", man_path.display()))?;
        Ok((
            RunFolder {
                dir: dir.to_path_buf(),
            },
            cfg,
            manifest,
        ))
    }

    pub fn episode_path(&self, index: u32) -> PathBuf {
        self.dir
            .join("episodes")
            .join(format!("ep-{index:03}.json"))
    }

    pub fn write_episode(&self, ep: &Episode) -> Result<()> {
        write_atomic(
            &self.episode_path(ep.index),
            serde_json::to_string(ep)?.as_bytes(),
        )
    }

    /// The complete episodes 0, 1, ... in order (stops at the first missing one; leftover
    /// temporary files of an interrupted write are removed).
    pub fn load_episodes(&self) -> Result<Vec<Episode>> {
        let dir = self.dir.join("episodes");
        if let Ok(rd) = std::fs::read_dir(&dir) {
            for e in rd.flatten() {
                if e.file_name().to_string_lossy().ends_with(".tmp") {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
        let mut out = Vec::new();
        loop {
            let p = self.episode_path(out.len() as u32);
            if !p.exists() {
                break;
            }
            let ep: Episode = serde_json::from_str(
                &std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?,
            )
            .with_context(|| format!("{} is damaged", p.display()))?;
            if ep.index as usize != out.len() {
                bail!(
                    "{} holds episode {}, expected {}",
                    p.display(),
                    ep.index,
                    out.len()
                );
            }
            out.push(ep);
        }
        Ok(out)
    }

    /// Save an aborted episode as `aborted/ep-NNN-try-K.json` (K counts attempts); returns its path.
    pub fn write_aborted(&self, ep: &Episode) -> Result<PathBuf> {
        let dir = self.dir.join("aborted");
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        let mut k = 1;
        let path = loop {
            let p = dir.join(format!("ep-{:03}-try-{k}.json", ep.index));
            if !p.exists() {
                break p;
            }
            k += 1;
        };
        write_atomic(&path, serde_json::to_string(ep)?.as_bytes())?;
        Ok(path)
    }

    /// All aborted episodes, in file-name order.
    pub fn load_aborted(&self) -> Result<Vec<Episode>> {
        let dir = self.dir.join("aborted");
        let mut files: Vec<PathBuf> = match std::fs::read_dir(&dir) {
            Ok(rd) => rd
                .flatten()
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "json"))
                .collect(),
            Err(_) => return Ok(Vec::new()),
        };
        files.sort();
        files
            .iter()
            .map(|p| -> Result<Episode> {
                serde_json::from_str(&std::fs::read_to_string(p)?)
                    .with_context(|| format!("{} is damaged", p.display()))
            })
            .collect()
    }

    pub fn write_json(&self, name: &str, v: &impl Serialize) -> Result<()> {
        write_atomic(
            &self.dir.join(name),
            serde_json::to_string_pretty(v)?.as_bytes(),
        )
    }
}

/// A fresh run folder name under `runs/`: `runs/<YYYYmmdd-HHMMSS>-seed<S>`.
pub fn default_dir(seed: u64) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // civil date from days since 1970-01-01 (Howard Hinnant's algorithm)
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + if m <= 2 { 1 } else { 0 };
    PathBuf::from("runs").join(format!(
        "{y:04}{m:02}{d:02}-{:02}{:02}{:02}-seed{seed}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    ))
}
