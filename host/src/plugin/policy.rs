//! A policy plugin behind the sandbox. Its outputs are checked against its description
//! (lengths, finiteness, control bounds, covariance symmetry) and converted into the numerical
//! core's [`Moments`].

use super::error::{CallError, Role};
use super::guest::{RoleGuest, role_glue};
use super::role::Plugin;
use super::runtime::HostState;
use super::validate;
use crate::bindings::policy;
use crate::bindings::policy::{Guest, PolicyContext, PolicyInfo, PolicyMoments};
use crate::bindings::types::{Gaussian, PluginError as WitError, Setting};
use pilco_gauss::{DMatrix, DVector, Jacobians, Moments};
use std::future::Future;
use wasmtime::Store;

/// A policy instance.
pub type PolicyPlugin = Plugin<Guest>;

/// Largest number of policy parameters the host optimises.
pub const MAX_PARAMS: u32 = 1_000_000;

/// A policy description on its own, and against the context it was configured for.
pub fn check_info(info: &PolicyInfo, ctx: Option<&PolicyContext>) -> Result<(), String> {
    let p = info.param_count;
    if p > MAX_PARAMS {
        return Err(format!(
            "param-count is {p}, more than the {MAX_PARAMS} the host optimises"
        ));
    }
    let mut next = 0u64;
    for b in &info.params {
        if b.offset as u64 != next {
            return Err(format!(
                "parameter block `{}` starts at {} but the previous block ends at {next}",
                b.name, b.offset
            ));
        }
        next = b.offset as u64 + b.rows as u64 * b.cols as u64;
    }
    if !info.params.is_empty() && next != p as u64 {
        return Err(format!(
            "parameter blocks cover {next} entries but param-count is {p}"
        ));
    }
    if let Some(ctx) = ctx
        && (info.state_dim != ctx.state_dim || info.control_dim as usize != ctx.control_min.len())
    {
        return Err(format!(
            "configured for state dim {} / control dim {}, but the plant has {} / {}",
            info.state_dim,
            info.control_dim,
            ctx.state_dim,
            ctx.control_min.len()
        ));
    }
    Ok(())
}

impl PolicyPlugin {
    /// Bind to a plant and apply settings.
    pub fn configure(
        &mut self,
        ctx: &PolicyContext,
        settings: &[Setting],
    ) -> Result<PolicyInfo, CallError> {
        self.configure_with(ctx, settings)
    }

    /// Number of parameters P.
    pub fn param_count(&self) -> usize {
        self.info().param_count as usize
    }

    /// The control bounds the policy was bound to (empty before `configure`).
    fn bounds(&self) -> Option<(&[f64], &[f64])> {
        self.context()
            .map(|c| (c.control_min.as_slice(), c.control_max.as_slice()))
    }

    /// Initial parameters for `seed`.
    pub fn init_params(&mut self, seed: u64) -> Result<Vec<f64>, CallError> {
        let p = self.call("init-params", async |g, s| {
            g.call_init_params(s, seed).await
        })?;
        validate::vector("init-params()", &p, self.param_count())
            .map_err(|d| self.invalid("init-params", d))?;
        Ok(p)
    }

    /// Control for one state; checked to lie within the bounds the policy was bound to.
    pub fn act(&mut self, params: &[f64], state: &[f64]) -> Result<Vec<f64>, CallError> {
        let u = self.call("act", async |g, s| g.call_act(s, params, state).await)?;
        validate::vector("act()", &u, self.info().control_dim as usize)
            .map_err(|d| self.invalid("act", d))?;
        if let Some((lo, hi)) = self.bounds() {
            within_bounds("act()", &u, lo, hi).map_err(|d| self.invalid("act", d))?;
        }
        Ok(u)
    }

    /// Control moments for x ~ N(m, s); the mean is checked to lie within the control bounds.
    pub fn moments(
        &mut self,
        params: &[f64],
        m: &[f64],
        s: &[f64],
        want_jacobians: bool,
    ) -> Result<Moments, CallError> {
        let g = Gaussian {
            mean: m.to_vec(),
            cov: s.to_vec(),
        };
        let out = self.call("moments", async |gu, st| {
            gu.call_moments(st, params, &g, want_jacobians).await
        })?;
        let (d, u, p) = (
            self.info().state_dim as usize,
            self.info().control_dim as usize,
            self.param_count(),
        );
        if let Some((lo, hi)) = self.bounds() {
            validate::vector("moments().m", &out.m, u)
                .and_then(|_| within_bounds("moments().m", &out.m, lo, hi))
                .and_then(|_| variance_within_bounds("moments().s", &out.s, lo, hi))
                .map_err(|e| self.invalid("moments", e))?;
        }
        convert(out, d, u, p, want_jacobians).map_err(|e| self.invalid("moments", e))
    }
}

/// Every entry of `u` within [lo, hi] (to rounding).
pub fn within_bounds(what: &str, u: &[f64], lo: &[f64], hi: &[f64]) -> Result<(), String> {
    for (i, x) in u.iter().enumerate() {
        let (lo, hi) = (lo[i], hi[i]);
        let tol = 1e-9 * (hi - lo).abs().max(1.0);
        if *x < lo - tol || *x > hi + tol {
            return Err(format!(
                "{what}[{i}] = {x} is outside the control bounds [{lo}, {hi}]"
            ));
        }
    }
    Ok(())
}

/// A control within [lo, hi] has a variance of at most ((hi − lo)/2)²: every diagonal entry
/// of the n x n `s` (column-major) within that, to rounding.
pub fn variance_within_bounds(what: &str, s: &[f64], lo: &[f64], hi: &[f64]) -> Result<(), String> {
    let n = lo.len();
    if s.len() != n * n {
        return Err(format!(
            "wrong length: {what} has {} entries, expected {}",
            s.len(),
            n * n
        ));
    }
    for i in 0..n {
        let max = 0.25 * (hi[i] - lo[i]) * (hi[i] - lo[i]);
        let v = s[i + i * n];
        if v > max * (1.0 + 1e-9) + 1e-12 {
            return Err(format!(
                "{what}({i},{i}) = {} is a variance no control within [{}, {}] can have (at most {})",
                validate::num(v),
                lo[i],
                hi[i],
                validate::num(max)
            ));
        }
    }
    Ok(())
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
    for (what, x) in [
        ("moments().m", &out.m),
        ("moments().s", &out.s),
        ("moments().c", &out.c),
    ] {
        validate::magnitude(what, x)?;
    }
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
                let what = format!("moments().jacobians.{name} ({r}x{c})");
                validate::vector(&what, v, r * c)?;
                validate::magnitude(&what, v)?;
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

impl RoleGuest for policy::Guest {
    const ROLE: Role = Role::Policy;
    type Indices = policy::GuestIndices;
    type Info = policy::PolicyInfo;
    type Context = policy::PolicyContext;
    role_glue!(policy, policy::PolicyInfo);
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
