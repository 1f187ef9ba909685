//! The one plugin wrapper: what every role shares — describe, configure (with the list of known
//! settings on an unknown key), replay of the configuration on a fresh instance after a trap,
//! call statistics — written once over [`RoleGuest`] (`guest.rs`), the glue to each role's generated bindings.
//! The role files (`plant.rs`, `policy.rs`, `cost.rs`, `profile.rs`) implement it for their
//! bindings and add only their own calls and output checks.

use super::error::{CallError, Cause, LoadError};
use super::file::PluginFile;
use super::guest::RoleGuest;
use super::instance::Slot;
use super::runtime::{HostState, Runtime, Sandbox};
use crate::bindings::types::{PluginError as WitError, Setting, SettingSpec};
use std::sync::Arc;
use wasmtime::Store;

/// The largest description the host takes: a plugin describing itself with a 64 MiB name or
/// 200 000 settings is refused, not carried into every message and file.
pub mod limits {
    /// Characters of a plugin's `name` and `version`.
    pub const NAME: usize = 128;
    /// Characters of its `description`.
    pub const DESCRIPTION: usize = 16 * 1024;
    /// Declared settings.
    pub const SETTINGS: usize = 1000;
    /// Characters of a setting's key and unit.
    pub const KEY: usize = 128;
    /// Characters of a setting's doc, or of a text default.
    pub const DOC: usize = 4096;
    /// Entries of a list default.
    pub const LIST: usize = 100_000;
}

/// The checks every role's description gets: sizes within [`limits`], keys unique and
/// non-empty, defaults finite.
pub(crate) fn check_common<G: RoleGuest>(info: &G::Info) -> Result<(), String> {
    for (field, text) in G::identity(info) {
        let max = if field == "description" {
            limits::DESCRIPTION
        } else {
            limits::NAME
        };
        let n = text.chars().count();
        if n > max {
            return Err(format!(
                "describe().{field} has {n} characters, more than the {max} a plugin may declare"
            ));
        }
    }
    let specs = G::settings(info);
    if specs.len() > limits::SETTINGS {
        return Err(format!(
            "describe().settings declares {} settings, more than the {} a plugin may declare",
            specs.len(),
            limits::SETTINGS
        ));
    }
    let mut seen = std::collections::BTreeSet::new();
    for (i, sp) in specs.iter().enumerate() {
        let key = crate::plugin::pipe::sanitize(&sp.key, 40);
        if sp.key.is_empty() || sp.key.chars().count() > limits::KEY {
            return Err(format!(
                "describe().settings[{i}].key must have 1 to {} characters (has {})",
                limits::KEY,
                sp.key.chars().count()
            ));
        }
        if !seen.insert(sp.key.as_str()) {
            return Err(format!("describe().settings declares `{key}` twice"));
        }
        if sp.unit.chars().count() > limits::KEY || sp.doc.chars().count() > limits::DOC {
            return Err(format!(
                "describe().settings `{key}`: unit or doc longer than {} / {} characters",
                limits::KEY,
                limits::DOC
            ));
        }
        use crate::bindings::types::SettingValue as V;
        match &sp.default {
            V::Text(t) if t.chars().count() > limits::DOC => {
                return Err(format!(
                    "describe().settings `{key}`: a text default of more than {} characters",
                    limits::DOC
                ));
            }
            V::Numbers(xs) if xs.len() > limits::LIST => {
                return Err(format!(
                    "describe().settings `{key}`: a list default of more than {} entries",
                    limits::LIST
                ));
            }
            V::Numbers(xs) if xs.iter().any(|x| !x.is_finite()) => {
                return Err(format!("describe().settings `{key}`: a non-finite default"));
            }
            V::Number(x) if !x.is_finite() => {
                return Err(format!("describe().settings `{key}`: the default is {x}"));
            }
            _ => {}
        }
    }
    Ok(())
}

/// A plugin in one role: a sandboxed instance, its description, and the configuration to
/// replay on a fresh instance after a trap.
pub struct Plugin<G: RoleGuest> {
    slot: Slot<G>,
    info: G::Info,
    /// What the checks parsed out of `info`.
    parsed: G::Parsed,
    config: Option<(G::Context, Vec<Setting>)>,
}

impl<G: RoleGuest> Plugin<G> {
    /// Instantiate `file` in role `G::ROLE` under `sandbox` and read its description.
    pub fn new(
        rt: &Arc<Runtime>,
        file: &Arc<PluginFile>,
        sandbox: Sandbox,
    ) -> Result<Self, LoadError> {
        let mut slot = Slot::<G>::new(rt, file, sandbox)?;
        let info = slot
            .call_plain("describe", async |g, s| g.describe(s).await)
            .map_err(|source| LoadError::Describe {
                path: file.path.clone(),
                source,
            })?;
        let parsed = check_common::<G>(&info)
            .and_then(|()| G::check(&info, None))
            .map_err(|detail| LoadError::BadDescription {
                path: file.path.clone(),
                detail,
            })?;
        slot.set_declared_name(G::identity(&info)[0].1);
        Ok(Plugin {
            slot,
            info,
            parsed,
            config: None,
        })
    }

