//! `cargo xtask alphabot` — the sim-to-real flow: calibrate the car, learn in a simulation of
//! that car, run the learned policy on the car and keep learning there.
//!
//! 1. **Calibrate**: without `--address` (the simulated car) it runs `alphabot-daemon calibrate`
//!    on the simulated car itself (`--params F` sets that car); with `--address` (a real car)
//!    it takes `--calibration F`, the file `alphabot-daemon --backend gpio calibrate` wrote on
//!    the Pi. Written or copied to `<out>/calibration.toml`. (With `--address`, `--params F`
//!    names the parameters the car's daemon runs with, which `--refit` needs.)
//! 2. **Learn in simulation**: a second, simulated daemon runs the calibrated car (`--params
//!    calibration.toml`, faster than real time) and `pilco-host` learns on it through the bridge
//!    plugin, with the car's own configuration (`examples/alphabot.toml`), 20 learning episodes,
//!    `--sim-runs K` times (default 3, seeds S, S+100, …) → `<out>/sim-<k>`.
//! 3. **Transfer and learn on the car**: the car run starts from the best policy of the
//!    simulation run with the lowest episode cost (`--init-policy`), and its model from the
//!    simulation runs' transitions where the car has none of its own (`--prior-data`; not with
//!    `--no-prior`) → `<out>/car`.
//!
//! 4. With `--refit`: after each car episode `alphabot-daemon refit` fits the car model to the
//!    car's episodes so far and prints how far the calibrated and the refitted simulation are
//!    from the newest (a refit that outlasts an episode covers the ones that came meanwhile);
//!    at the end the whole table → `<out>/refit.toml`.
//!
//! `--uncalibrated` learns step 2 on the double integrator set up by hand like the car
//! (`examples/alphabot-sim.toml`) instead; `--scratch` skips steps 1–2 and learns on the car
//! from random controls. `--seed N` seeds the learning (and the simulated car's noise);
//! `--realtime` runs the simulated car at 10 Hz wall-clock time; `--token-file` is the car
//! daemon's pre-shared token.

use crate::{cargo, root, run, target_dir};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

struct Daemon(std::process::Child);

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[derive(Default)]
struct Opts {
    address: Option<String>,
    token: Option<PathBuf>,
    calibration: Option<PathBuf>,
    params: Option<PathBuf>,
    uncalibrated: bool,
    scratch: bool,
    realtime: bool,
    seed: u64,
    sim_runs: u64,
    refit: bool,
    no_prior: bool,
}

fn absolute(flag: &str, p: Option<&String>) -> Result<PathBuf, String> {
    let p = PathBuf::from(p.ok_or(format!("{flag} needs a path"))?);
    std::fs::canonicalize(&p).map_err(|e| format!("{flag} {}: {e}", p.display()))
}

fn parse(args: &[String]) -> Result<Opts, String> {
    let mut o = Opts {
        seed: 1,
        sim_runs: 3,
        ..Opts::default()
    };
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--address" => o.address = Some(it.next().ok_or("--address needs HOST:PORT")?.clone()),
            "--token-file" => o.token = Some(absolute(a, it.next())?),
            "--calibration" => o.calibration = Some(absolute(a, it.next())?),
            "--params" => o.params = Some(absolute(a, it.next())?),
            "--seed" => {
                let v = it.next().ok_or("--seed needs a number")?;
                o.seed = v.parse().map_err(|_| format!("--seed {v}: not a number"))?;
            }
            "--sim-runs" => {
                let v = it.next().ok_or("--sim-runs needs a number")?;
                o.sim_runs = v
                    .parse()
                    .ok()
                    .filter(|n| (1..=20).contains(n))
                    .ok_or(format!("--sim-runs {v}: need 1 to 20"))?;
            }
            "--uncalibrated" => o.uncalibrated = true,
            "--refit" => o.refit = true,
            "--no-prior" => o.no_prior = true,
            "--scratch" => o.scratch = true,
            "--realtime" => o.realtime = true,
            other => return Err(format!("alphabot: unknown argument `{other}`")),
        }
    }
    if o.address.is_some() && o.calibration.is_none() && !o.uncalibrated && !o.scratch {
        return Err("a real car needs its calibration: on the Pi run `alphabot-daemon --backend gpio calibrate --out calibration.toml` (with the --params of your track), copy the file here and pass --calibration calibration.toml (or --uncalibrated)".into());
    }
    Ok(o)
}

