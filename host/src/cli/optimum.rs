//! `pilco-host optimum`: the time optimum of the double integrator with friction (also under a
//! speed limit), or of any plant plugin that declares a linear model (`--plant`).

use crate::linear::closed_form::{Params, bounded_min_steps, continuous};
use crate::scenario::table1::deviation_table;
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
    /// A speed limit |v| <= V (m/s, > 0): also the discrete-time minimum keeping it at every
    /// sampled state, and the friction-aware time optimum under it (accelerate, cruise, brake).
    #[arg(long, value_name = "V")]
    pub v_max: Option<f64>,
    /// Compute the references of this plant plugin from what it declares (its linear model,
    /// its limits, its target region), instead of the double integrator of the flags above.
    #[arg(long, value_name = "PLANT.wasm")]
    pub plant: Option<std::path::PathBuf>,
    /// With --plant: the run configuration whose `[plant]` settings and `[[limit]]` tables
    /// apply.
    #[arg(long, value_name = "FILE")]
    pub config: Option<std::path::PathBuf>,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

/// `--v-max`: the LP minimum under |v| <= V and the friction-aware optimum (k = 0).
fn under_speed_limit(p: &Params, v: f64, region: [f64; 2]) -> anyhow::Result<serde_json::Value> {
    use crate::linear::steps::{End, StepProblem};
    use crate::plugin::declared::DeclaredLimit;
    if !(v.is_finite() && v > 0.0) {
        anyhow::bail!("--v-max must be a finite number > 0, got {v}");
    }
    let (a, b) = crate::linear::closed_form::zoh_matrices(p);
    let ad = pilco_gauss::DMatrix::from_row_slice(2, 2, &[a[0][0], a[0][1], a[1][0], a[1][1]]);
    let bd = pilco_gauss::DMatrix::from_row_slice(2, 1, &b);
    let lim = [DeclaredLimit {
        entry: 1,
        lower: Some(-v),
        upper: Some(v),
        hard: false,
    }];
    let prob = StepProblem {
        ad: &ad,
        bd: &bd,
        x0: &[0.0, 0.0],
        target: &[p.length, 0.0],
        u_min: &[-p.u_max],
        u_max: &[p.u_max],
        limits: &lim,
    };
    let max = crate::linear::MAX_STEPS;
    let exact = prob
        .min_steps(End::Exact, max)
        .map_err(anyhow::Error::msg)?;
    let reg = prob
        .min_steps(End::Region(&region), max)
        .map_err(anyhow::Error::msg)?;
    let t = if p.k == 0.0 {
        crate::linear::speed_limit::friction_optimum(p.m, p.c, p.u_max, p.length, Some(v))
            .ok()
            .map(|(t, _, peak)| (t, peak))
    } else {
        None
    };
    Ok(serde_json::json!({
        "v_max": v, "discrete_min_steps": exact, "discrete_min_steps_region": reg,
        "t_star": t.map(|t| t.0), "peak_speed": t.map(|t| t.1),
        "discrete_method": "exact: a linear feasibility problem per step count (microlp), |v| <= v-max at every sampled state",
    }))
}

fn print_limited(l: &serde_json::Value, dt: f64, region: &[f64]) {
    let show = |n: Option<u64>| {
        n.map(|n| format!("{n} steps ({:.2} s)", n as f64 * dt))
            .unwrap_or("unreachable".into())
    };
    println!("  under |v| <= {} m/s:", l["v_max"]);
    if let Some(t) = l["t_star"].as_f64() {
        println!(
            "    continuous (friction-aware: accelerate, cruise at the limit, brake): T = {t:.6} s"
        );
    }
    println!(
        "    fewest steps onto [L, 0]:          {}",
        show(l["discrete_min_steps"].as_u64())
    );
    println!(
        "    fewest steps into the region ±[{}, {}]: {}",
        region[0],
        region[1],
        show(l["discrete_min_steps_region"].as_u64())
    );
}

