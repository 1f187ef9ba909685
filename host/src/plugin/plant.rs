//! A plant plugin behind the sandbox, with its outputs checked against its own description.

use super::error::{CallError, Cause, LoadError};
use super::instance::{PluginFile, Slot};
use super::runtime::{Runtime, Sandbox};
use super::validate;
use crate::bindings::plant::{Guest, Observation, PlantInfo};
use crate::bindings::types::Setting;
use std::sync::Arc;

/// A plant instance.
pub struct PlantPlugin {
    slot: Slot<Guest>,
    info: PlantInfo,
    settings: Option<Vec<Setting>>,
}

/// Check a plant's description for internal consistency.
pub fn check_info(info: &PlantInfo) -> Result<(), String> {
    let (d, u) = (info.state.len(), info.control.len());
    if d == 0 {
        return Err("describe().state is empty".into());
    }
    if u == 0 {
        return Err("describe().control is empty".into());
    }
    if !(info.dt.is_finite() && info.dt > 0.0) {
        return Err(format!(
            "describe().dt must be a finite number > 0, got {}",
            info.dt
        ));
    }
    validate::vector("describe().control-min", &info.control_min, u)?;
    validate::vector("describe().control-max", &info.control_max, u)?;
    if let Some(i) = (0..u).find(|&i| info.control_min[i] > info.control_max[i]) {
        return Err(format!(
            "describe(): control-min[{i}] = {} exceeds control-max[{i}] = {}",
            info.control_min[i], info.control_max[i]
        ));
    }
    validate::gaussian("describe().initial-state", &info.initial_state, d)?;
    if let Some(t) = &info.target {
        validate::vector("describe().target", t, d)?;
    }
    if info.horizon == 0 {
        return Err("describe().horizon must be >= 1".into());
    }
    Ok(())
}

impl PlantPlugin {
    /// Instantiate `file` as a plant and read its description.
    pub fn new(
        rt: &Arc<Runtime>,
        file: &Arc<PluginFile>,
        sandbox: Sandbox,
    ) -> Result<Self, LoadError> {
        let mut slot = Slot::<Guest>::new(rt, file, sandbox)?;
        let bad = |detail: String| LoadError::BadSignature {
            path: file.path.clone(),
            export: "plant.describe".into(),
            detail,
        };
        let info = slot
            .call_plain("describe", |g, s| g.call_describe(s))
            .map_err(|e| bad(e.to_string()))?;
        check_info(&info).map_err(bad)?;
        Ok(PlantPlugin {
            slot,
            info,
            settings: None,
        })
    }

    pub fn name(&self) -> &str {
        self.slot.name()
    }
    pub fn file(&self) -> &Arc<PluginFile> {
        &self.slot.file
    }
    /// The description after the last successful `configure`.
    pub fn info(&self) -> &PlantInfo {
        &self.info
    }
    /// Instances made so far (more than 1 after traps).
    pub fn instances(&self) -> u64 {
        self.slot.instances
    }
    /// Calls that trapped so far.
    pub fn traps(&self) -> u64 {
        self.slot.traps
    }
    /// (number of calls, seconds spent in them) so far.
    pub fn call_stats(&self) -> (u64, f64) {
        (self.slot.calls, self.slot.call_seconds)
    }

    fn invalid(&self, func: &'static str, detail: String) -> CallError {
        self.slot.error(func, Cause::InvalidOutput { detail })
    }

    fn replay(&mut self, func: &'static str) -> Result<(), CallError> {
        self.slot.recover(func)?;
        if self.slot.take_replay()
            && let Some(s) = self.settings.clone()
        {
            self.slot
                .call("configure", |g, st| g.call_configure(st, &s))?;
        }
        Ok(())
    }

    /// Ask the plugin to describe itself again.
    pub fn describe(&mut self) -> Result<PlantInfo, CallError> {
        self.replay("describe")?;
        let info = self
            .slot
            .call_plain("describe", |g, s| g.call_describe(s))?;
        check_info(&info).map_err(|d| self.invalid("describe", d))?;
        Ok(info)
    }

    /// Apply settings; on success the new description is kept.
    pub fn configure(&mut self, settings: &[Setting]) -> Result<PlantInfo, CallError> {
        self.replay("configure")?;
        let info = self
            .slot
            .call("configure", |g, s| g.call_configure(s, settings))
            .map_err(|e| with_known_settings(e, &self.info.settings))?;
        check_info(&info).map_err(|d| self.invalid("configure", d))?;
        self.info = info.clone();
        self.settings = Some(settings.to_vec());
        Ok(info)
    }

    fn check_obs(&self, func: &'static str, o: &Observation) -> Result<(), CallError> {
        let d = self.info.state.len();
        validate::vector("observation.state", &o.state, d).map_err(|e| self.invalid(func, e))?;
        if !o.time.is_finite() {
            return Err(self.invalid(func, format!("observation.time is {}", o.time)));
        }
        if let Some(t) = &o.truth {
            validate::vector("observation.truth", t, d).map_err(|e| self.invalid(func, e))?;
        }
        Ok(())
    }

    /// Start an episode.
    pub fn reset(&mut self, seed: u64, episode: u32) -> Result<Observation, CallError> {
        self.replay("reset")?;
        let o = self
            .slot
            .call("reset", |g, s| g.call_reset(s, seed, episode))?;
        self.check_obs("reset", &o)?;
        Ok(o)
    }

    /// One step with `control`.
    pub fn step(&mut self, control: &[f64]) -> Result<Observation, CallError> {
        self.replay("step")?;
        let o = self.slot.call("step", |g, s| g.call_step(s, control))?;
        self.check_obs("step", &o)?;
        Ok(o)
    }

    /// End the episode.
    pub fn stop(&mut self) -> Result<(), CallError> {
        self.replay("stop")?;
        self.slot.call("stop", |g, s| g.call_stop(s))
    }
}

/// Add the list of known settings to an unknown-setting error.
pub(crate) fn with_known_settings(
    mut e: CallError,
    specs: &[crate::bindings::types::SettingSpec],
) -> CallError {
    if let Cause::Guest(crate::bindings::types::PluginError::UnknownSetting(_)) = &e.cause {
        let known: Vec<&str> = specs.iter().map(|s| s.key.as_str()).collect();
        e.hint = Some(format!(
            "this plugin's settings: {}",
            if known.is_empty() {
                "none".to_string()
            } else {
                known.join(", ")
            }
        ));
    }
    e
}
