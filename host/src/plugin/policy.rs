//! A policy plugin behind the sandbox. Its outputs are checked against its description
//! (lengths, finiteness, control bounds, covariance symmetry) and converted into the numerical
//! core's [`Moments`].

use super::error::{CallError, Cause, LoadError};
use super::instance::{PluginFile, Slot};
use super::plant::with_known_settings;
use super::runtime::{Runtime, Sandbox};
use super::validate;
use crate::bindings::policy::{Guest, PolicyContext, PolicyInfo, PolicyMoments};
use crate::bindings::types::{Gaussian, Setting};
use pilco_gauss::{DMatrix, DVector, Jacobians, Moments};
use std::sync::Arc;

/// A policy instance.
pub struct PolicyPlugin {
    slot: Slot<Guest>,
    info: PolicyInfo,
    config: Option<(PolicyContext, Vec<Setting>)>,
}

fn check_info(info: &PolicyInfo) -> Result<(), String> {
    let p = info.param_count;
    let mut next = 0u32;
    for b in &info.params {
        if b.offset != next {
            return Err(format!(
                "parameter block `{}` starts at {} but the previous block ends at {next}",
                b.name, b.offset
            ));
        }
        next = b.offset + b.rows * b.cols;
    }
    if !info.params.is_empty() && next != p {
        return Err(format!(
            "parameter blocks cover {next} entries but param-count is {p}"
        ));
    }
    Ok(())
}

impl PolicyPlugin {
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
                export: "policy.describe".into(),
                detail: e.to_string(),
            })?;
        Ok(PolicyPlugin {
            slot,
            info,
            config: None,
        })
    }

    pub fn name(&self) -> &str {
        self.slot.name()
    }
    pub fn file(&self) -> &Arc<PluginFile> {
        &self.slot.file
    }
    pub fn info(&self) -> &PolicyInfo {
        &self.info
    }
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
    /// Number of parameters P.
    pub fn param_count(&self) -> usize {
        self.info.param_count as usize
    }

    fn invalid(&self, func: &'static str, detail: String) -> CallError {
        self.slot.error(func, Cause::InvalidOutput { detail })
    }

    fn replay(&mut self, func: &'static str) -> Result<(), CallError> {
        self.slot.recover(func)?;
        if self.slot.take_replay()
            && let Some((c, s)) = self.config.clone()
        {
            self.slot
                .call("configure", |g, st| g.call_configure(st, &c, &s))?;
        }
        Ok(())
    }

    /// Bind to a plant and apply settings.
    pub fn configure(
        &mut self,
        ctx: &PolicyContext,
        settings: &[Setting],
    ) -> Result<PolicyInfo, CallError> {
        self.replay("configure")?;
        let info = self
            .slot
            .call("configure", |g, s| g.call_configure(s, ctx, settings))
            .map_err(|e| with_known_settings(e, &self.info.settings))?;
        check_info(&info).map_err(|d| self.invalid("configure", d))?;
        if info.state_dim != ctx.state_dim || info.control_dim as usize != ctx.control_min.len() {
            return Err(self.invalid(
                "configure",
                format!(
                    "configured for state dim {} / control dim {}, but the plant has {} / {}",
                    info.state_dim,
                    info.control_dim,
                    ctx.state_dim,
                    ctx.control_min.len()
                ),
            ));
        }
        self.info = info.clone();
        self.config = Some((ctx.clone(), settings.to_vec()));
        Ok(info)
    }

    /// Initial parameters for `seed`.
    pub fn init_params(&mut self, seed: u64) -> Result<Vec<f64>, CallError> {
        self.replay("init-params")?;
        let p = self
            .slot
            .call("init-params", |g, s| g.call_init_params(s, seed))?;
        validate::vector("init-params()", &p, self.param_count())
            .map_err(|d| self.invalid("init-params", d))?;
        Ok(p)
    }

    /// Control for one state; checked to lie within the bounds the policy was bound to.
    pub fn act(&mut self, params: &[f64], state: &[f64]) -> Result<Vec<f64>, CallError> {
        self.replay("act")?;
        let u = self.slot.call("act", |g, s| g.call_act(s, params, state))?;
        validate::vector("act()", &u, self.info.control_dim as usize)
            .map_err(|d| self.invalid("act", d))?;
        if let Some((ctx, _)) = &self.config {
            for (i, x) in u.iter().enumerate() {
                let (lo, hi) = (ctx.control_min[i], ctx.control_max[i]);
                let tol = 1e-9 * (hi - lo).abs().max(1.0);
                if *x < lo - tol || *x > hi + tol {
                    return Err(self.invalid(
                        "act",
                        format!("act()[{i}] = {x} is outside the control bounds [{lo}, {hi}]"),
                    ));
                }
            }
        }
        Ok(u)
    }

    /// Control moments for x ~ N(m, s).
    pub fn moments(
        &mut self,
        params: &[f64],
        m: &[f64],
        s: &[f64],
        want_jacobians: bool,
    ) -> Result<Moments, CallError> {
        self.replay("moments")?;
        let g = Gaussian {
            mean: m.to_vec(),
            cov: s.to_vec(),
        };
        let out = self.slot.call("moments", |gu, st| {
            gu.call_moments(st, params, &g, want_jacobians)
        })?;
        let (d, u, p) = (
            self.info.state_dim as usize,
            self.info.control_dim as usize,
            self.param_count(),
        );
        convert(out, d, u, p, want_jacobians).map_err(|e| self.invalid("moments", e))
    }
}

