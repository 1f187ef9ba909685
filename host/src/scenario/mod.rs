//! What only fits one kind of plant (pilco-matlab keeps these in `scenarios/<task>/`, apart from
//! `base/`): the study's rest-to-rest motion of a mass with friction (the double integrator)
//! and, with a spring, of the mass–spring–damper — their time optimum and discrete-time minimum
//! (`optimum`), the bang-bang classification of a learned input (`bang_bang`), the velocity
//! profile of a run and its rescaling (`profile`), and the figures that draw the learned motion
//! next to the optimum (`figures`). The learning loop, the summary and the generic figures work
//! for any plant; they call in here when the plant's declared linear model has the
//! double-integrator form (`crate::linear::di_params`) — by what the plant declares, never by its
//! name.

pub mod bang_bang;
pub mod figures;
pub mod optimum;
pub mod profile;

use optimum::{Params, bounded_min_steps, continuous};

pub use crate::linear::OptimumSummary;

/// The optimum for plant parameters and a target region [position, velocity], if they make
/// sense (the study's `optimum` command without a plugin).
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
        limited_min_steps: None,
        limited_min_steps_region: None,
        limited_t_star: None,
        limits: Vec::new(),
        params: Some(p),
    })
}
