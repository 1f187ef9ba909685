//! Writing a policy plugin: implement [`Policy`] and call [`crate::export_policy!`].
//!
//! The wrapper checks every argument against the policy's declared dimensions (params length
//! P, state length D, Gaussian sizes, finiteness, symmetry) before the policy sees it, refuses
//! calls before `configure`, and converts [`pilco_gauss::Moments`] into the WIT layout.

pub use crate::bindings::policy_world::exports::pilco::plugin::policy::{
    PolicyContext, PolicyInfo, PolicyJacobians, PolicyMoments,
};
use crate::checks;
use crate::settings;
use crate::types::{Gaussian, PluginError, Setting, SettingValue};
use pilco_gauss::{DMatrix, DVector, Moments};

/// A policy u = π(x; p). `Default` is the unconfigured policy with default settings.
pub trait Policy: Default + Clone + 'static {
    /// Description under the current configuration (dims, parameter layout, settings).
    fn info(&self) -> PolicyInfo;

    /// Apply one declared setting; return the reason on a bad value.
    fn set(&mut self, key: &str, value: &SettingValue) -> Result<(), String> {
        let _ = value;
        Err(format!(
            "setting {key} is declared but not handled by this policy"
        ))
    }

    /// Bind to the plant (inputs, control bounds, initial state, target, scales), after the
    /// settings.
    fn bind(&mut self, context: &PolicyContext) -> Result<(), PluginError>;

    /// Initial parameters (length P) for `seed`.
    fn init_params(&self, seed: u64) -> Result<Vec<f64>, PluginError>;

    /// Control for one state; `params` and `state` are checked already.
    fn act(&self, params: &[f64], state: &[f64]) -> Result<Vec<f64>, PluginError>;

    /// Control moments for x ~ N(m, s) (E = U outputs), with Jacobians w.r.t. m, s and p when
    /// `want_jacobians`. M, S and C must be the same bits either way: the host takes a
    /// prediction's moments from a call without Jacobians and the Jacobians from a second
    /// instance (`pilco-host check` tests it: `moments.same-without-jacobians`).
    fn moments(
        &self,
        params: &[f64],
        m: &DVector<f64>,
        s: &DMatrix<f64>,
        want_jacobians: bool,
    ) -> Result<Moments, PluginError>;
}

/// Block moments in the WIT layout.
pub fn to_wit(mo: Moments) -> PolicyMoments {
    let jacobians = mo.jac.map(|j| PolicyJacobians {
        dm_dm: j.dm_dm.as_slice().to_vec(),
        ds_dm: j.ds_dm.as_slice().to_vec(),
        dc_dm: j.dc_dm.as_slice().to_vec(),
        dm_ds: j.dm_ds.as_slice().to_vec(),
        ds_ds: j.ds_ds.as_slice().to_vec(),
        dc_ds: j.dc_ds.as_slice().to_vec(),
        dm_dp: j.dm_dp.as_slice().to_vec(),
        ds_dp: j.ds_dp.as_slice().to_vec(),
        dc_dp: j.dc_dp.as_slice().to_vec(),
    });
    PolicyMoments {
        m: mo.m.as_slice().to_vec(),
        s: mo.s.as_slice().to_vec(),
        c: mo.c.as_slice().to_vec(),
        jacobians,
    }
}

/// The wrapper the export macro keeps per instance.
pub struct PolicyCell<T: Policy> {
    policy: T,
    /// `policy.info()` under the current configuration.
    info: PolicyInfo,
    bound: bool,
}

impl<T: Policy> Default for PolicyCell<T> {
    fn default() -> Self {
        let policy = T::default();
        let info = policy.info();
        PolicyCell {
            policy,
            info,
            bound: false,
        }
    }
}

impl<T: Policy> PolicyCell<T> {
    pub fn describe(&self) -> PolicyInfo {
        self.info.clone()
    }