/// Check shapes and values of policy moments and convert them.
pub fn convert(
    out: PolicyMoments,
    d: usize,
    u: usize,
    p: usize,
    want: bool,
) -> Result<Moments, String> {
    validate::vector("moments().m", &out.m, u)?;
    validate::covariance("moments().s", &out.s, u, 1e-8)?;
    validate::vector("moments().c", &out.c, d * u)?;
    let jac = match (want, out.jacobians) {
        (false, _) => None,
        (true, None) => return Err("Jacobians were asked for but not returned".into()),
        (true, Some(j)) => {
            let blocks: [(&str, &Vec<f64>, usize, usize); 9] = [
                ("dm-dm", &j.dm_dm, u, d),
                ("ds-dm", &j.ds_dm, u * u, d),
                ("dc-dm", &j.dc_dm, d * u, d),
                ("dm-ds", &j.dm_ds, u, d * d),
                ("ds-ds", &j.ds_ds, u * u, d * d),
                ("dc-ds", &j.dc_ds, d * u, d * d),
                ("dm-dp", &j.dm_dp, u, p),
                ("ds-dp", &j.ds_dp, u * u, p),
                ("dc-dp", &j.dc_dp, d * u, p),
            ];
            let mut mats = Vec::with_capacity(9);
            for (name, v, r, c) in blocks {
                validate::vector(&format!("moments().jacobians.{name} ({r}x{c})"), v, r * c)?;
                mats.push(DMatrix::from_column_slice(r, c, v));
            }
            let mut it = mats.into_iter();
            let mut next = || it.next().expect("nine blocks");
            Some(Jacobians {
                dm_dm: next(),
                ds_dm: next(),
                dc_dm: next(),
                dm_ds: next(),
                ds_ds: next(),
                dc_ds: next(),
                dm_dp: next(),
                ds_dp: next(),
                dc_dp: next(),
            })
        }
    };
    let s = DMatrix::from_column_slice(u, u, &out.s);
    let mut s = (&s + s.transpose()) * 0.5;
    for i in 0..u {
        // rounding noise around a zero variance (accepted above) is zero
        s[(i, i)] = s[(i, i)].max(0.0);
    }
    Ok(Moments {
        m: DVector::from_vec(out.m),
        s,
        c: DMatrix::from_column_slice(d, u, &out.c),
        jac,
    })
}
