//! The `alphabot-daemon` binary refuses bad parameters and unsafe listening addresses before
//! it starts, an internal error stops the motors and ends it with a non-zero exit code, and
//! the bridge reconnects at `reset` to a daemon restarted between episodes.

use pilco_host::bindings::types::{Setting, SettingValue};
use pilco_host::plugin::{PlantPlugin, Sandbox};
use pilco_tests::{daemon_bin, plugin, runtime, scratch_dir};
use std::io::{BufRead, BufReader, Write};
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Run the daemon with `args` expecting it to exit at once; (code, stderr).
fn refused(args: &[&str]) -> (i32, String) {
    let mut child = Command::new(daemon_bin())
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut err = String::new();
            std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
            return (status.code().unwrap_or(-1), err);
        }
        if t0.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            panic!("alphabot-daemon {args:?} kept running");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn bad_parameters_and_unsafe_addresses_are_refused_with_the_reason() {
    let dir = scratch_dir("daemon-params");
    let cases: [(&str, &str); 4] = [
        ("drift = nan", "drift must be in [0, 10], got NaN"),
        ("viscous = inf", "viscous must be in [0, 100], got inf"),
        ("mass = -1.0", "mass must be in (0, 100], got -1"),
        ("start = 0.4\ntarget = 0.5", "need start > target > e-stop"),
    ];
    for (i, (text, want)) in cases.iter().enumerate() {
        let f = dir.join(format!("p{i}.toml"));
        std::fs::write(&f, text).unwrap();
        let (code, err) = refused(&["--params", f.to_str().unwrap(), "--listen", "127.0.0.1:0"]);
        assert_eq!(code, 1, "{text}: {err}");
        assert!(err.contains(want), "{text}: {err}");
    }
    for (args, want) in [
        (vec!["--dt", "inf"], "--dt must be in [0.01, 1] s, got inf"),
        (vec!["--dt", "0"], "--dt must be in [0.01, 1] s, got 0"),
        (
            vec!["--idle-timeout-ms", "0"],
            "--idle-timeout-ms must be in",
        ),
        (vec!["--listen", "0.0.0.0:0"], "name the one interface"),
        (vec!["--listen", "192.0.2.7:7777"], "give --token-file"),
        (
            vec!["--backend", "gpio-sim", "--fast"],
            "the gpio-sim backend runs in real time",
        ),
        (
            vec!["--backend", "lego"],
            "unknown backend `lego` (sim, gpio-sim",
        ),
    ] {
        let (code, err) = refused(&args);
        assert_eq!(code, 1, "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
    let short = dir.join("short.token");
    std::fs::write(&short, "abc").unwrap();
    let (code, err) = refused(&[
        "--listen",
        "127.0.0.1:0",
        "--token-file",
        short.to_str().unwrap(),
    ]);
    assert_eq!(code, 1);
    assert!(err.contains("16 to 128 printable"), "{err}");
}

struct Daemon(Child);

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn start(port: u16, extra: &[&str]) -> Daemon {
    let addr = format!("127.0.0.1:{port}");
    let d = Daemon(
        Command::new(daemon_bin())
            .args(["--listen", &addr, "--fast"])
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let t0 = Instant::now();
    // wait until it listens (a probe that says BYE at once leaves the car free)
    loop {
        if let Ok(mut s) = TcpStream::connect(&addr) {
            let _ = writeln!(s, "BYE");
            let mut l = String::new();
            let _ = BufReader::new(s).read_line(&mut l);
            if l.starts_with("OK bye") {
                break;
            }
        }
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "daemon not up on {addr}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    d
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

#[test]
fn an_internal_error_stops_the_motors_and_ends_the_daemon() {
    let port = free_port();
    let mut d = start(port, &["--panic-after", "3"]);
    let s = TcpStream::connect(("127.0.0.1", port)).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let mut w = s.try_clone().unwrap();
    let mut r = BufReader::new(s);
    let mut ask = |cmd: &str| {
        let _ = writeln!(w, "{cmd}");
        let mut l = String::new();
        let _ = r.read_line(&mut l);
        l
    };
    for cmd in ["HELLO 1", "RESET 1", "STEP 0 2", "STEP 1 2", "STEP 2 2"] {
        assert!(ask(cmd).starts_with(if cmd.starts_with("HELLO") {
            "HELLO"
        } else {
            "STATE"
        }));
    }
    assert_eq!(ask("STEP 3 2"), "", "no reply: the daemon is gone");
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = d.0.try_wait().unwrap() {
            break s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "the daemon kept running"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(status.code(), Some(70));
    let mut err = String::new();
    std::io::Read::read_to_string(d.0.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(
        err.contains("internal error") && err.contains("motors stopped"),
        "{err}"
    );
}

#[test]
fn the_bridge_reconnects_to_a_daemon_restarted_between_episodes() {
    let port = free_port();
    let addr: std::net::SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
    let rt = runtime();
    let sb = Sandbox {
        network: vec![addr],
        ..Sandbox::default()
    };
    let mut p = PlantPlugin::new(&rt, &rt.load(&plugin("alphabot_bridge")).unwrap(), sb).unwrap();
    p.configure(&[Setting {
        key: "address".into(),
        value: SettingValue::Text(addr.to_string()),
    }])
    .unwrap();
    let d = start(port, &[]);
    p.reset(1, 0).unwrap();
    p.step(&[1.0]).unwrap();
    p.stop().unwrap();
    drop(d); // the daemon dies between episodes ...
    let _d = start(port, &[]); // ... and comes back
    let o = p.reset(1, 1).expect("the bridge reconnects at reset");
    assert!(o.state[0].abs() < 0.02);
    p.step(&[1.0]).unwrap();
    p.stop().unwrap();
}

/// Run the daemon to completion with `args`; (code, stdout, stderr).
fn finish(args: &[&str]) -> (i32, String, String) {
    let o = Command::new(daemon_bin()).args(args).output().unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// `calibrate` measures a car (here through the gpio backend on the simulated pins, in real
/// time: every period, ping and return drive pins) and writes a file that `--params` takes;
/// `optimum` gives the calibrated car's best run, close to the car's own.
#[test]
fn calibrate_through_the_pins_writes_a_file_the_daemon_runs_as_its_car() {
    let dir = scratch_dir("calibrate-cli");
    let car = dir.join("car.toml");
    std::fs::write(&car, "mass = 0.7\ndead-zone = 0.2\nbattery = 0.9\n").unwrap();
    let out = dir.join("calibration.toml");
    let (c, _, err) = finish(&[
        "--backend",
        "gpio-sim",
        "--params",
        car.to_str().unwrap(),
        "calibrate",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(c, 0, "{err}");
    assert!(err.contains("run 8: duty 1.00 then brake"), "{err}");
    let cal: toml::Table = toml::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let dz = cal["car"]["dead-zone"].as_float().unwrap();
    assert!((dz - 0.2).abs() < 0.03, "dead zone {dz}");
    let top = cal["measured"]["top-speed"].as_float().unwrap();
    let true_top = 8.3 * 0.9 / 10.05;
    // the daemon's report (its runs and the fit) in the message: this check failed once in
    // CI (0.812 against 0.743) and passed in every rerun, cause not yet found
    assert!(
        (top - true_top).abs() < 0.08 * true_top,
        "top speed {top} vs {true_top}; the daemon said:\n{err}"
    );
    assert!(cal["estimates"]["brake"]["sd"].as_float().unwrap() > 0.0);
    let best = |p: &std::path::Path| {
        let (c, o, e) = finish(&["--params", p.to_str().unwrap(), "optimum"]);
        assert_eq!(c, 0, "{e}");
        o.split(": ")
            .nth(1)
            .unwrap()
            .trim_end_matches(" s\n")
            .parse::<f64>()
            .unwrap()
    };
    let (bc, bt) = (best(&out), best(&car));
    assert!(
        (bc - bt).abs() <= 0.15,
        "best run: calibrated {bc} s, car {bt} s"
    );
    // the calibration runs as a simulated daemon's car
    let port = free_port();
    let _d = start(port, &["--params", out.to_str().unwrap()]);
    let s = TcpStream::connect(("127.0.0.1", port)).unwrap();
    let mut w = s.try_clone().unwrap();
    let mut r = BufReader::new(s);
    writeln!(w, "HELLO 1").unwrap();
    let mut l = String::new();
    r.read_line(&mut l).unwrap();
    assert!(l.starts_with("HELLO 1"), "{l}");
}

fn mkfifo(p: &std::path::Path) {
    let s = Command::new("mkfifo").arg(p).status().unwrap();
    assert!(s.success());
}

/// Files the daemon reads must be regular and small: a FIFO or a device is refused at once
/// (never waited on, never read without end), an IPv4-mapped "every interface" address is
/// refused like 0.0.0.0, `calibrate --out` is checked before the car moves, and `refit` takes
/// only a run on the car.
#[test]
fn inputs_that_would_hang_or_mislead_the_daemon_are_refused_at_once() {
    let dir = scratch_dir("daemon-inputs");
    let fifo = dir.join("token.fifo");
    mkfifo(&fifo);
    for args in [
        vec![
            "--listen",
            "127.0.0.1:0",
            "--token-file",
            fifo.to_str().unwrap(),
        ],
        vec![
            "--params",
            fifo.to_str().unwrap(),
            "--listen",
            "127.0.0.1:0",
        ],
        vec!["--params", "/dev/zero", "--listen", "127.0.0.1:0"],
    ] {
        let t0 = Instant::now();
        let (code, err) = refused(&args);
        assert_eq!(code, 1, "{args:?}: {err}");
        assert!(err.contains("not a regular file"), "{args:?}: {err}");
        assert!(t0.elapsed() < Duration::from_secs(3), "{args:?}");
    }
    let (code, err) = refused(&["--listen", "[::ffff:0.0.0.0]:0"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("name the one interface"), "{err}");
    // the gpio-sim calibration takes about a minute of real time: refused before it starts
    let t0 = Instant::now();
    let (code, err) = refused(&[
        "--backend",
        "gpio-sim",
        "calibrate",
        "--out",
        dir.join("no/such/folder/cal.toml").to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("calibrate --out") && err.contains("does not exist"),
        "{err}"
    );
    assert!(t0.elapsed() < Duration::from_secs(3));
    let (code, err) = refused(&[
        "--backend",
        "gpio-sim",
        "calibrate",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("not a regular file"), "{err}");
    // refit: a calibration that is a FIFO, a run that is not a car's
    let run_of = |name: &str, plant: &str| {
        let run = dir.join(name);
        std::fs::create_dir_all(run.join("episodes")).unwrap();
        std::fs::write(
            run.join("run.json"),
            format!(r#"{{"plant": {{"name": "{plant}"}}}}"#),
        )
        .unwrap();
        run
    };
    let (car_run, di_run) = (
        run_of("car-run", "alphabot-bridge"),
        run_of("di-run", "double-integrator"),
    );
    let cal = dir.join("cal.toml");
    std::fs::write(&cal, "").unwrap();
    let out = dir.join("refit.toml");
    for (c, run, want) in [
        (&fifo, &car_run, "not a regular file"),
        (
            &cal,
            &di_run,
            "its plant is `double-integrator`, not the car",
        ),
    ] {
        let (code, err) = refused(&[
            "refit",
            "--calibration",
            c.to_str().unwrap(),
            "--run",
            run.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 1, "{err}");
        assert!(err.contains(want), "{err}");
    }
}