    pub fn configure(
        &mut self,
        ctx: PolicyContext,
        s: Vec<Setting>,
    ) -> Result<PolicyInfo, PluginError> {
        let d = ctx.state_dim as usize;
        if ctx.control_min.len() != ctx.control_max.len() || ctx.control_min.is_empty() {
            return Err(PluginError::Other(format!(
                "context.control-min ({}) and context.control-max ({}) must have the same, non-zero length",
                ctx.control_min.len(),
                ctx.control_max.len()
            )));
        }
        checks::finite("context.control-min", &ctx.control_min)?;
        checks::finite("context.control-max", &ctx.control_max)?;
        checks::gaussian("context.initial-state", &ctx.initial_state, d)?;
        checks::vector("context.target", &ctx.target, d)?;
        checks::vector("context.scales", &ctx.scales, d)?;
        checks::length("context.inputs", &vec![0.0; ctx.inputs.len()], d)?;
        let mut next = self.policy.clone();
        let specs = next.info().settings;
        settings::apply(&specs, &s, |k, v| next.set(k, v))?;
        next.bind(&ctx)?;
        self.policy = next;
        self.info = self.policy.info();
        self.bound = true;
        Ok(self.info.clone())
    }

    fn ready(&self) -> Result<&PolicyInfo, PluginError> {
        if self.bound {
            Ok(&self.info)
        } else {
            Err(PluginError::BadState(
                "configure the policy before using it".into(),
            ))
        }
    }

    pub fn init_params(&self, seed: u64) -> Result<Vec<f64>, PluginError> {
        self.ready()?;
        self.policy.init_params(seed)
    }

    pub fn act(&self, params: Vec<f64>, state: Vec<f64>) -> Result<Vec<f64>, PluginError> {
        let info = self.ready()?;
        checks::vector("params", &params, info.param_count as usize)?;
        checks::vector("state", &state, info.state_dim as usize)?;
        self.policy.act(&params, &state)
    }

    pub fn moments(
        &self,
        params: Vec<f64>,
        input: Gaussian,
        want: bool,
    ) -> Result<PolicyMoments, PluginError> {
        crate::kernels::install();
        let info = self.ready()?;
        checks::vector("params", &params, info.param_count as usize)?;
        let (m, s) = checks::gaussian("input", &input, info.state_dim as usize)?;
        Ok(to_wit(self.policy.moments(&params, &m, &s, want)?))
    }
}

/// Export a [`Policy`] implementation as the component's `policy` interface.
#[macro_export]
macro_rules! export_policy {
    ($t:ty) => {
        const _: () = {
            use $crate::bindings::policy_world::exports::pilco::plugin::policy as __w;
            use $crate::types::{Gaussian as __G, PluginError as __E, Setting as __S};
            ::std::thread_local! {
                static __CELL: ::std::cell::RefCell<$crate::policy::PolicyCell<$t>> = ::std::cell::RefCell::new(::std::default::Default::default());
            }
            struct __PilcoPolicy;
            impl __w::Guest for __PilcoPolicy {
                fn describe() -> __w::PolicyInfo {
                    __CELL.with(|c| c.borrow().describe())
                }
                fn configure(ctx: __w::PolicyContext, s: ::std::vec::Vec<__S>) -> ::std::result::Result<__w::PolicyInfo, __E> {
                    __CELL.with(|c| c.borrow_mut().configure(ctx, s))
                }
                fn init_params(seed: u64) -> ::std::result::Result<::std::vec::Vec<f64>, __E> {
                    __CELL.with(|c| c.borrow().init_params(seed))
                }
                fn act(p: ::std::vec::Vec<f64>, x: ::std::vec::Vec<f64>) -> ::std::result::Result<::std::vec::Vec<f64>, __E> {
                    __CELL.with(|c| c.borrow().act(p, x))
                }
                fn moments(p: ::std::vec::Vec<f64>, g: __G, want: bool) -> ::std::result::Result<__w::PolicyMoments, __E> {
                    __CELL.with(|c| c.borrow().moments(p, g, want))
                }
            }
            $crate::bindings::policy_world::__export_policy_world!(__PilcoPolicy with_types_in $crate::bindings::policy_world);
        };
    };
}
