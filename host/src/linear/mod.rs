//! References computed from what a plant declares, never from its name: for a plant that
//! declares a linear model (`task.linear`), the exact discrete-time minimum number of steps to
//! its target (exactly, and into the target region) under its control bounds — without and
//! with the limits in force — and, when the model has the double-integrator form (one input,
//! dx/dt = v, dv/dt = −(c/m) v (− (k/m) x) + u/m, rest to rest from 0 to [L, 0]), its
//! parameters, from which the closed-form continuous optimum (bang-bang, one switch; with a
//! speed limit: accelerate, cruise, brake) follows.

pub mod closed_form;
pub mod speed_limit;
pub mod steps;

use crate::plugin::declared::DeclaredLimit;
use crate::plugin::task::Task;
use closed_form::{Params, continuous};
use serde::{Deserialize, Serialize};
use steps::{End, StepProblem};

/// What a run's summary reports as its references (`summary.json` `optimum`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct OptimumSummary {
    /// The continuous-time optimum (the double-integrator form without a spring only).
    pub t_switch: Option<f64>,
    pub t_star: Option<f64>,
    pub peak_speed: Option<f64>,
    /// T* in steps of dt.
    pub t_star_steps: Option<f64>,
    /// Fewest zero-order-hold steps that reach the target exactly.
    pub discrete_min_steps: Option<usize>,
    /// Fewest steps that reach the target region.
    pub discrete_min_steps_region: Option<usize>,
    /// With limits in force: the same under them (every sampled state within them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limited_min_steps: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limited_min_steps_region: Option<usize>,
    /// With a speed limit on the double-integrator form: the friction-aware time optimum
    /// under it (accelerate with +U, cruise at the limit holding u = c v, brake with −U).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limited_t_star: Option<f64>,
    /// The limits the `limited_*` figures keep, for people.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub limits: Vec<String>,
    /// The double-integrator form's parameters, when the declared model has it.
    pub params: Option<Params>,
}

/// Most steps the discrete minimum is searched over.
pub const MAX_STEPS: usize = 2000;

/// The double-integrator form's parameters of a declared continuous model (m = 1/b,
/// c = a_vv m, k = −a_vx m), for a rest-to-rest task from 0 to [L, 0], L > 0.
pub fn di_params(task: &Task, x0: &[f64], u_max: f64, dt: f64) -> Option<Params> {
    let lin = task.linear.as_ref()?;
    let (a, b) = (&lin.a, &lin.b);
    if !lin.continuous || a.nrows() != 2 || b.ncols() != 1 {
        return None;
    }
    let form = a[(0, 0)] == 0.0 && a[(0, 1)] == 1.0 && b[(0, 0)] == 0.0 && b[(1, 0)] > 0.0;
    let rest_to_rest =
        x0.iter().all(|x| *x == 0.0) && task.target[1] == 0.0 && task.target[0] > 0.0;
    if !(form && rest_to_rest) {
        return None;
    }
    let m = 1.0 / b[(1, 0)];
    let p = Params {
        m,
        c: -a[(1, 1)] * m + 0.0,
        k: -a[(1, 0)] * m + 0.0,
        u_max,
        length: task.target[0],
        dt,
    };
    p.check().ok().map(|()| p)
}

/// The references of a plant whose task declares a linear model (None otherwise): x0 its
/// initial mean, `tol` the target region in force, `limits` the limits in force.
pub fn summary(
    task: &Task,
    x0: &[f64],
    u_min: &[f64],
    u_max: &[f64],
    dt: f64,
    tol: &[f64],
    limits: &[(DeclaredLimit, String)],
    max_steps: usize,
) -> Option<OptimumSummary> {
    let lin = task.linear.as_ref()?;
    let (ad, bd) = lin.discrete(dt);
    let lim: Vec<DeclaredLimit> = limits.iter().map(|l| l.0.clone()).collect();
    let min = |limits: &[DeclaredLimit], end: End<'_>| {
        StepProblem {
            ad: &ad,
            bd: &bd,
            x0,
            target: &task.target,
            u_min,
            u_max,
            limits,
        }
        .min_steps(end, max_steps)
        .ok()
        .flatten()
    };
    let params = if u_min.len() == 1 && u_min[0] == -u_max[0] {
        di_params(task, x0, u_max[0], dt)
    } else {
        None
    };
    let o = params.as_ref().and_then(|p| continuous(p).ok());
    let speed_limit = lim
        .iter()
        .find(|l| l.entry == 1 && l.upper.is_some() && l.lower == l.upper.map(|u| -u))
        .and_then(|l| l.upper);
    let limited_t_star = match (params, speed_limit) {
        (Some(p), Some(v)) if p.k == 0.0 => {
            speed_limit::friction_optimum(p.m, p.c, p.u_max, p.length, Some(v))
                .ok()
                .map(|(t, _, _)| t)
        }
        _ => None,
    };
    Some(OptimumSummary {
        t_switch: o.map(|o| o.t_switch),
        t_star: o.map(|o| o.t_star),
        peak_speed: o.map(|o| o.peak_speed),
        t_star_steps: o.map(|o| o.t_star / dt),
        discrete_min_steps: min(&[], End::Exact),
        discrete_min_steps_region: min(&[], End::Region(tol)),
        limited_min_steps: (!lim.is_empty()).then(|| min(&lim, End::Exact)).flatten(),
        limited_min_steps_region: (!lim.is_empty())
            .then(|| min(&lim, End::Region(tol)))
            .flatten(),
        limited_t_star,
        limits: limits.iter().map(|l| l.1.clone()).collect(),
        params,
    })
}
