//! A cost plugin behind the sandbox, returning the numerical core's one-output [`Moments`].

use super::error::{CallError, Cause, LoadError};
use super::instance::{PluginFile, Slot};
use super::plant::with_known_settings;
use super::runtime::{Runtime, Sandbox};
use super::validate;
use crate::bindings::cost::{CostContext, CostInfo, Guest};
use crate::bindings::types::{Gaussian, Setting};
use pilco_gauss::{DMatrix, DVector, Jacobians, Moments};
use std::sync::Arc;

/// A cost instance.
pub struct CostPlugin {
    slot: Slot<Guest>,
    info: CostInfo,
    config: Option<(CostContext, Vec<Setting>)>,
}

impl CostPlugin {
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
                export: "cost.describe".into(),
                detail: e.to_string(),
            })?;
        Ok(CostPlugin {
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
    pub fn info(&self) -> &CostInfo {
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
        ctx: &CostContext,
        settings: &[Setting],
    ) -> Result<CostInfo, CallError> {
        self.replay("configure")?;
        let info = self
            .slot
            .call("configure", |g, s| g.call_configure(s, ctx, settings))
            .map_err(|e| with_known_settings(e, &self.info.settings))?;
        if info.state_dim != ctx.state_dim {
            return Err(self.invalid(
                "configure",
                format!(
                    "configured for state dim {}, but the plant has {}",
                    info.state_dim, ctx.state_dim
                ),
            ));
        }
        self.info = info.clone();
        self.config = Some((ctx.clone(), settings.to_vec()));
        Ok(info)
    }

    /// Cost of one state.
    pub fn eval(&mut self, state: &[f64]) -> Result<f64, CallError> {
        self.replay("eval")?;
        let c = self.slot.call("eval", |g, s| g.call_eval(s, state))?;
        if !c.is_finite() {
            return Err(self.invalid("eval", format!("eval() returned {c}")));
        }
        Ok(c)
    }

    /// Cost moments for x ~ N(m, s): `m[0]` = E[c], `s[0]` = Var[c], Jacobians in `dm_dm`,
    /// `dm_ds`, `ds_dm`, `ds_ds`.
    pub fn expected(
        &mut self,
        m: &[f64],
        s: &[f64],
        want_jacobians: bool,
    ) -> Result<Moments, CallError> {
        self.replay("expected")?;
        let g = Gaussian {
            mean: m.to_vec(),
            cov: s.to_vec(),
        };
        let out = self.slot.call("expected", |gu, st| {
            gu.call_expected(st, &g, want_jacobians)
        })?;
        let d = self.info.state_dim as usize;
        let check = || -> Result<Moments, String> {
            validate::finite("expected().mean", &[out.mean])?;
            validate::finite("expected().var", &[out.var])?;
            if out.var < 0.0 {
                return Err(format!("expected().var is negative ({})", out.var));
            }
            let jac = match (want_jacobians, &out.jacobians) {
                (false, _) => None,
                (true, None) => return Err("Jacobians were asked for but not returned".into()),
                (true, Some(j)) => {
                    validate::vector("expected().jacobians.dmean-dm", &j.dmean_dm, d)?;
                    validate::vector("expected().jacobians.dmean-ds", &j.dmean_ds, d * d)?;
                    validate::vector("expected().jacobians.dvar-dm", &j.dvar_dm, d)?;
                    validate::vector("expected().jacobians.dvar-ds", &j.dvar_ds, d * d)?;
                    let mut jj = Jacobians::zeros(d, 1, 0);
                    jj.dm_dm = DMatrix::from_row_slice(1, d, &j.dmean_dm);
                    jj.dm_ds = DMatrix::from_row_slice(1, d * d, &j.dmean_ds);
                    jj.ds_dm = DMatrix::from_row_slice(1, d, &j.dvar_dm);
                    jj.ds_ds = DMatrix::from_row_slice(1, d * d, &j.dvar_ds);
                    Some(jj)
                }
            };
            Ok(Moments {
                m: DVector::from_element(1, out.mean),
                s: DMatrix::from_element(1, 1, out.var),
                c: DMatrix::zeros(d, 1),
                jac,
            })
        };
        check().map_err(|e| self.invalid("expected", e))
    }
}
