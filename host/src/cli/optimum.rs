//! `pilco-host optimum`: the time optimum of the double integrator with friction.

use crate::study::optimum::{Params, continuous, deviation_table, discrete_min_steps};
use clap::Args;

#[derive(Args, Debug)]
pub struct OptimumArgs {
    /// Mass m (kg).
    #[arg(long, default_value_t = 0.5)]
    pub m: f64,
    /// Viscous friction c (N s/m).
    #[arg(long, default_value_t = 0.1)]
    pub c: f64,
    /// Control bound U (N).
    #[arg(long, default_value_t = 4.0)]
    pub umax: f64,
    /// Distance L (m).
    #[arg(long, default_value_t = 5.0)]
    pub length: f64,
    /// Sampling interval of the discrete-time minimum (s).
    #[arg(long, default_value_t = 0.1)]
    pub dt: f64,
    /// Relative deviation of m and c for the table (the study: 0.04).
    #[arg(long, default_value_t = 0.04)]
    pub deviation: f64,
    /// Target-region half-widths for the region minimum [position, velocity].
    #[arg(long, num_args = 2, default_values_t = [0.1, 0.3])]
    pub region: Vec<f64>,
    #[arg(long)]
    pub json: bool,
}

pub fn run(a: OptimumArgs) -> anyhow::Result<i32> {
    if !(a.dt > 0.0) {
        anyhow::bail!("--dt must be > 0, got {}", a.dt);
    }
    let p = Params {
        m: a.m,
        c: a.c,
        u_max: a.umax,
        length: a.length,
        dt: a.dt,
    };
    let o = continuous(&p).map_err(anyhow::Error::msg)?;
    let exact = discrete_min_steps(&p, [0.0, 0.0], 1_000_000);
    let region = discrete_min_steps(&p, [a.region[0], a.region[1]], 1_000_000);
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
