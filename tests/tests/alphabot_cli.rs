//! The sim-to-real flow through the `pilco-host` and `alphabot-daemon` binaries, on loopback:
//! a policy learned on the double integrator runs on the simulated car and learning continues
//! there; a daemon killed mid-episode leaves the episode saved as aborted, and `resume`
//! finishes the run once the daemon is back.

use pilco_tests::{ROOT, daemon_bin, host_bin, plugin, run_host, scratch_dir};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A daemon subprocess, killed when dropped.
struct Daemon(Child);

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn start_daemon(port: u16, fast: bool) -> Daemon {
    let addr = format!("127.0.0.1:{port}");
    let mut cmd = Command::new(daemon_bin());
    cmd.args(["--listen", &addr])
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    if fast {
        cmd.arg("--fast");
    }
    let d = Daemon(cmd.spawn().expect("starting alphabot-daemon"));
    let t0 = Instant::now();
    while TcpStream::connect(&addr).is_err() {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "daemon not listening on {addr}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    d
}

/// `examples/alphabot.toml` pointed at `port`, with `extra` appended.
fn car_config(dir: &Path, port: u16, extra: &str) -> PathBuf {
    let text = std::fs::read_to_string(Path::new(ROOT).join("examples/alphabot.toml"))
        .unwrap()
        .replace("127.0.0.1:7777", &format!("127.0.0.1:{port}"));
    let p = dir.join("car.toml");
    std::fs::write(&p, format!("{text}\n{extra}")).unwrap();
    p
}

/// `pilco-host run` of one learning episode on the car (the bridge with `cfg`) into `out`.
fn learn_on_car(cfg: &Path, out: &Path, extra: &[&str]) -> (i32, String, String) {
    let plant = plugin("alphabot_bridge");
    let mut args = vec![
        "run",
        "--plant",
        plant.to_str().unwrap(),
        "--config",
        cfg.to_str().unwrap(),
        "--episodes",
        "1",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    run_host(&args)
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(
        &std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display())),
    )
    .unwrap()
}

