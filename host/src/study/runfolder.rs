//! The run folder: `config.toml` (the exact configuration used), `run.json` (plugins with
//! their hashes, versions), `episodes/ep-NNN.json` (one per episode, each written atomically:
//! to a temporary file, synced, then renamed), `summary.json` and the figures. A run killed at
//! any moment leaves only whole episode files behind, so `resume` can continue it. One process at
//! a time works on a run folder (an exclusive lock on `run.lock`), every file is checked to read
//! back as written before it replaces the old one, and `run.json` records the configuration so
//! that a resumed run refuses a changed one.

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

/// A plugin replaced while the run was resumed (`pilco-host resume --accept-changed ROLE`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PluginChange {
    /// `plant`, `policy` or `cost`.
    pub role: String,
    pub from_sha256: String,
    pub to_sha256: String,
    pub from_version: String,
    pub to_version: String,
    /// Episodes already in the run folder when the new plugin took over: episodes with this
    /// index or higher ran with it.
    pub from_episode: u32,
    pub unix_time: u64,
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
    /// SHA-256 of `config.toml` as the run wrote it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub config_sha256: Option<String>,
    /// The configuration the run started with (a resumed run must keep it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub config: Option<StudyConfig>,
    /// Plugins replaced on resume, oldest first (the records above name the current ones).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub changes: Vec<PluginChange>,
}

pub struct RunFolder {
    pub dir: PathBuf,
    /// The exclusive lock on `run.lock`, held while this process works on the folder.
    lock: Option<std::fs::File>,
}

/// Name of the lock file in a run folder.
pub const LOCK: &str = "run.lock";

/// Serialise `v` as JSON and check that it reads back as the same value: a non-finite number
/// (which JSON cannot hold) or anything else that would not survive is an error, not a file
/// that a later `resume` cannot read.
pub fn to_json_checked<T>(what: &str, v: &T, pretty: bool) -> Result<String>
where
    T: Serialize + serde::de::DeserializeOwned + PartialEq,
{
    let text = if pretty {
        serde_json::to_string_pretty(v)?
    } else {
        serde_json::to_string(v)?
    };
    match serde_json::from_str::<T>(&text) {
        Ok(back) if back == *v => Ok(text),
        Ok(_) => bail!(
            "{what} holds a value that JSON cannot represent (a non-finite number?); not written"
        ),
        Err(e) => bail!("{what} would not read back ({e}); not written"),
    }
}

/// Write `data` to `path` atomically: a temporary created exclusively in the same folder,
/// synced, renamed over `path`; a symbolic link at `path` is replaced, never followed.
pub fn write_atomic(path: &Path, data: &[u8]) -> Result<()> {
    Ok(pilco_files::write_atomic(path, data)?)
}

/// Largest `config.toml` or `run.json` a run folder may hold.
pub const MAX_META_BYTES: u64 = pilco_files::MAX_CONFIG_BYTES;
/// Largest episode file (a 40-step episode of the study is about 60 KB; a car run's or a
/// large policy's a few MB).
pub const MAX_EPISODE_BYTES: u64 = 64 << 20;

/// A run folder's own file as text: never through a symbolic link, never a FIFO, at most `max`
/// bytes.
pub fn read_own(path: &Path, max: u64) -> Result<String> {
    Ok(pilco_files::read_own_text(path, max)?)
}

impl RunFolder {
    /// Create a new run folder (it must not hold a run already).
    pub fn create(dir: &Path, cfg: &StudyConfig, manifest: &Manifest) -> Result<Self> {
        if pilco_files::exists_own(&dir.join("run.json"))? {
            bail!(
                "{} already holds a run; continue it with `pilco-host resume {}` or choose another --out",
                dir.display(),
                dir.display()
            );
        }
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating the run folder {}", dir.display()))?;
        pilco_files::own_dir(&dir.join("episodes"))?;
        let mut rf = RunFolder {
            dir: dir.to_path_buf(),
            lock: None,
        };
        rf.lock()?;
        if pilco_files::exists_own(&dir.join("run.json"))? {
            bail!("{} already holds a run (started meanwhile)", dir.display());
        }
        let toml = cfg.to_toml();
        let mut manifest = manifest.clone();
        manifest.config_sha256 = Some(crate::plugin::runtime::sha256_hex(toml.as_bytes()));
        manifest.config = Some(cfg.clone());
        write_atomic(&dir.join("config.toml"), toml.as_bytes())?;
        write_atomic(
            &dir.join("run.json"),
            to_json_checked("run.json", &manifest, true)?.as_bytes(),
        )?;
        Ok(rf)
    }

