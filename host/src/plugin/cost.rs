//! A cost plugin behind the sandbox, returning the numerical core's one-output [`Moments`].

use super::error::{CallError, Role};
use super::guest::{RoleGuest, role_glue};
use super::role::Plugin;
use super::runtime::HostState;
use super::validate;
use crate::bindings::cost;
use crate::bindings::cost::{CostContext, CostInfo, Guest};
use crate::bindings::types::{Gaussian, PluginError as WitError, Setting};
use pilco_gauss::{DMatrix, DVector, Jacobians, Moments};
use std::future::Future;
use wasmtime::Store;

/// A cost instance.
pub type CostPlugin = Plugin<Guest>;

/// A cost description on its own, and against the context it was configured for.
pub fn check_info(info: &CostInfo, ctx: Option<&CostContext>) -> Result<(), String> {
    let (lo, hi) = info.range;
    if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
        return Err(format!(
            "describe().range must be two finite numbers, lowest first; got ({lo}, {hi})"
        ));
    }
    if let Some(ctx) = ctx
        && info.state_dim != ctx.state_dim
    {
        return Err(format!(
            "configured for state dim {}, but the plant has {}",
            info.state_dim, ctx.state_dim
        ));
    }
    Ok(())
}

impl CostPlugin {
    /// Bind to a plant and apply settings.
    pub fn configure(
        &mut self,
        ctx: &CostContext,
        settings: &[Setting],
    ) -> Result<CostInfo, CallError> {
        self.configure_with(ctx, settings)
    }

    /// Cost of one state.
    pub fn eval(&mut self, state: &[f64]) -> Result<f64, CallError> {
        let c = self.call("eval", async |g, s| g.call_eval(s, state).await)?;
        if !c.is_finite() {
            return Err(self.invalid("eval", format!("eval() returned {c}")));
        }
        let (lo, hi) = self.info().range;
        let slack = 1e-12 * lo.abs().max(hi.abs()).max(1.0);
        if c < lo - slack || c > hi + slack {
            return Err(self.invalid(
                "eval",
                format!(
                    "eval() returned {}, outside the declared range [{}, {}]",
                    validate::num(c),
                    validate::num(lo),
                    validate::num(hi)
                ),
            ));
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
        let g = Gaussian {
            mean: m.to_vec(),
            cov: s.to_vec(),
        };
        let out = self.call("expected", async |gu, st| {
            gu.call_expected(st, &g, want_jacobians).await
        })?;
        let d = self.info().state_dim as usize;
        let check = || -> Result<Moments, String> {
            for (what, x) in [("mean", out.mean), ("var", out.var)] {
                if !x.is_finite() {
                    return Err(format!("expected().{what} is {x}"));
                }
            }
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

impl RoleGuest for cost::Guest {
    const ROLE: Role = Role::Cost;
    type Indices = cost::GuestIndices;
    type Info = cost::CostInfo;
    type Context = cost::CostContext;
    role_glue!(cost, cost::CostInfo);
    fn configure(
        &self,
        store: &mut Store<HostState>,
        ctx: &Self::Context,
        settings: &[Setting],
    ) -> impl Future<Output = wasmtime::Result<Result<Self::Info, WitError>>> {
        self.call_configure(store, ctx, settings)
    }
    type Parsed = ();
    fn check(info: &Self::Info, ctx: Option<&Self::Context>) -> Result<(), String> {
        check_info(info, ctx)
    }
}
