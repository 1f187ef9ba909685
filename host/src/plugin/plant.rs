//! A plant plugin behind the sandbox, with its outputs checked against its own description.

use super::error::{CallError, Role};
use super::guest::{RoleGuest, role_glue};
use super::role::Plugin;
use super::runtime::HostState;
use super::task::Task;
use super::validate;
use crate::bindings::plant;
use crate::bindings::plant::{Guest, Observation, PlantInfo};
use crate::bindings::types::{PluginError as WitError, Setting};
use std::future::Future;
use wasmtime::Store;

/// A plant instance.
pub type PlantPlugin = Plugin<Guest>;

/// Largest magnitude of a control bound the host accepts: bounds are sampled uniformly by the
/// random episode and enter the GP's inputs, so they must be finite and of a physical size.
pub const MAX_CONTROL_BOUND: f64 = 1e9;
/// Longest episode a plant may declare (steps).
pub const MAX_HORIZON: u32 = 10_000;

/// Check a plant's description for internal consistency; returns its parsed task.
pub fn check_info(info: &PlantInfo) -> Result<Task, String> {
    let (d, u) = (info.state.len(), info.control.len());
    if d == 0 {
        return Err("describe().state is empty".into());
    }
    if u == 0 {
        return Err("describe().control is empty".into());
    }
    if d > 64 || u > 64 {
        return Err(format!(
            "describe() declares {d} states and {u} controls; at most 64 of each are supported"
        ));
    }
    if !(info.dt.is_finite() && info.dt > 0.0) {
        return Err(format!(
            "describe().dt must be a finite number > 0, got {}",
            info.dt
        ));
    }
    validate::vector("describe().control-min", &info.control_min, u)?;
    validate::vector("describe().control-max", &info.control_max, u)?;
    for i in 0..u {
        let (lo, hi) = (info.control_min[i], info.control_max[i]);
        if lo > hi {
            return Err(format!(
                "describe(): control-min[{i}] = {lo} exceeds control-max[{i}] = {hi}"
            ));
        }
        if lo.abs() > MAX_CONTROL_BOUND || hi.abs() > MAX_CONTROL_BOUND {
            return Err(format!(
                "describe(): control bounds [{}, {}] of control {i} exceed ±{MAX_CONTROL_BOUND:e}; give the plant's physical limits",
                validate::num(lo),
                validate::num(hi)
            ));
        }
    }
    validate::gaussian("describe().initial-state", &info.initial_state, d)?;
    let task = Task::from_info(info)?;
    if info.horizon == 0 || info.horizon > MAX_HORIZON {
        return Err(format!(
            "describe().horizon must be in 1..={MAX_HORIZON}, got {}",
            info.horizon
        ));
    }
    Ok(task)
}

impl PlantPlugin {
    /// The task of the plant's current description (parsed once, when it was checked).
    pub fn task(&self) -> &Task {
        self.parsed()
    }

    /// Apply settings; on success the new description is kept.
    pub fn configure(&mut self, settings: &[Setting]) -> Result<PlantInfo, CallError> {
        self.configure_with(&(), settings)
    }

    fn check_obs(&self, func: &'static str, o: &Observation) -> Result<(), CallError> {
        let d = self.info().state.len();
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
        let o = self.call("reset", async |g, s| g.call_reset(s, seed, episode).await)?;
        self.check_obs("reset", &o)?;
        Ok(o)
    }

    /// One step with `control`.
    pub fn step(&mut self, control: &[f64]) -> Result<Observation, CallError> {
        let o = self.call("step", async |g, s| g.call_step(s, control).await)?;
        self.check_obs("step", &o)?;
        Ok(o)
    }

    /// End the episode.
    pub fn stop(&mut self) -> Result<(), CallError> {
        self.call("stop", async |g, s| g.call_stop(s).await)
    }
}

impl RoleGuest for plant::Guest {
    const ROLE: Role = Role::Plant;
    type Indices = plant::GuestIndices;
    type Info = plant::PlantInfo;
    type Context = ();
    role_glue!(plant, plant::PlantInfo);
    fn configure(
        &self,
        store: &mut Store<HostState>,
        _ctx: &(),
        settings: &[Setting],
    ) -> impl Future<Output = wasmtime::Result<Result<Self::Info, WitError>>> {
        self.call_configure(store, settings)
    }
    type Parsed = Task;
    fn check(info: &Self::Info, _ctx: Option<&()>) -> Result<Task, String> {
        check_info(info)
    }
}