    /// Rewrite `run.json` (atomically, checked to read back).
    pub fn write_manifest(&self, manifest: &Manifest) -> Result<()> {
        write_atomic(
            &self.dir.join("run.json"),
            to_json_checked("run.json", manifest, true)?.as_bytes(),
        )
    }

    /// Take the folder's exclusive lock; if another process holds it, the error names it.
    pub fn lock(&mut self) -> Result<()> {
        if self.lock.is_some() {
            return Ok(());
        }
        let path = self.dir.join(LOCK);
        let mut f = pilco_files::open_own(&path)?;
        match f.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let holder = pilco_files::read_own_text(&path, 4096).unwrap_or_default();
                let holder = crate::plugin::pipe::sanitize(holder.trim(), 300);
                bail!(
                    "{} is in use by another process ({}); wait for it to finish or stop it",
                    self.dir.display(),
                    if holder.is_empty() {
                        "it has just taken the lock and not yet written its pid".to_string()
                    } else {
                        holder
                    }
                );
            }
            Err(std::fs::TryLockError::Error(e)) => {
                return Err(e).with_context(|| format!("locking {}", path.display()));
            }
        }
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        let args: Vec<String> = std::env::args().collect();
        f.set_len(0)?;
        writeln!(
            f,
            "pid {} since unix time {secs}: {}",
            std::process::id(),
            crate::plugin::pipe::sanitize(&args.join(" "), 200)
        )?;
        f.sync_all()?;
        self.lock = Some(f);
        Ok(())
    }

    /// Open an existing run folder; returns it with its configuration and manifest.
    pub fn open(dir: &Path) -> Result<(Self, StudyConfig, Manifest)> {
        let cfg_path = dir.join("config.toml");
        if !pilco_files::exists_own(&cfg_path)? {
            bail!("{} is not a run folder (no config.toml)", dir.display());
        }
        let text = read_own(&cfg_path, MAX_META_BYTES)?;
        let cfg = StudyConfig::from_toml(&text, &cfg_path.display().to_string())
            .map_err(anyhow::Error::msg)?;
        let man_path = dir.join("run.json");
        let manifest: Manifest = serde_json::from_str(&read_own(&man_path, MAX_META_BYTES)?)
            .with_context(|| format!("{} is damaged", man_path.display()))?;
        if let Some(started) = &manifest.config {
            check_unchanged(started, &cfg)
                .map_err(|e| anyhow::anyhow!("{}: {e}", cfg_path.display()))?;
        }
        Ok((
            RunFolder {
                dir: dir.to_path_buf(),
                lock: None,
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
        let path = self.episode_path(ep.index);
        let what = format!("episode {} ({})", ep.index, path.display());
        ep.check_finite()
            .map_err(|e| anyhow::anyhow!("{what}: {e}; not written"))?;
        write_atomic(&path, to_json_checked(&what, ep, false)?.as_bytes())
    }

    /// The complete episodes 0, 1, ... in order. Their files must run without a gap, each a
    /// regular file of the folder's own (no link) of at most [`MAX_EPISODE_BYTES`]; leftover
    /// temporaries of an interrupted write are removed.
    pub fn load_episodes(&self) -> Result<Vec<Episode>> {
        let dir = self.dir.join("episodes");
        if !pilco_files::exists_own(&dir)? {
            return Ok(Vec::new());
        }
        pilco_files::own_dir(&dir)?;
        let mut indices = std::collections::BTreeSet::new();
        for e in std::fs::read_dir(&dir)
            .with_context(|| format!("listing {}", dir.display()))?
            .flatten()
        {
            let name = e.file_name().to_string_lossy().into_owned();
            if pilco_files::is_temporary(&name) {
                let _ = std::fs::remove_file(e.path());
            } else if let Some(i) = name
                .strip_prefix("ep-")
                .and_then(|n| n.strip_suffix(".json"))
                .and_then(|n| n.parse::<u32>().ok())
            {
                indices.insert(i);
            }
        }
        let mut out = Vec::new();
        for (k, i) in indices.iter().enumerate() {
            if *i as usize != k {
                bail!(
                    "{}: episode files must run ep-000.json, ep-001.json, ... without a gap; episode {k} is missing but {} exists",
                    dir.display(),
                    self.episode_path(*i).display()
                );
            }
            let p = self.episode_path(*i);
            let ep: Episode = serde_json::from_str(&read_own(&p, MAX_EPISODE_BYTES)?)
                .with_context(|| format!("{} is damaged", p.display()))?;
            if ep.index != *i {
                bail!("{} holds episode {}, expected {i}", p.display(), ep.index);
            }
            out.push(ep);
        }
        Ok(out)
    }

    /// Save an aborted episode as `aborted/ep-NNN-try-K.json` (K counts attempts); returns its path.
    pub fn write_aborted(&self, ep: &Episode) -> Result<PathBuf> {
        let dir = self.dir.join("aborted");
        pilco_files::own_dir(&dir)?;
        let mut k = 1;
        let path = loop {
            let p = dir.join(format!("ep-{:03}-try-{k}.json", ep.index));
            if !pilco_files::exists_own(&p)?
                && !pilco_files::exists_own(&p.with_extension("raw.json"))?
            {
                break p;
            }
            k += 1;
        };
        let what = format!("aborted episode {} ({})", ep.index, path.display());
        let checked = ep
            .check_finite()
            .map_err(|e| anyhow::anyhow!("{what}: {e}"))
            .and_then(|()| to_json_checked(&what, ep, false));
        match checked {
            Ok(text) => write_atomic(&path, text.as_bytes())?,
            Err(e) => {
                // not a valid episode any more (a non-finite number): the trajectory is still
                // saved, with JSON's null for what JSON cannot hold, where `resume` skips it
                let raw = path.with_extension("raw.json");
                let text = serde_json::to_string(ep)?;
                write_atomic(&raw, text.as_bytes())?;
                eprintln!(
                    "note: {e:#}; saved as {} (not read back by `resume`)",
                    raw.display()
                );
                return Ok(raw);
            }
        }
        Ok(path)
    }

    /// All aborted episodes, in file-name order.
    pub fn load_aborted(&self) -> Result<Vec<Episode>> {
        let dir = self.dir.join("aborted");
        let mut files: Vec<PathBuf> = match std::fs::read_dir(&dir) {
            Ok(rd) => rd
                .flatten()
                .map(|e| e.path())
                .filter(|p| {
                    p.extension().is_some_and(|x| x == "json")
                        && !p.to_string_lossy().ends_with(".raw.json")
                })
                .collect(),
            Err(_) => return Ok(Vec::new()),
        };
        files.sort();
        files
            .iter()
            .map(|p| -> Result<Episode> {
                serde_json::from_str(&read_own(p, MAX_EPISODE_BYTES)?)
                    .with_context(|| format!("{} is damaged", p.display()))
            })
            .collect()
    }

    pub fn write_json<T>(&self, name: &str, v: &T) -> Result<()>
    where
        T: Serialize + serde::de::DeserializeOwned + PartialEq,
    {
        write_atomic(
            &self.dir.join(name),
            to_json_checked(name, v, true)?.as_bytes(),
        )
    }
}

/// The configuration of a resumed run must be the one it started with; the error names the
/// first field that differs.
fn check_unchanged(started: &StudyConfig, now: &StudyConfig) -> Result<(), String> {
    if started == now {
        return Ok(());
    }
    let a = toml::Value::try_from(started).map_err(|e| e.to_string())?;
    let b = toml::Value::try_from(now).map_err(|e| e.to_string())?;
    let field = first_difference(&a, &b, "").unwrap_or_else(|| "(a value)".into());
    let show = |v: &toml::Value, path: &str| {
        lookup(v, path)
            .map(|x| x.to_string())
            .unwrap_or_else(|| "absent".into())
    };
    Err(format!(
        "`{field}` is {} now but the run started with {}; a resumed run must keep its configuration (start a new run to change it)",
        show(&b, &field),
        show(&a, &field)
    ))
}

fn first_difference(a: &toml::Value, b: &toml::Value, path: &str) -> Option<String> {
    let join = |k: &str| {
        if path.is_empty() {
            k.to_string()
        } else {
            format!("{path}.{k}")
        }
    };
    match (a, b) {
        (toml::Value::Table(x), toml::Value::Table(y)) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            keys.into_iter().find_map(|k| match (x.get(k), y.get(k)) {
                (Some(u), Some(v)) => first_difference(u, v, &join(k)),
                _ => Some(join(k)),
            })
        }
        _ if a == b => None,
        _ => Some(path.to_string()),
    }
}

fn lookup<'a>(v: &'a toml::Value, path: &str) -> Option<&'a toml::Value> {
    path.split('.')
        .filter(|k| !k.is_empty())
        .try_fold(v, |v, k| v.as_table()?.get(k))
}

/// A fresh run folder name under `runs/`: `runs/<YYYYmmdd-HHMMSS>-seed<S>`.
pub fn default_dir(seed: u64) -> PathBuf {
    PathBuf::from("runs").join(format!("{}-seed{seed}", stamp()))
}

/// The current UTC time as `YYYYMMDD-HHMMSS` (for default folder names).
pub fn stamp() -> String {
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
    format!(
        "{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}
