//! Writing a cost plugin: implement [`Cost`] and call [`crate::export_cost!`].

pub use crate::bindings::cost_world::exports::pilco::plugin::cost::{
    CostContext, CostInfo, CostJacobians, CostMoments,
};
use crate::checks;
use crate::settings;
use crate::types::{Gaussian, PluginError, Setting, SettingValue};
use pilco_gauss::{DMatrix, DVector, Moments};

/// An immediate cost c(x). `Default` is the unconfigured cost with default settings.
pub trait Cost: Default + Clone + 'static {
    /// Description under the current configuration.
    fn info(&self) -> CostInfo;

    /// Apply one declared setting; return the reason on a bad value.
    fn set(&mut self, key: &str, value: &SettingValue) -> Result<(), String> {
        let _ = value;
        Err(format!(
            "setting {key} is declared but not handled by this cost"
        ))
    }

    /// Bind to the plant (augmented state's entries, target, scales), after the settings.
    fn bind(&mut self, context: &CostContext) -> Result<(), PluginError>;

    /// Cost of one state (checked already).
    fn eval(&self, state: &[f64]) -> Result<f64, PluginError>;

    /// Moments of the cost for x ~ N(m, s) as a one-output block: `m[0]` = E[c], `s[0]` =
    /// Var[c]; Jacobians `dm_dm`, `dm_ds`, `ds_dm`, `ds_ds` are used.
    fn expected(
        &self,
        m: &DVector<f64>,
        s: &DMatrix<f64>,
        want_jacobians: bool,
    ) -> Result<Moments, PluginError>;
}

/// The wrapper the export macro keeps per instance.
pub struct CostCell<T: Cost> {
    cost: T,
    /// `cost.info()` under the current configuration.
    info: CostInfo,
    bound: bool,
}

impl<T: Cost> Default for CostCell<T> {
    fn default() -> Self {
        let cost = T::default();
        let info = cost.info();
        CostCell {
            cost,
            info,
            bound: false,
        }
    }
}

impl<T: Cost> CostCell<T> {
    pub fn describe(&self) -> CostInfo {
        self.info.clone()
    }

    pub fn configure(
        &mut self,
        ctx: CostContext,
        s: Vec<Setting>,
    ) -> Result<CostInfo, PluginError> {
        let d = ctx.state_dim as usize;
        checks::vector("context.target", &ctx.target, d)?;
        checks::vector("context.scales", &ctx.scales, d)?;
        checks::length("context.entries", &vec![0.0; ctx.entries.len()], d)?;
        let mut next = self.cost.clone();
        let specs = next.info().settings;
        settings::apply(&specs, &s, |k, v| next.set(k, v))?;
        next.bind(&ctx)?;
        self.cost = next;
        self.info = self.cost.info();
        self.bound = true;
        Ok(self.info.clone())
    }

    fn ready(&self) -> Result<&CostInfo, PluginError> {
        if self.bound {
            Ok(&self.info)
        } else {
            Err(PluginError::BadState(
                "configure the cost before using it".into(),
            ))
        }
    }

    pub fn eval(&self, state: Vec<f64>) -> Result<f64, PluginError> {
        let info = self.ready()?;
        checks::vector("state", &state, info.state_dim as usize)?;
        self.cost.eval(&state)
    }

    pub fn expected(&self, input: Gaussian, want: bool) -> Result<CostMoments, PluginError> {
        let info = self.ready()?;
        let (m, s) = checks::gaussian("input", &input, info.state_dim as usize)?;
        let mo = self.cost.expected(&m, &s, want)?;
        let jacobians = mo.jac.map(|j| CostJacobians {
            dmean_dm: j.dm_dm.as_slice().to_vec(),
            dmean_ds: j.dm_ds.as_slice().to_vec(),
            dvar_dm: j.ds_dm.as_slice().to_vec(),
            dvar_ds: j.ds_ds.as_slice().to_vec(),
        });
        Ok(CostMoments {
            mean: mo.m[0],
            var: mo.s[(0, 0)],
            jacobians,
        })
    }
}

/// Export a [`Cost`] implementation as the component's `cost` interface.
#[macro_export]
macro_rules! export_cost {
    ($t:ty) => {
        const _: () = {
            use $crate::bindings::cost_world::exports::pilco::plugin::cost as __w;
            use $crate::types::{Gaussian as __G, PluginError as __E, Setting as __S};
            ::std::thread_local! {
                static __CELL: ::std::cell::RefCell<$crate::cost::CostCell<$t>> = ::std::cell::RefCell::new(::std::default::Default::default());
            }
            struct __PilcoCost;
            impl __w::Guest for __PilcoCost {
                fn describe() -> __w::CostInfo {
                    __CELL.with(|c| c.borrow().describe())
                }
                fn configure(ctx: __w::CostContext, s: ::std::vec::Vec<__S>) -> ::std::result::Result<__w::CostInfo, __E> {
                    __CELL.with(|c| c.borrow_mut().configure(ctx, s))
                }
                fn eval(x: ::std::vec::Vec<f64>) -> ::std::result::Result<f64, __E> {
                    __CELL.with(|c| c.borrow().eval(x))
                }
                fn expected(g: __G, want: bool) -> ::std::result::Result<__w::CostMoments, __E> {
                    __CELL.with(|c| c.borrow().expected(g, want))
                }
            }
            $crate::bindings::cost_world::__export_cost_world!(__PilcoCost with_types_in $crate::bindings::cost_world);
        };
    };
}
