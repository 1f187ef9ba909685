//! The study's Table 1: the time optimum of the double integrator under relative deviations of
//! its mass and friction (TR-IIS-22-001 uses ±4 %), for `pilco-host optimum --table`.

use crate::linear::closed_form::{Params, bounded_min_steps, continuous};
use serde::Serialize;

/// One row of the deviation table.
#[derive(Clone, Debug, Serialize)]
pub struct Deviation {
    pub m_rel: f64,
    pub c_rel: f64,
    pub m: f64,
    pub c: f64,
    pub t_switch: f64,
    pub t_star: f64,
    pub discrete_min_steps: Option<usize>,
}

/// The optimum under relative deviations of m and c (the study's Table 1 uses ±4%).
pub fn deviation_table(p: &Params, rel: f64) -> Result<Vec<Deviation>, String> {
    let mut out = Vec::new();
    for dm in [-rel, 0.0, rel] {
        for dc in [-rel, 0.0, rel] {
            let q = Params {
                k: p.k,
                m: p.m * (1.0 + dm),
                c: p.c * (1.0 + dc),
                ..*p
            };
            let o = continuous(&q)?;
            out.push(Deviation {
                m_rel: dm,
                c_rel: dc,
                m: q.m,
                c: q.c,
                t_switch: o.t_switch,
                t_star: o.t_star,
                discrete_min_steps: bounded_min_steps(&q, [0.0, 0.0]).ok().flatten(),
            });
        }
    }
    Ok(out)
}
