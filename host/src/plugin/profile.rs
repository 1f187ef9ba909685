//! A velocity-profile transform plugin behind the sandbox.

use super::error::{CallError, Cause, LoadError};
use super::instance::{PluginFile, Slot};
use super::runtime::{Runtime, Sandbox};
use crate::bindings::profile::{Guest, ProfileInfo, ProfileLimits, VelocityProfile};
use crate::bindings::types::Setting;
use std::sync::Arc;

/// A profile-transform instance.
pub struct ProfilePlugin {
    slot: Slot<Guest>,
    info: ProfileInfo,
}

/// Check that a profile has >= 2 finite breakpoints with increasing times.
pub fn check_profile(what: &str, p: &VelocityProfile) -> Result<(), String> {
    if p.points.len() < 2 {
        return Err(format!(
            "{what} has {} breakpoints, needs at least 2",
            p.points.len()
        ));
    }
    for (i, b) in p.points.iter().enumerate() {
        if !b.t.is_finite() || !b.v.is_finite() {
            return Err(format!(
                "{what}.points[{i}] = ({}, {}) is not finite",
                b.t, b.v
            ));
        }
        if i > 0 && b.t <= p.points[i - 1].t {
            return Err(format!(
                "{what}: times must increase, but points[{i}].t = {} follows {}",
                b.t,
                p.points[i - 1].t
            ));
        }
    }
    Ok(())
}

impl ProfilePlugin {
    pub fn new(
        rt: &Arc<Runtime>,
        file: &Arc<PluginFile>,
        sandbox: Sandbox,
    ) -> Result<Self, LoadError> {
        let mut slot = Slot::<Guest>::new(rt, file, sandbox)?;
        let info = slot
            .call_plain("describe", |g, s| g.call_describe(s))
            .map_err(|e| LoadError::BadSignature {
                path: file.path.clone(),
                export: "profile.describe".into(),
                detail: e.to_string(),
            })?;
        Ok(ProfilePlugin { slot, info })
    }

    pub fn name(&self) -> &str {
        self.slot.name()
    }
    pub fn file(&self) -> &Arc<PluginFile> {
        &self.slot.file
    }
    pub fn info(&self) -> &ProfileInfo {
        &self.info
    }

    /// Transform `input` under `limits` as `request` asks.
    pub fn transform(
        &mut self,
        input: &VelocityProfile,
        limits: ProfileLimits,
        request: &[Setting],
    ) -> Result<VelocityProfile, CallError> {
        let out = self
            .slot
            .call("transform", |g, s| {
                g.call_transform(s, input, limits, request)
            })
            .map_err(|e| super::plant::with_known_settings(e, &self.info.settings))?;
        check_profile("transform()", &out).map_err(|detail| {
            self.slot
                .error("transform", Cause::InvalidOutput { detail })
        })?;
        Ok(out)
    }
}