/// `--plant`: the references of a plugin from what it declares.
fn for_plant(a: &OptimumArgs, plant: &std::path::Path) -> anyhow::Result<i32> {
    use crate::plugin::{PlantPlugin, Role, Sandbox};
    let cfg = match &a.config {
        Some(p) => {
            let text = pilco_files::read_regular_text(p, crate::study::runfolder::MAX_META_BYTES)
                .map_err(|e| anyhow::anyhow!("--config: {e}"))?;
            crate::study::StudyConfig::from_toml(&text, &p.display().to_string())
                .map_err(anyhow::Error::msg)?
        }
        None => crate::study::StudyConfig::default(),
    };
    let rt = super::runtime(false)?;
    let file = rt.load(plant)?;
    file.expect_role(Role::Plant)?;
    let mut p = PlantPlugin::new(&rt, &file, Sandbox::default())?;
    let info =
        p.configure(&crate::settings::from_table(&cfg.plant).map_err(anyhow::Error::msg)?)?;
    let task = p.task().clone();
    let limits = crate::study::limits::in_force(&task, &cfg.limits, &cfg.constraints)
        .map_err(anyhow::Error::msg)?;
    let tol = if cfg.target_region.tolerance.is_empty() {
        task.tolerance.clone()
    } else {
        cfg.target_region.tolerance.clone()
    };
    let lim: Vec<_> = limits.iter().map(|l| (l.limit.clone(), l.text())).collect();
    let Some(o) = crate::linear::summary(
        &task,
        &info.initial_state.mean,
        &info.control_min,
        &info.control_max,
        info.dt,
        &tol,
        &lim,
        crate::linear::MAX_STEPS,
    ) else {
        anyhow::bail!(
            "plant `{}` declares no linear model (task.linear): its references cannot be computed",
            info.name
        );
    };
    if a.json {
        println!("{}", serde_json::to_string_pretty(&o)?);
        return Ok(0);
    }
    let show = |n: Option<usize>| {
        n.map(|n| format!("{n} steps ({:.2} s)", n as f64 * info.dt))
            .unwrap_or("not within the search".into())
    };
    println!(
        "plant `{}` {} ({}): from its declared linear model, dt = {} s, target region {}",
        info.name,
        info.version,
        plant.display(),
        info.dt,
        task.region_text(&tol)
    );
    if let (Some(t), Some(ts)) = (o.t_star, o.t_switch) {
        println!("  continuous: bang-bang, switch at t_sw = {ts:.6} s, T* = {t:.6} s");
    }
    println!(
        "  fewest steps onto the target:      {}",
        show(o.discrete_min_steps)
    );
    println!(
        "  fewest steps into the region:      {}",
        show(o.discrete_min_steps_region)
    );
    if !o.limits.is_empty() {
        println!("  under the limits ({}):", o.limits.join("; "));
        if let Some(t) = o.limited_t_star {
            println!("    continuous (friction-aware): T = {t:.6} s");
        }
        println!(
            "    fewest steps onto the target: {}",
            show(o.limited_min_steps)
        );
        println!(
            "    fewest steps into the region: {}",
            show(o.limited_min_steps_region)
        );
    }
    Ok(0)
}

pub fn run(a: OptimumArgs) -> anyhow::Result<i32> {
    if let Some(plant) = &a.plant {
        return for_plant(&a, plant);
    }
    if a.config.is_some() {
        anyhow::bail!("--config applies with --plant only");
    }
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
        let limited = a
            .v_max
            .map(|v| under_speed_limit(&p, v, [a.region[0], a.region[1]]))
            .transpose()?;
        if a.json {
            println!(
                "{}",
                serde_json::to_string_pretty(&serde_json::json!({
                    "params": p, "discrete_min_steps": exact, "discrete_min_steps_region": region,
                    "region": a.region, "speed_limit": limited,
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
            if let Some(l) = &limited {
                print_limited(l, a.dt, &a.region);
            }
        }
        return Ok(0);
    }
    let o = continuous(&p).map_err(flag)?;
    let table = deviation_table(&p, a.deviation).map_err(anyhow::Error::msg)?;
    let limited = a
        .v_max
        .map(|v| under_speed_limit(&p, v, [a.region[0], a.region[1]]))
        .transpose()?;
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "params": p, "t_switch": o.t_switch, "t_star": o.t_star, "peak_speed": o.peak_speed,
                "discrete_min_steps": exact, "discrete_min_steps_region": region, "region": a.region,
                "discrete_method": "exact: zonotope membership of the target in the N-step reachable set (support function on every generator normal)",
                "deviations": table, "speed_limit": limited,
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
    if let Some(l) = &limited {
        print_limited(l, a.dt, &a.region);
    }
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
