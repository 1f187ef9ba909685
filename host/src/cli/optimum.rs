//! `pilco-host optimum`: the time optimum of the double integrator with friction.

use crate::scenario::optimum::{Params, bounded_min_steps, continuous, deviation_table};
use clap::Args;

#[derive(Args, Debug)]
pub struct OptimumArgs {
    /// Mass m (kg), in (0, 1e6].
    #[arg(long, default_value_t = 0.5)]
    pub m: f64,
    /// Viscous friction c (N s/m), in [0, 1e6].
    #[arg(long, default_value_t = 0.1)]
    pub c: f64,
    /// Spring constant k (N/m), in [0, 1e6]: a mass-spring-damper (discrete minimum only).
    #[arg(long, default_value_t = 0.0)]
    pub k: f64,
    /// Control bound U (N), in (0, 1e9].
    #[arg(long, default_value_t = 4.0)]
    pub umax: f64,
    /// Distance L (m), in (0, 1e9].
    #[arg(long, default_value_t = 5.0)]
    pub length: f64,
    /// Sampling interval of the discrete-time minimum (s), in [1e-6, 1e3]; the minimum is
    /// searched over at most 10000 steps.
    #[arg(long, default_value_t = 0.1)]
    pub dt: f64,
    /// Relative deviation of m and c for the table (the study: 0.04), in [0, 0.5].
    #[arg(long, default_value_t = 0.04)]
    pub deviation: f64,
    /// Target-region half-widths for the region minimum [position, velocity], finite, >= 0.
    #[arg(long, num_args = 2, default_values_t = [0.1, 0.3])]
    pub region: Vec<f64>,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: OptimumArgs) -> anyhow::Result<i32> {
    if !(a.deviation.is_finite() && (0.0..=0.5).contains(&a.deviation)) {
        anyhow::bail!("--deviation must be in [0, 0.5], got {}", a.deviation);
    }
    let p = Params {
        k: a.k,
        m: a.m,
        c: a.c,
        u_max: a.umax,
        length: a.length,
        dt: a.dt,
    };
    let flag = |e: String| anyhow::anyhow!("--{}", e.replacen("u-max", "umax", 1));
    p.check().map_err(flag)?;
    let exact = bounded_min_steps(&p, [0.0, 0.0]).map_err(anyhow::Error::msg)?;
    let region = bounded_min_steps(&p, [a.region[0], a.region[1]])
        .map_err(|e| anyhow::anyhow!("--region: {e}"))?;
    if p.k > 0.0 {
        // with a spring: no closed-form continuous optimum, the discrete minimum only
        let show = |n: Option<usize>| {
            n.map(|n| format!("{n} steps ({:.2} s)", n as f64 * a.dt))
                .unwrap_or("unreachable".into())
        };
        if a.json {
            println!(
                "{}",
                serde_json::to_string_pretty(&serde_json::json!({
                    "params": p, "discrete_min_steps": exact, "discrete_min_steps_region": region,
                    "region": a.region,
                }))?
            );
        } else {
            println!(
                "m x'' = -k x - c x' + u, |u| <= {}, rest at 0 to [{}, 0] (m = {}, c = {}, k = {}), zero-order hold dt = {} s:",
                a.umax, a.length, a.m, a.c, a.k, a.dt
            );
            println!("  fewest steps onto [L, 0]:          {}", show(exact));
            println!(
                "  fewest steps into the region ±[{}, {}]: {}",
                a.region[0],
                a.region[1],
                show(region)
            );
        }
        return Ok(0);
    }
    let o = continuous(&p).map_err(flag)?;
    let table = deviation_table(&p, a.deviation).map_err(anyhow::Error::msg)?;
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "params": p, "t_switch": o.t_switch, "t_star": o.t_star, "peak_speed": o.peak_speed,
                "discrete_min_steps": exact, "discrete_min_steps_region": region, "region": a.region,
                "discrete_method": "exact: zonotope membership of the target in the N-step reachable set (support function on every generator normal)",
                "deviations": table,
            }))?
        );
        return Ok(0);
    }
    println!(
        "time optimum of m dv/dt = -c v + u, |u| <= {}, rest to rest over {} m (m = {}, c = {})",
        a.umax, a.length, a.m, a.c
    );
    println!(
        "  continuous: bang-bang, switch at t_sw = {:.6} s, T* = {:.6} s, peak speed {:.6} m/s",
        o.t_switch, o.t_star, o.peak_speed
    );
    let show = |n: Option<usize>| {
        n.map(|n| format!("{n} steps ({:.2} s)", n as f64 * a.dt))
            .unwrap_or("unreachable".into())
    };
    println!(
        "  discrete (zero-order hold, dt = {} s; exact zonotope method):",
        a.dt
    );
    println!("    fewest steps onto [L, 0]:          {}", show(exact));
    println!(
        "    fewest steps into the region ±[{}, {}]: {}",
        a.region[0],
        a.region[1],
        show(region)
    );
    println!("  deviations of m and c by ±{}%:", a.deviation * 100.0);
    println!(
        "    {:>7} {:>7} {:>10} {:>10} {:>10} {:>10}",
        "dm", "dc", "m", "c", "t_sw [s]", "T* [s]"
    );
    for r in &table {
        println!(
            "    {:>+6.1}% {:>+6.1}% {:>10.4} {:>10.4} {:>10.6} {:>10.6}",
            r.m_rel * 100.0,
            r.c_rel * 100.0,
            r.m,
            r.c,
            r.t_switch,
            r.t_star
        );
    }
    Ok(0)
}