#[test]
fn a_policy_learned_in_simulation_runs_on_the_car_and_learning_continues_there() {
    let dir = scratch_dir("transfer");
    let sim = dir.join("sim");
    let example = Path::new(ROOT).join("examples/alphabot-sim.toml");
    let (code, out, err) = run_host(&[
        "run",
        "--plant",
        plugin("double_integrator").to_str().unwrap(),
        "--config",
        example.to_str().unwrap(),
        "--episodes",
        "1",
        "--out",
        sim.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}{err}");
    let port = free_port();
    let _d = start_daemon(port, true);
    let cfg = car_config(&dir, port, "");
    let car = dir.join("car");
    let (code, out, err) = learn_on_car(&cfg, &car, &["--init-policy", sim.to_str().unwrap()]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(
        out.contains("starting from the policy of episode 1"),
        "{out}"
    );
    assert!(out.contains("episode   0 transfer"), "{out}");
    // the transferred parameters are the source's learned ones, copied into the run folder
    let init = json(&car.join("init-policy.json"));
    let source = json(&sim.join("episodes/ep-001.json"));
    assert_eq!(init["params"], source["learned"]["policy_params"]);
    assert_eq!(init["episode"], 1);
    let ep0 = json(&car.join("episodes/ep-000.json"));
    assert_eq!(ep0["controller"], "transfer");
    assert_eq!(ep0["controls"].as_array().unwrap().len(), 40);
    // the transferred policy drove forward (it accelerates towards the target)
    assert!(
        ep0["states"][10][0].as_f64().unwrap() > 0.3,
        "{}",
        ep0["states"]
    );
    let ep1 = json(&car.join("episodes/ep-001.json"));
    assert_eq!(ep1["controller"], "policy");
    assert!(ep1["learned"]["gp_points"].as_u64().unwrap() >= 40);
    assert!(
        ep1["truth"].is_array(),
        "the simulated car reports the truth"
    );
    let summary = json(&car.join("summary.json"));
    assert_eq!(summary["complete"], true);
    assert_eq!(summary["target_region"]["measured_on"], "truth");
    // a missing source run, and a source whose parameters do not fit the configured policy,
    // are refused with errors that name them; neither leaves a run behind
    let bridge_run = |cfg: &Path, source: &Path, out: &Path| {
        run_host(&[
            "run",
            "--plant",
            plugin("alphabot_bridge").to_str().unwrap(),
            "--config",
            cfg.to_str().unwrap(),
            "--init-policy",
            source.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let (code, _, err) = bridge_run(&cfg, &dir.join("nowhere"), &dir.join("bad"));
    assert_ne!(code, 0);
    assert!(
        err.contains("init-policy") && err.contains("nowhere"),
        "{err}"
    );
    let small = dir.join("small");
    std::fs::create_dir_all(&small).unwrap();
    let small_cfg = car_config(&small, port, "[policy]\nbasis = 10\n");
    let (code, _, err) = bridge_run(&small_cfg, &sim, &dir.join("bad2"));
    assert_ne!(code, 0);
    assert!(
        err.contains("policy parameters but policy `rbf-policy` as configured takes"),
        "{err}"
    );
    assert!(!dir.join("bad2/run.json").exists());
}

#[test]
fn a_daemon_killed_mid_episode_leaves_an_aborted_episode_and_resume_finishes_the_run() {
    let dir = scratch_dir("killed");
    let port = free_port();
    let cfg = car_config(&dir, port, "");
    let run = dir.join("run");
    let daemon = start_daemon(port, false); // real time: an episode takes 4 s
    let child = Command::new(host_bin())
        .args([
            "run",
            "--plant",
            plugin("alphabot_bridge").to_str().unwrap(),
            "--config",
            cfg.to_str().unwrap(),
            "--episodes",
            "1",
            "--out",
            run.to_str().unwrap(),
        ])
        .env("PILCO_CACHE_DIR", scratch_dir("cache"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // kill the daemon once the episode is under way
    let t0 = Instant::now();
    while !run.join("run.json").exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the run did not start"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(1500));
    drop(daemon);
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_ne!(out.status.code(), Some(0), "{err}");
    assert!(err.contains("episode 0 was aborted after"), "{err}");
    assert!(err.contains("pilco-host resume"), "{err}");
    let aborted = json(&run.join("aborted/ep-000-try-1.json"));
    let step = aborted["aborted"]["step"].as_u64().unwrap();
    assert!(step < 40, "aborted at step {step}");
    assert_eq!(aborted["controls"].as_array().unwrap().len() as u64, step);
    assert!(
        !run.join("episodes/ep-000.json").exists(),
        "an aborted episode is not in the sequence"
    );
    // the car is back: resume completes the run, and the aborted episode stays on disk
    let _d = start_daemon(port, true);
    let (code, out, err) = run_host(&["resume", run.to_str().unwrap()]);
    assert_eq!(code, 0, "{out}{err}");
    let summary = json(&run.join("summary.json"));
    assert_eq!(summary["complete"], true);
    assert_eq!(
        json(&run.join("episodes/ep-000.json"))["controls"]
            .as_array()
            .unwrap()
            .len(),
        40
    );
    assert!(run.join("aborted/ep-000-try-1.json").exists());
}

/// `alphabot-daemon refit` fits the car model to a learning run's episodes on the car and says
/// how far a calibration's simulation was from them: a calibration of this car is close
/// already, one of a weaker car (battery at 70 %) is far off until refitted.
#[test]
fn refit_says_how_far_the_calibrated_simulation_is_from_the_car_episodes() {
    let dir = scratch_dir("refit");
    let port = free_port();
    let _d = start_daemon(port, true);
    let cfg = car_config(&dir, port, "");
    let car = dir.join("car");
    let (code, out, err) = learn_on_car(&cfg, &car, &[]);
    assert_eq!(code, 0, "{out}{err}");
    let daemon = |args: &[&str]| {
        let o = Command::new(daemon_bin()).args(args).output().unwrap();
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        text
    };
    // per episode: (rms x before, rms x after)
    let errors = |table: &str| -> Vec<(f64, f64)> {
        table
            .lines()
            .skip(1)
            .map(|l| {
                let f: Vec<f64> = l.split_whitespace().map(|w| w.parse().unwrap()).collect();
                (f[1], f[3])
            })
            .collect()
    };
    let weak = dir.join("weak.toml");
    std::fs::write(&weak, "battery = 0.7\n").unwrap();
    let mut worst = Vec::new();
    for (name, params) in [("same", None), ("weak", Some(&weak))] {
        let cal = dir.join(format!("{name}-cal.toml"));
        let mut args = vec!["--fast"];
        if let Some(p) = params {
            args.extend(["--params", p.to_str().unwrap()]);
        }
        args.extend(["calibrate", "--out", cal.to_str().unwrap()]);
        daemon(&args);
        let refitted = dir.join(format!("{name}-refit.toml"));
        let table = daemon(&[
            "refit",
            "--calibration",
            cal.to_str().unwrap(),
            "--run",
            car.to_str().unwrap(),
            "--out",
            refitted.to_str().unwrap(),
        ]);
        let e = errors(&table);
        assert_eq!(e.len(), 2, "episodes 0 and 1: {table}");
        for &(before, after) in &e {
            assert!(after < 0.05 && after <= before + 0.005, "{name}: {table}");
        }
        worst.push(e.iter().map(|x| x.0).fold(0.0, f64::max));
        // the refitted car runs as a daemon's --params
        daemon(&["--params", refitted.to_str().unwrap(), "optimum"]);
    }
    assert!(
        worst[0] < 0.05,
        "this car's calibration is close: {worst:?}"
    );
    assert!(
        worst[1] > 2.0 * worst[0],
        "a weaker car's is far off: {worst:?}"
    );
}
