//! # pilco-sdk: write pilco-host plugins
//!
//! A plugin is a `cdylib` crate built for `wasm32-wasip2`. It implements one role's trait and
//! calls that role's export macro:
//!
//! | role    | trait                  | macro                  | WIT interface              |
//! |---------|------------------------|------------------------|----------------------------|
//! | plant   | [`plant::Plant`]       | [`export_plant!`]      | `pilco:plugin/plant`       |
//! | policy  | [`policy::Policy`]     | [`export_policy!`]     | `pilco:plugin/policy`      |
//! | cost    | [`cost::Cost`]         | [`export_cost!`]       | `pilco:plugin/cost`        |
//! | profile | [`profile::Profile`]   | [`export_profile!`]    | `pilco:plugin/profile`     |
//!
//! The wrappers behind the macros check the contract for you (declared settings only, input
//! lengths and finiteness, call order, control clipping), so a plugin holds just its model.
//! The Gaussian moment blocks PILCO needs (RBF network, sin squash, linear map, concatenation,
//! saturating cost) are re-exported from [`pilco_gauss`] as [`gauss`], together with the
//! finite-difference checker [`fd`] for your own tests.
//!
//! ```ignore
//! use pilco_sdk::prelude::*;
//!
//! #[derive(Clone, Default)]
//! struct Lag { x: f64, tau: f64 }
//! impl Plant for Lag { /* info, set, reset, step */ }
//! pilco_sdk::export_plant!(Lag);
//! ```
//! See `sdk/examples/first_order_lag` for a complete plant in under 50 lines.

extern crate self as pilco_sdk;

pub mod alloc;
pub mod bindings;
pub mod checks;
pub mod cost;
pub mod kernels;
pub mod ode;
pub mod plant;
pub mod policy;
pub mod profile;
pub mod settings;
pub mod testing;

pub use pilco_gauss as gauss;
pub use pilco_gauss::fd;

/// Every plugin's allocator in wasm (see [`alloc`]).
#[cfg(all(
    feature = "cached-alloc",
    target_arch = "wasm32",
    not(target_feature = "atomics")
))]
#[global_allocator]
static ALLOC: alloc::Cached = alloc::Cached::new();

/// The shared WIT types (`pilco:plugin/types`).
pub mod types {
    pub use crate::bindings::plant_world::pilco::plugin::types::*;
}

/// Everything a plugin usually needs.
pub mod prelude {
    pub use crate::checks::{diag_gaussian, gauss_error};
    pub use crate::cost::{Cost, CostContext, CostInfo};
    pub use crate::plant::{LinearModel, Plant, PlantInfo, StateEntry, StateLimit, Task, Variable};
    pub use crate::policy::{Policy, PolicyContext, PolicyInfo};
    pub use crate::profile::{
        Breakpoint, Profile, ProfileInfo, ProfileLimits, Request, VelocityProfile,
    };
    pub use crate::settings::{self, ValueExt};
    pub use crate::types::{
        AugmentedEntry, Block, EntryKind, Gaussian, Infeasibility, LengthProblem, PluginError,
        Setting, SettingSpec, SettingValue,
    };
    pub use crate::{angle, limit, linear, state, suggest_cost, suggest_policy, task, var};
    pub use pilco_gauss::rng::Rng;
    pub use pilco_gauss::{DMatrix, DVector, Moments};
}

/// A control variable description.
pub fn var(name: &str, unit: &str) -> plant::Variable {
    plant::Variable {
        name: name.to_string(),
        unit: unit.to_string(),
    }
}

/// A state entry that is not an angle, with the task's characteristic `scale` (> 0, in `unit`):
/// how far from the target it may be before the default cost counts it.
pub fn state(name: &str, unit: &str, scale: f64) -> plant::StateEntry {
    plant::StateEntry {
        name: name.to_string(),
        unit: unit.to_string(),
        angle: false,
        scale,
    }
}

/// An angle (rad): the policy, the model and the cost see its sine and cosine.
pub fn angle(name: &str, scale: f64) -> plant::StateEntry {
    plant::StateEntry {
        name: name.to_string(),
        unit: "rad".to_string(),
        angle: true,
        scale,
    }
}

/// A task with pilco's default index sets: reach `target` (D entries) to within `tolerance`
/// (D half-widths).
pub fn task(target: &[f64], tolerance: &[f64]) -> plant::Task {
    plant::Task {
        target: target.to_vec(),
        tolerance: tolerance.to_vec(),
        policy_inputs: None,
        model_inputs: None,
        differences: None,
        suggested: Vec::new(),
        limits: Vec::new(),
        linear: None,
    }
}

/// A limit on state entry `entry` (`task.limits`): soft (a speed limit the learner keeps),
/// e.g. `limit(1, Some(-v_max), Some(v_max), false)`.
pub fn limit(entry: u32, lower: Option<f64>, upper: Option<f64>, hard: bool) -> plant::StateLimit {
    plant::StateLimit {
        entry,
        lower,
        upper,
        hard,
    }
}

/// The plant's linear model (`task.linear`): dx/dt = A x + B u (`continuous`) or
/// x_{t+1} = A x_t + B u_t, A (D x D) and B (D x U) given row by row, as written on paper.
pub fn linear(continuous: bool, a_rows: &[&[f64]], b_rows: &[&[f64]]) -> plant::LinearModel {
    let d = a_rows.len();
    let u = b_rows.first().map_or(0, |r| r.len());
    plant::LinearModel {
        continuous,
        a: (0..d * d).map(|i| a_rows[i % d][i / d]).collect(),
        b: (0..d * u).map(|i| b_rows[i % d][i / d]).collect(),
    }
}

/// A setting suggested for the run's policy plugin (`task.suggested`), e.g.
/// `suggest_policy("basis", SettingValue::Integer(20))`.
pub fn suggest_policy(key: &str, value: types::SettingValue) -> plant::SuggestedSetting {
    plant::SuggestedSetting {
        role: plant::SuggestedFor::Policy,
        setting: types::Setting {
            key: key.into(),
            value,
        },
    }
}

/// A setting suggested for the run's cost plugin (`task.suggested`).
pub fn suggest_cost(key: &str, value: types::SettingValue) -> plant::SuggestedSetting {
    plant::SuggestedSetting {
        role: plant::SuggestedFor::Cost,
        setting: types::Setting {
            key: key.into(),
            value,
        },
    }
}

#[doc(hidden)]
pub mod __private {
    pub use wit_bindgen;
}
