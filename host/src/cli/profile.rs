//! `pilco-host profile`: from a learned run (or the analytic optimum) to rescaled velocity
//! profiles with setpoints to track, the friction-aware comparison and a figure.

use crate::bindings::profile::{Breakpoint, ProfileLimits, VelocityProfile};
use crate::bindings::types::{Setting, SettingValue};
use crate::linear::speed_limit::friction_optimum;
use crate::plugin::{Cause, ProfilePlugin, Sandbox};
use crate::scenario::profile::{Points, fit_triangle, max_force, setpoint_count, setpoints, stats};
use anyhow::{Context, Result, bail};
use clap::Args;
use serde_json::{Value, json};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ProfileArgs {
    /// A run folder: the learned triangle is fitted to its best episode.
    #[arg(long, conflicts_with = "optimum")]
    pub run: Option<PathBuf>,
    /// Start from the analytic (friction-free) triangle of the plant parameters instead.
    #[arg(long)]
    pub optimum: bool,
    /// Mass m (kg) [with --optimum; a run uses its own].
    #[arg(long, default_value_t = 0.5)]
    pub m: f64,
    /// Viscous friction c (N s/m).
    #[arg(long, default_value_t = 0.1)]
    pub c: f64,
    /// Control bound U (N); the acceleration bound is U/m.
    #[arg(long, default_value_t = 4.0)]
    pub umax: f64,
    /// Distance L (m).
    #[arg(long, default_value_t = 5.0)]
    pub length: f64,
    /// Setpoint interval (s).
    #[arg(long, default_value_t = 0.1)]
    pub dt: f64,
    /// Velocity limit (m/s).
    #[arg(long)]
    pub v_max: Option<f64>,
    /// A transform request as key=value pairs, e.g. "mode=t,r-h=0.8" or
    /// "mode=t2,r-a1=0.6,r-h1=0.5,r-h2=0.2"; repeat for several. Default: one request that
    /// respects --v-max.
    #[arg(long = "request")]
    pub requests: Vec<String>,
    /// The profile-transform plugin (default: trapezoid_rescaler.wasm, found like the shipped plugins).
    #[arg(long)]
    pub rescaler: Option<PathBuf>,
    /// Output folder (default: <run>/profiles, or ./profiles with --optimum).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Parse "k=v,k=v" into settings (numbers where they parse, text otherwise).
pub fn parse_request(text: &str) -> Result<Vec<Setting>> {
    let mut out = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let Some((k, v)) = part.split_once('=') else {
            bail!("request `{text}`: `{part}` is not key=value")
        };
        let (k, v) = (k.trim(), v.trim());
        let value = match v.parse::<f64>() {
            Ok(x) => SettingValue::Number(x),
            Err(_) => SettingValue::Text(v.trim_matches('"').to_string()),
        };
        out.push(Setting {
            key: k.to_string(),
            value,
        });
    }
    Ok(out)
}

struct Source {
    kind: &'static str,
    points: Points,
    fit: Option<crate::scenario::profile::TriangleFit>,
    m: f64,
    c: f64,
    u: f64,
    length: f64,
    dt: f64,
    plant: Option<PathBuf>,
    /// From a run: the best episode's own motion — its velocity over time, the time it
    /// reached the target region, the largest control it used, and the limits it learned under.
    learned: Option<(Points, Option<f64>, f64, Vec<String>)>,
}

