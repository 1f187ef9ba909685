//! Policy transfer: start a study from the policy another run learned (`init-policy`), e.g. a
//! policy learned on the simulated double integrator, run first on the AlphaBot car and then
//! improved on the car's own data. The source run's best learned episode provides the
//! parameters; they are copied into the new run folder (`init-policy.json`) so that the new
//! run stays self-contained and resumable after the source is gone.

use super::runfolder::RunFolder;
use super::summary::Summary;
use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The policy taken over from another run.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct InitPolicy {
    /// The source run folder.
    pub source: PathBuf,
    /// The source episode whose learned parameters these are.
    pub episode: u32,
    /// The policy plugin that learned them: name, version and sha256 of its component.
    pub policy_name: String,
    pub policy_version: String,
    pub policy_sha256: String,
    pub params: Vec<f64>,
}

pub const FILE: &str = "init-policy.json";

/// Read the best learned policy of the run in `dir` (its summary's best episode, else its last
/// learned episode).
pub fn from_run(dir: &Path) -> Result<InitPolicy> {
    let (folder, _cfg, manifest) = RunFolder::open(dir).with_context(|| {
        format!(
            "init-policy: {} is not a readable run folder",
            dir.display()
        )
    })?;
    let episodes = folder.load_episodes()?;
    let best =
        super::runfolder::read_own(&dir.join("summary.json"), super::runfolder::MAX_META_BYTES)
            .ok()
            .and_then(|s| serde_json::from_str::<Summary>(&s).ok())
            .and_then(|s| s.best_episode);
    let chosen = best
        .and_then(|b| {
            episodes
                .iter()
                .find(|e| e.index == b && e.learned.is_some())
        })
        .or_else(|| episodes.iter().rev().find(|e| e.learned.is_some()));
    let Some(ep) = chosen else {
        bail!(
            "init-policy: the run {} has no learned episode yet ({} episodes, all random)",
            dir.display(),
            episodes.len()
        );
    };
    let learned = ep.learned.as_ref().expect("chosen for being learned");
    Ok(InitPolicy {
        source: std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf()),
        episode: ep.index,
        policy_name: manifest.policy.name.clone(),
        policy_version: manifest.policy.version.clone(),
        policy_sha256: manifest.policy.sha256.clone(),
        params: learned.policy_params.clone(),
    })
}

impl InitPolicy {
    /// Check that these parameters fit the study's policy plugin.
    pub fn check(&self, name: &str, param_count: usize) -> Result<()> {
        if self.params.len() != param_count {
            bail!(
                "init-policy: episode {} of {} has {} policy parameters but policy `{name}` as configured takes {param_count}; configure [policy] as in the source run (its config.toml)",
                self.episode,
                self.source.display(),
                self.params.len()
            );
        }
        if self.policy_name != name {
            bail!(
                "init-policy: the source run {} learned with policy `{}`, this study uses `{name}`",
                self.source.display(),
                self.policy_name
            );
        }
        if let Some(i) = self.params.iter().position(|p| !p.is_finite()) {
            bail!(
                "init-policy: parameter {i} of episode {} of {} is {}",
                self.episode,
                self.source.display(),
                self.params[i]
            );
        }
        Ok(())
    }

    /// Read the copy saved in a run folder, if any.
    pub fn load(folder: &RunFolder) -> Result<Option<InitPolicy>> {
        let p = folder.dir.join(FILE);
        if !p.exists() {
            return Ok(None);
        }
        let s = super::runfolder::read_own(&p, super::runfolder::MAX_META_BYTES)?;
        Ok(Some(
            serde_json::from_str(&s).with_context(|| format!("{} is damaged", p.display()))?,
        ))
    }
}