/// Start a simulated car daemon on `addr` with `extra` arguments; wait until it listens.
fn start_daemon(bin: &Path, addr: &str, extra: &[&std::ffi::OsStr]) -> Result<Daemon, String> {
    let mut cmd = Command::new(bin.join("alphabot-daemon"));
    cmd.args(["--listen", addr]).args(extra);
    eprintln!("xtask: starting a simulated car: {cmd:?}");
    let d = Daemon(
        cmd.spawn()
            .map_err(|e| format!("could not start {cmd:?}: {e}"))?,
    );
    let mut d = d;
    let t0 = Instant::now();
    let taken =
        || format!("the simulated car daemon does not listen on {addr} (is the port taken?)");
    loop {
        // a daemon that could not bind exits: what answers is then someone else's
        if let Ok(Some(status)) = d.0.try_wait() {
            return Err(format!("{} (it exited: {status})", taken()));
        }
        if std::net::TcpStream::connect(addr).is_ok() {
            std::thread::sleep(Duration::from_millis(100));
            if let Ok(Some(status)) = d.0.try_wait() {
                return Err(format!("{} (it exited: {status})", taken()));
            }
            return Ok(d);
        }
        if t0.elapsed() > Duration::from_secs(10) {
            return Err(taken());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// `examples/alphabot.toml` pointed at `addr` (and the token, kept in its file).
fn car_config(root: &Path, addr: &str, token: Option<&Path>) -> Result<String, String> {
    let example = root.join("examples/alphabot.toml");
    let mut text = std::fs::read_to_string(&example)
        .map_err(|e| format!("reading {}: {e}", example.display()))?
        .replace("127.0.0.1:7777", addr);
    if let Some(t) = token {
        text = text.replacen(
            "[plant]",
            &format!(
                "[plant]\ntoken = {{ file = {:?} }}",
                t.display().to_string()
            ),
            1,
        );
    }
    Ok(text)
}

fn write(path: &Path, text: &str) -> Result<(), String> {
    std::fs::write(path, text).map_err(|e| format!("writing {}: {e}", path.display()))
}

/// The lowest episode cost of a run folder (its summary.json).
fn lowest_cost(dir: &Path) -> Result<f64, String> {
    let f = dir.join("summary.json");
    let text = std::fs::read_to_string(&f).map_err(|e| format!("{}: {e}", f.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", f.display()))?;
    v["episodes"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|e| e["cost"].as_f64())
        .min_by(f64::total_cmp)
        .ok_or_else(|| format!("{}: no episode costs", f.display()))
}

/// A new folder `base`, or `base-2`, `base-3`, … if it exists (two flows started in the same
/// second each get their own).
fn fresh_dir(parent: &Path, base: &str) -> Result<PathBuf, String> {
    for k in 1..1000 {
        let name = if k == 1 {
            base.to_string()
        } else {
            format!("{base}-{k}")
        };
        let dir = parent.join(name);
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(format!("creating {}: {e}", dir.display())),
        }
    }
    Err(format!(
        "no free folder name {base}-N in {}",
        parent.display()
    ))
}

fn free_port() -> Result<u16, String> {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .map_err(|e| format!("no free port on loopback: {e}"))
}

pub fn alphabot(plugins: &Path, args: &[String]) -> Result<(), String> {
    let o = parse(args)?;
    let root = root();
    run(cargo().current_dir(&root).args([
        "build",
        "--release",
        "-p",
        "pilco-host",
        "-p",
        "alphabot-daemon",
    ]))?;
    let bin = target_dir(&root).join("release");
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    let runs = root.join("runs");
    std::fs::create_dir_all(&runs).map_err(|e| format!("creating {}: {e}", runs.display()))?;
    let out = fresh_dir(&runs, &format!("alphabot-{secs}"))?;
    // the simulated car on a free port: flows run side by side do not share a car
    let addr = match &o.address {
        Some(a) => a.clone(),
        None => format!("127.0.0.1:{}", free_port()?),
    };
    let car_cfg = out.join("alphabot.toml");
    write(&car_cfg, &car_config(&root, &addr, o.token.as_deref())?)?;
    let seed = o.seed.to_string();
    // the simulated car, when there is no real one: its parameters, its noise, its pace
    let sim_car = |noise: u64| {
        let mut a: Vec<std::ffi::OsString> = vec!["--seed".into(), noise.to_string().into()];
        if let Some(p) = &o.params {
            a.extend(["--params".into(), p.clone().into_os_string()]);
        }
        if !o.realtime {
            a.push("--fast".into());
        }
        a
    };
    let car_args = sim_car(o.seed);
    let car_args: Vec<&std::ffi::OsStr> = car_args.iter().map(|a| a.as_os_str()).collect();
    let _car = match o.address {
        Some(_) => None,
        None => Some(start_daemon(&bin, &addr, &car_args)?),
    };
    let host = bin.join("pilco-host");
    let bridge = plugins.join("alphabot_bridge.wasm");
    let mut car = Command::new(&host);
    car.arg("run")
        .arg("--plant")
        .arg(&bridge)
        .arg("--config")
        .arg(&car_cfg)
        .args(["--seed", &seed])
        .arg("--out")
        .arg(out.join("car"));
    if !o.scratch {
        let mut sim = out.join("sim");
        if o.uncalibrated {
            run(Command::new(&host)
                .arg("run")
                .arg("--plant")
                .arg(plugins.join("double_integrator.wasm"))
                .arg("--config")
                .arg(root.join("examples/alphabot-sim.toml"))
                .args(["--seed", &seed])
                .arg("--out")
                .arg(&sim))?;
        } else {
            let cal = out.join("calibration.toml");
            match &o.calibration {
                Some(f) => {
                    std::fs::copy(f, &cal).map_err(|e| {
                        format!("copying {} to {}: {e}", f.display(), cal.display())
                    })?;
                }
                None => {
                    // calibrate the simulated car (its noise seeded apart from the car run's)
                    let mut cmd = Command::new(bin.join("alphabot-daemon"));
                    cmd.args(sim_car(o.seed + 500))
                        .arg("calibrate")
                        .arg("--out")
                        .arg(&cal);
                    run(&mut cmd)?;
                }
            }
            let model_addr = format!("127.0.0.1:{}", free_port()?);
            let model_seed = (o.seed + 1000).to_string();
            let _model = start_daemon(
                &bin,
                &model_addr,
                &[
                    "--fast".as_ref(),
                    "--seed".as_ref(),
                    model_seed.as_ref(),
                    "--params".as_ref(),
                    cal.as_os_str(),
                ],
            )?;
            let sim_cfg = out.join("alphabot-sim.toml");
            write(&sim_cfg, &car_config(&root, &model_addr, None)?)?;
            // several learning runs in the simulation (it is cheap): the car gets the best
            let mut best: Option<(f64, PathBuf)> = None;
            for k in 0..o.sim_runs {
                let dir = out.join(format!("sim-{}", k + 1));
                // the car's model starts from the simulation's data (where the car has none)
                if !o.no_prior {
                    car.arg("--prior-data").arg(&dir);
                }
                let s = (o.seed + 100 * k).to_string();
                run(Command::new(&host)
                    .arg("run")
                    .arg("--plant")
                    .arg(&bridge)
                    .arg("--config")
                    .arg(&sim_cfg)
                    .args(["--episodes", "20", "--seed", &s])
                    .arg("--out")
                    .arg(&dir))?;
                let cost = lowest_cost(&dir)?;
                if best.as_ref().is_none_or(|b| cost < b.0) {
                    best = Some((cost, dir));
                }
            }
            let (cost, dir) = best.ok_or("--sim-runs must be at least 1")?;
            eprintln!(
                "xtask: transferring the best simulation policy: {} (cost {cost:.2})",
                dir.display()
            );
            sim = dir;
        }
        car.arg("--init-policy").arg(&sim);
    }
    let cal = out.join("calibration.toml");
    if o.refit && cal.exists() {
        crate::alphabot_refit::car_with_refit(&mut car, &bin, o.params.as_deref(), &cal, &out)?;
    } else {
        run(&mut car)?;
    }
    eprintln!("xtask: run folders in {}", out.display());
    Ok(())
}