fn from_run(dir: &std::path::Path) -> Result<Source> {
    let summary: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("summary.json")).with_context(|| {
            format!(
                "{} has no summary.json (is it a run folder?)",
                dir.display()
            )
        })?,
    )?;
    let params = &summary["optimum"]["params"];
    if !params.is_object() {
        bail!(
            "the run's plant has no double-integrator parameters (mass, friction) in its summary; use --optimum with --m --c --umax --length"
        );
    }
    let get = |k: &str| {
        params[k]
            .as_f64()
            .with_context(|| format!("summary.json optimum.params.{k} is missing"))
    };
    let best = summary["best_episode"]
        .as_u64()
        .context("the run has no learning episode yet (summary.json best_episode is null)")?;
    let ep: Value = serde_json::from_str(&std::fs::read_to_string(
        dir.join(format!("episodes/ep-{best:03}.json")),
    )?)?;
    let states = ep["truth"]
        .as_array()
        .or(ep["states"].as_array())
        .context("episode without states")?;
    let times: Vec<f64> = ep["times"]
        .as_array()
        .context("episode without times")?
        .iter()
        .filter_map(|t| t.as_f64())
        .collect();
    let v: Vec<f64> = states
        .iter()
        .map(|x| x[1].as_f64().unwrap_or(f64::NAN))
        .collect();
    // The triangle must cover the task's distance, so its height follows from its base.
    let length = get("length")?;
    let fit = fit_triangle(&times, &v, Some(length))
        .with_context(|| format!("cannot fit a triangle to the velocity of episode {best}"))?;
    let man: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).unwrap_or_default())
            .unwrap_or(Value::Null);
    let trace: Points = times.iter().copied().zip(v.iter().copied()).collect();
    let reached = ep["steps_to_target"]
        .as_u64()
        .and_then(|k| times.get(k as usize).copied());
    let max_u = ep["controls"]
        .as_array()
        .map(|us| {
            us.iter()
                .filter_map(|u| u[0].as_f64())
                .fold(0.0, |m: f64, x| m.max(x.abs()))
        })
        .unwrap_or(0.0);
    let limits: Vec<String> = summary["optimum"]["limits"]
        .as_array()
        .map(|l| {
            l.iter()
                .filter_map(|x| x.as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default();
    Ok(Source {
        learned: Some((trace, reached, max_u, limits)),
        kind: "run",
        points: vec![(0.0, 0.0), (fit.t_switch, fit.peak), (fit.t_travel, 0.0)],
        fit: Some(fit),
        m: get("m")?,
        c: get("c")?,
        u: get("u_max")?,
        length,
        dt: get("dt")?,
        plant: man["plant"]["path"].as_str().map(PathBuf::from),
    })
}

pub fn run(a: ProfileArgs) -> Result<i32> {
    if !(a.dt.is_finite() && (1e-4..=10.0).contains(&a.dt)) {
        bail!("--dt must be in [1e-4, 10] s, got {}", a.dt);
    }
    if let Some(v) = a.v_max
        && !(v.is_finite() && v > 0.0 && v <= 1e6)
    {
        bail!("--v-max must be in (0, 1e6] m/s, got {v}");
    }
    if a.requests.len() > 100 {
        bail!("at most 100 --request per call, got {}", a.requests.len());
    }
    let src = match (&a.run, a.optimum) {
        (Some(dir), _) => from_run(dir)?,
        (None, true) => {
            crate::linear::closed_form::Params {
                k: 0.0,
                m: a.m,
                c: a.c,
                u_max: a.umax,
                length: a.length,
                dt: a.dt,
            }
            .check()
            .map_err(|e| anyhow::anyhow!("--{}", e.replacen("u-max", "umax", 1)))?;
            let acc = a.umax / a.m;
            let t = 2.0 * (a.length / acc).sqrt();
            Source {
                kind: "optimum",
                points: vec![(0.0, 0.0), (t / 2.0, acc * t / 2.0), (t, 0.0)],
                fit: None,
                m: a.m,
                c: a.c,
                u: a.umax,
                length: a.length,
                dt: a.dt,
                plant: None,
                learned: None,
            }
        }
        (None, false) => {
            bail!("give --run DIR (a learned run) or --optimum (the analytic triangle)")
        }
    };
    let near = src.plant.clone().unwrap_or_else(|| PathBuf::from("."));
    let rescaler = match &a.rescaler {
        Some(p) => p.clone(),
        None => super::run::find_plugin("trapezoid_rescaler.wasm", &near)?,
    };
    let rt = super::runtime(false)?;
    let file = rt.load(&rescaler)?;
    let mut plugin = ProfilePlugin::new(&rt, &file, Sandbox::default())?;
    let limits = ProfileLimits {
        a_max: src.u / src.m,
        v_max: a.v_max,
    };
    let input = VelocityProfile {
        points: src
            .points
            .iter()
            .map(|&(t, v)| Breakpoint { t, v })
            .collect(),
        label: "learned triangle".into(),
    };
    let (opt_t, opt_pts, opt_peak) =
        friction_optimum(src.m, src.c, src.u, src.length, a.v_max).map_err(anyhow::Error::msg)?;
    let out_dir = a.out.clone().unwrap_or_else(|| match &a.run {
        Some(d) => d.join("profiles"),
        None => PathBuf::from("profiles"),
    });
    std::fs::create_dir_all(&out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    let requests: Vec<String> = if a.requests.is_empty() {
        vec![String::new()]
    } else {
        a.requests.clone()
    };
    let mut rows = Vec::new();
    let mut drawn: Vec<(String, Points)> = vec![(
        if src.kind == "run" {
            "learned triangle".into()
        } else {
            "time-optimal triangle (friction-free)".into()
        },
        src.points.clone(),
    )];
    let describe = |label: &str, pts: &Points, file: Option<String>| -> Value {
        let (dist, dur, peak) = stats(pts);
        let f = max_force(pts, src.m, src.c);
        json!({
            "label": label, "breakpoints": pts.iter().map(|p| [p.0, p.1]).collect::<Vec<_>>(),
            "duration_s": dur, "peak_speed": peak, "distance": dist,
            "max_force": f, "followable_within_u_max": f <= src.u * (1.0 + 1e-9),
            "time_above_friction_optimum_s": dur - opt_t, "setpoints_csv": file,
        })
    };
    let input_row = describe("input", &src.points, None);
    // the run's own motion, next to the rescaled profiles and the optimum under the same limit
    let learned_row = src.learned.as_ref().map(|(trace, reached, max_u, limits)| {
        let peak = trace.iter().fold(0.0, |m: f64, p| m.max(p.1.abs()));
        json!({
            "label": if limits.is_empty() { "learned motion (best episode)".to_string() } else { format!("learned under the limits ({})", limits.join("; ")) },
            "reached_region_s": reached, "peak_speed": peak, "max_force": max_u,
            "followable_within_u_max": true,
            "time_above_friction_optimum_s": reached.map(|t| t - opt_t),
        })
    });
    let mut failed = 0usize;
    for (k, req) in requests.iter().enumerate() {
        let settings = parse_request(req)?;
        match plugin.transform(&input, limits, &settings) {
            Ok(p) => {
                let pts: Points = p.points.iter().map(|b| (b.t, b.v)).collect();
                if let Err(why) = setpoint_count(&pts, src.dt) {
                    rows.push(json!({"request": req, "label": p.label, "refused": why}));
                    continue;
                }
                let csv = format!("setpoints-{k}.csv");
                let mut text = String::from("t_s,x_m,v_mps,a_mps2\n");
                for s in setpoints(&pts, src.dt) {
                    text += &format!("{:.6},{:.9},{:.9},{:.9}\n", s[0], s[1], s[2], s[3]);
                }
                std::fs::write(out_dir.join(&csv), text)?;
                let mut row = describe(&p.label, &pts, Some(csv));
                row["request"] = json!(req);
                rows.push(row);
                drawn.push((p.label.clone(), pts));
            }
            Err(e) => match &e.cause {
                // the transform's own refusal (an infeasible request): a result
                Cause::Guest(g) => rows.push(
                    json!({"request": req, "refused": crate::plugin::error::describe_guest_error(g)}),
                ),
                // a broken plugin (trap, invalid output): reported, the other requests go on
                _ => {
                    failed += 1;
                    rows.push(json!({"request": req, "failed": e.to_string()}));
                }
            },
        }
    }
    if let Some((trace, ..)) = &src.learned {
        drawn.push(("learned motion (best episode)".into(), trace.clone()));
    }
    drawn.push((
        format!(
            "time optimum with friction{}",
            a.v_max.map(|v| format!(", v ≤ {v}")).unwrap_or_default()
        ),
        opt_pts.clone(),
    ));
    crate::scenario::profile_figure::profile_figure(&out_dir, &drawn, a.v_max)?;
    let result = json!({
        "source": src.kind, "fit": src.fit, "input": input_row, "learned": learned_row,
        "plant": {"m": src.m, "c": src.c, "u_max": src.u, "length": src.length, "a_max": src.u / src.m},
        "v_max": a.v_max, "friction_optimum": {"duration_s": opt_t, "peak_speed": opt_peak},
        "profiles": rows, "rescaler": file.path, "figure": out_dir.join("profiles.svg"),
    });
    std::fs::write(
        out_dir.join("profiles.json"),
        serde_json::to_string_pretty(&result)?,
    )?;
    // every request refused is not a success: nothing was produced
    let produced = rows
        .iter()
        .filter(|r| r.get("label").is_some() && r.get("refused").is_none())
        .count();
    let none_made = !requests.is_empty() && produced == 0;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&result)?);
        return Ok(if failed > 0 || none_made { 1 } else { 0 });
    }
    if let Some(f) = &src.fit {
        println!(
            "learned triangle (best episode, covering L): switch {:.4} s, travel {:.4} s, peak {:.4} m/s; fit RMS {:.3} m/s, R² {:.4}; area {:.4} m, the trace covered {:.4} m; slopes +{:.2} / -{:.2} m/s² (bound {:.2})",
            f.t_switch,
            f.t_travel,
            f.peak,
            f.rms,
            f.r2,
            f.area,
            f.distance,
            f.accel,
            f.decel,
            src.u / src.m
        );
    }
    println!(
        "time optimum with friction{}: {:.4} s (peak {:.4} m/s)",
        a.v_max
            .map(|v| format!(" under v ≤ {v} m/s"))
            .unwrap_or_default(),
        opt_t,
        opt_peak
    );
    if let Some(l) = &learned_row {
        println!(
            "  {:<40} reached the region at {} s ({}), peak {:.4} m/s, force used {:.3} N (the plant drove it)",
            l["label"].as_str().unwrap_or(""),
            l["reached_region_s"]
                .as_f64()
                .map(|t| format!("{t:.4}"))
                .unwrap_or("-".into()),
            l["time_above_friction_optimum_s"]
                .as_f64()
                .map(|d| format!("{d:+.4} s vs optimum"))
                .unwrap_or("never".into()),
            l["peak_speed"].as_f64().unwrap_or(0.0),
            l["max_force"].as_f64().unwrap_or(0.0)
        );
    }
    for r in &rows {
        if let Some(why) = r.get("failed") {
            println!(
                "  {:<40} FAILED: {}",
                r["request"].as_str().unwrap_or(""),
                why.as_str().unwrap_or("")
            );
            continue;
        }
        match r.get("refused") {
            Some(why) => println!(
                "  {:<40} refused: {}",
                r["request"].as_str().unwrap_or(""),
                why.as_str().unwrap_or("")
            ),
            None => println!(
                "  {:<40} {:<40} T {:.4} s ({:+.4} s vs optimum), peak {:.4} m/s, distance {:.6} m, force needed {:.3} N ({})",
                r["request"].as_str().unwrap_or(""),
                r["label"].as_str().unwrap_or(""),
                r["duration_s"].as_f64().unwrap_or(0.0),
                r["time_above_friction_optimum_s"].as_f64().unwrap_or(0.0),
                r["peak_speed"].as_f64().unwrap_or(0.0),
                r["distance"].as_f64().unwrap_or(0.0),
                r["max_force"].as_f64().unwrap_or(0.0),
                if r["followable_within_u_max"] == true {
                    "within u_max"
                } else {
                    "EXCEEDS u_max"
                }
            ),
        }
    }
    println!(
        "wrote {} (profiles.json, setpoints-*.csv, profiles.svg/png)",
        out_dir.display()
    );
    if failed > 0 {
        eprintln!(
            "error: the profile plugin {} failed on {failed} of {} requests (see above)",
            file.path.display(),
            requests.len()
        );
        return Ok(1);
    }
    if none_made {
        eprintln!(
            "error: every one of the {} requests was refused (see above); no profile was made",
            requests.len()
        );
        return Ok(1);
    }
    Ok(0)
}
