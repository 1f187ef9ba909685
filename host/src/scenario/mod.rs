//! What only fits one kind of plant (pilco-matlab keeps these in `scenarios/<task>/`, apart from
//! `base/`): the study's rest-to-rest motion of a mass with friction (the double integrator)
//! and, with a spring, of the mass–spring–damper — their time optimum and discrete-time minimum
//! (`optimum`), the bang-bang classification of a learned input (`bang_bang`), the velocity
//! profile of a run and its rescaling (`profile`), and the figures that draw the learned motion
//! next to the optimum (`figures`). The learning loop, the summary and the generic figures work
//! for any plant; they call in here when [`detect`] recognises the plant.

pub mod bang_bang;
pub mod figures;
pub mod optimum;
pub mod profile;

use crate::bindings::plant::PlantInfo;
use crate::bindings::types::SettingValue;
use optimum::{Params, bounded_min_steps, continuous};
use serde::{Deserialize, Serialize};

/// The time optimum of a recognised plant, in the run's summary.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct OptimumSummary {
    /// The continuous-time optimum (bang-bang, one switch; without a spring only).
    pub t_switch: Option<f64>,
    pub t_star: Option<f64>,
    pub peak_speed: Option<f64>,
    /// T* in steps of dt.
    pub t_star_steps: Option<f64>,
    /// Fewest zero-order-hold steps that reach exactly [L, 0] (zonotope test).
    pub discrete_min_steps: Option<usize>,
    /// Fewest steps that reach the target region.
    pub discrete_min_steps_region: Option<usize>,
    pub params: Params,
}

/// The plant's parameters if it is the study's double integrator (`mass`, `friction`) or the
/// mass–spring–damper (`mass`, `damping`, `stiffness`), from the run's `[plant]` table or the
/// plant's declared defaults.
pub fn detect(info: &PlantInfo, plant: &toml::Table) -> Option<Params> {
    let get = |key: &str| -> Option<f64> {
        match plant.get(key) {
            Some(v) => v.as_float().or_else(|| v.as_integer().map(|i| i as f64)),
            None => info
                .settings
                .iter()
                .find(|s| s.key == key)
                .and_then(|s| match s.default {
                    SettingValue::Number(x) => Some(x),
                    SettingValue::Integer(i) => Some(i as f64),
                    _ => None,
                }),
        }
    };
    if info.state.len() != 2 || info.control.len() != 1 {
        return None;
    }
    let (c, k) = match info.name.as_str() {
        "double-integrator" => (get("friction")?, 0.0),
        "mass-spring-damper" => (get("damping")?, get("stiffness")?),
        _ => return None,
    };
    Some(Params {
        m: get("mass")?,
        c,
        k,
        u_max: info.control_max[0],
        length: info.task.target[0],
        dt: info.dt,
    })
}

/// The optimum for plant parameters and a target region [position, velocity], if they make
/// sense.
pub fn summary(p: Params, tol: [f64; 2]) -> Option<OptimumSummary> {
    p.check().ok()?;
    let o = continuous(&p).ok();
    Some(OptimumSummary {
        t_switch: o.map(|o| o.t_switch),
        t_star: o.map(|o| o.t_star),
        peak_speed: o.map(|o| o.peak_speed),
        t_star_steps: o.map(|o| o.t_star / p.dt),
        discrete_min_steps: bounded_min_steps(&p, [0.0, 0.0]).ok().flatten(),
        discrete_min_steps_region: bounded_min_steps(&p, tol).ok().flatten(),
        params: p,
    })
}
