//! A velocity-profile transform plugin behind the sandbox.

use super::error::{CallError, Role};
use super::guest::{RoleGuest, role_glue};
use super::role::Plugin;
use super::runtime::HostState;
use crate::bindings::profile;
use crate::bindings::profile::{Guest, ProfileLimits, VelocityProfile};
use crate::bindings::types::{PluginError as WitError, Setting};
use std::future::Future;
use wasmtime::Store;

/// A profile-transform instance.
pub type ProfilePlugin = Plugin<Guest>;

/// Most breakpoints a profile may have.
pub const MAX_POINTS: usize = 10_000;

/// Check that a profile has >= 2 finite breakpoints with increasing times.
pub fn check_profile(what: &str, p: &VelocityProfile) -> Result<(), String> {
    if p.points.len() < 2 || p.points.len() > MAX_POINTS {
        return Err(format!(
            "{what} has {} breakpoints, needs 2 to {MAX_POINTS}",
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
    /// Transform `input` under `limits` as `request` asks. The output is checked as the host
    /// checks every plugin's output: a well-formed profile (see [`check_profile`]), at rest at
    /// both ends, never backwards, covering the input's distance, within the limits.
    pub fn transform(
        &mut self,
        input: &VelocityProfile,
        limits: ProfileLimits,
        request: &[Setting],
    ) -> Result<VelocityProfile, CallError> {
        let out = self
            .call("transform", async |g, s| {
                g.call_transform(s, input, limits, request).await
            })
            .map_err(|e| super::role::with_known_settings(e, &self.info().settings))?;
        check_profile("transform()", &out)
            .and_then(|_| check_against(&out, input, limits))
            .map_err(|detail| self.invalid("transform", detail))?;
        Ok(out)
    }
}

/// Area under a piecewise-linear profile (m).
pub fn distance(p: &VelocityProfile) -> f64 {
    p.points
        .windows(2)
        .map(|w| 0.5 * (w[0].v + w[1].v) * (w[1].t - w[0].t))
        .sum()
}

/// A transform's output against its input and limits: rest to rest, forwards, the same
/// distance (to 1e-6 relative), slopes within a-max and speeds within v-max (to 1e-6 relative).
pub fn check_against(
    out: &VelocityProfile,
    input: &VelocityProfile,
    limits: ProfileLimits,
) -> Result<(), String> {
    let rel = 1e-6;
    let scale = out.points.iter().fold(0.0f64, |m, b| m.max(b.v.abs()));
    let (first, last) = (&out.points[0], &out.points[out.points.len() - 1]);
    if first.v.abs() > rel * scale.max(1.0) || last.v.abs() > rel * scale.max(1.0) {
        return Err(format!(
            "the profile is not at rest at its ends (v = {} at t = {}, v = {} at t = {})",
            first.v, first.t, last.v, last.t
        ));
    }
    if let Some((i, b)) = out
        .points
        .iter()
        .enumerate()
        .find(|(_, b)| b.v < -rel * scale.max(1.0))
    {
        return Err(format!(
            "points[{i}] has a negative speed {} at t = {}",
            b.v, b.t
        ));
    }
    let (want, got) = (distance(input), distance(out));
    if (got - want).abs() > rel * want.abs().max(1e-9) + 1e-12 {
        return Err(format!(
            "the profile covers {got} m, the input {want} m: a transform must keep the distance"
        ));
    }
    if let Some(v_max) = limits.v_max
        && scale > v_max * (1.0 + rel)
    {
        return Err(format!(
            "the profile reaches {scale} m/s, above the limit v-max = {v_max} m/s"
        ));
    }
    for (i, w) in out.points.windows(2).enumerate() {
        let a = (w[1].v - w[0].v) / (w[1].t - w[0].t);
        if a.abs() > limits.a_max * (1.0 + rel) {
            return Err(format!(
                "the slope between points[{i}] and points[{}] is {a} m/s², above a-max = {} m/s²",
                i + 1,
                limits.a_max
            ));
        }
    }
    Ok(())
}

impl RoleGuest for profile::Guest {
    const ROLE: Role = Role::Profile;
    type Indices = profile::GuestIndices;
    type Info = profile::ProfileInfo;
    type Context = ();
    role_glue!(profile, profile::ProfileInfo);
    /// Profile transforms take their settings with each request: configuring one describes it.
    fn configure(
        &self,
        store: &mut Store<HostState>,
        _ctx: &(),
        _settings: &[Setting],
    ) -> impl Future<Output = wasmtime::Result<Result<Self::Info, WitError>>> {
        let f = self.call_describe(store);
        async move { f.await.map(Ok) }
    }
    type Parsed = ();
    fn check(_info: &Self::Info, _ctx: Option<&()>) -> Result<(), String> {
        Ok(())
    }
}