    /// A second instance of the same file under the same sandbox, configured as this one is:
    /// for calls on another thread (e.g. policy searches run side by side). A plugin whose
    /// results depend only on its configuration and inputs (the model roles' contract) gives
    /// the same bits on either instance.
    pub fn sibling(&self) -> anyhow::Result<Self> {
        let rt = self.slot.runtime.clone();
        let mut twin = Plugin::new(&rt, &self.slot.file, self.slot.sandbox.clone())?;
        if let Some((ctx, settings)) = &self.config {
            twin.configure_with(ctx, settings)?;
        }
        Ok(twin)
    }

    /// Count a sibling's calls, their seconds, its traps and the instances it made after
    /// traps as this plugin's (when the sibling is done).
    pub fn absorb(&mut self, sibling: Self) {
        let s = &sibling.slot;
        self.slot.calls += s.calls;
        self.slot.call_seconds += s.call_seconds;
        self.slot.traps += s.traps;
        self.slot.instances += s.instances.saturating_sub(1);
    }

    pub fn name(&self) -> &str {
        self.slot.name()
    }
    pub fn file(&self) -> &Arc<PluginFile> {
        &self.slot.file
    }
    /// The description after the last successful `configure`.
    pub fn info(&self) -> &G::Info {
        &self.info
    }
    /// What the checks parsed out of that description.
    pub fn parsed(&self) -> &G::Parsed {
        &self.parsed
    }
    /// The context of the last successful `configure`.
    pub fn context(&self) -> Option<&G::Context> {
        self.config.as_ref().map(|(c, _)| c)
    }
    /// The sandbox the plugin runs under.
    pub fn sandbox(&self) -> &Sandbox {
        &self.slot.sandbox
    }
    /// Change a per-call limit (e.g. the plant's `reset`).
    pub fn set_limit(&mut self, func: &str, limit: std::time::Duration) {
        self.slot.sandbox.set_limit(func, limit);
    }
    /// Instances made so far (more than 1 after traps).
    pub fn instances(&self) -> u64 {
        self.slot.instances
    }
    /// Calls that trapped so far.
    pub fn traps(&self) -> u64 {
        self.slot.traps
    }
    /// Calls of the host's n² kernels (`pilco:plugin/kernels`) by the current instance.
    pub fn kernel_calls(&self) -> u64 {
        self.slot.kernel_calls()
    }
    /// Calls of the host's RBF moments (`pilco:plugin/kernels` `rbf-moments`) by the current
    /// instance.
    pub fn rbf_calls(&self) -> u64 {
        self.slot.rbf_calls()
    }
    /// (number of calls, seconds spent in them) so far.
    pub fn call_stats(&self) -> (u64, f64) {
        (self.slot.calls, self.slot.call_seconds)
    }

    /// An error of this plugin: `func` returned output that breaks the contract.
    pub(crate) fn invalid(&self, func: &'static str, detail: String) -> CallError {
        self.slot.error(func, Cause::InvalidOutput { detail })
    }

    /// Make a fresh instance if the last one trapped, and replay the configuration on it.
    fn ready(&mut self, func: &'static str) -> Result<(), CallError> {
        self.slot.recover(func)?;
        if self.slot.take_replay()
            && let Some((c, s)) = self.config.clone()
        {
            self.slot
                .call("configure", async |g, st| g.configure(st, &c, &s).await)?;
        }
        Ok(())
    }

    /// Call `func` through `f` on a ready instance (see [`Slot::call`]).
    pub(crate) fn call<R>(
        &mut self,
        func: &'static str,
        f: impl AsyncFnOnce(&G, &mut Store<HostState>) -> wasmtime::Result<Result<R, WitError>>,
    ) -> Result<R, CallError> {
        self.ready(func)?;
        self.slot.call(func, f)
    }

    /// Ask the plugin to describe itself again.
    pub fn describe(&mut self) -> Result<G::Info, CallError> {
        self.ready("describe")?;
        let info = self
            .slot
            .call_plain("describe", async |g, s| g.describe(s).await)?;
        check_common::<G>(&info)
            .and_then(|()| G::check(&info, self.config.as_ref().map(|(c, _)| c)))
            .map_err(|d| self.invalid("describe", d))?;
        Ok(info)
    }

    /// Configure with `ctx` and `settings`; on success the new description is kept and the
    /// configuration is replayed after any later trap.
    pub fn configure_with(
        &mut self,
        ctx: &G::Context,
        settings: &[Setting],
    ) -> Result<G::Info, CallError> {
        self.ready("configure")?;
        let info = self
            .slot
            .call("configure", async |g, s| {
                g.configure(s, ctx, settings).await
            })
            .map_err(|e| with_known_settings(e, G::settings(&self.info)))?;
        let parsed = match check_common::<G>(&info).and_then(|()| G::check(&info, Some(ctx))) {
            Ok(p) => p,
            Err(d) => {
                // the instance now holds a configuration the host refused: start afresh (the
                // previous configuration is replayed) on the next call
                self.slot.poison();
                return Err(self.invalid("configure", d));
            }
        };
        self.info = info.clone();
        self.parsed = parsed;
        self.config = Some((ctx.clone(), settings.to_vec()));
        Ok(info)
    }
}

/// Add the list of known settings to an unknown-setting error.
pub(crate) fn with_known_settings(mut e: CallError, specs: &[SettingSpec]) -> CallError {
    if let Cause::Guest(WitError::UnknownSetting(_)) = &e.cause {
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
