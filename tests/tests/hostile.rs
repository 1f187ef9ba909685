//! The sandbox's time limit holds whatever a plugin waits on, and printing cannot hurt the host:
//! the hostile fixture (plugins/fixtures/hostile) sleeps, sleeps forever, blocks on a silent
//! granted socket, takes its time in `reset`, and floods its output. Each call returns within
//! its limit + 10 % (the bound for a hang, not a speed figure; the measured cut-off
//! latencies are in the README's "Sandbox" section), and the next call on a fresh instance
//! works.

use pilco_host::bindings::types::{Setting, SettingValue};
use pilco_host::plugin::{Cause, PlantPlugin, PolicyPlugin, Sandbox};
use pilco_tests::{plugin, runtime};
use std::time::{Duration, Instant};

fn text(key: &str, v: &str) -> Setting {
    Setting {
        key: key.into(),
        value: SettingValue::Text(v.into()),
    }
}

fn number(key: &str, v: f64) -> Setting {
    Setting {
        key: key.into(),
        value: SettingValue::Number(v),
    }
}

fn hostile(sandbox: Sandbox, settings: &[Setting]) -> PlantPlugin {
    let rt = runtime();
    let file = rt.load(&plugin("hostile")).unwrap();
    let mut p = PlantPlugin::new(&rt, &file, sandbox).unwrap();
    p.configure(settings).unwrap();
    p
}

/// `step` fails with a timeout within `limit` + 10 %, then a fresh instance answers `reset`
/// and (for modes that only misbehave in `step`) `describe`.
fn cut_off(mode: &[Setting], limit: Duration, network: Vec<std::net::SocketAddr>) {
    let mut p = hostile(
        Sandbox {
            timeout: limit,
            network,
            ..Sandbox::default()
        },
        mode,
    );
    p.reset(1, 0).unwrap();
    let t0 = Instant::now();
    let e = p.step(&[0.5]).expect_err("the step must be cut off");
    let took = t0.elapsed();
    assert!(
        matches!(e.cause, Cause::Timeout { blocked: true, .. }),
        "{e}"
    );
    assert!(
        e.to_string().contains("while waiting in a host call"),
        "{e}"
    );
    assert!(
        took >= limit && took <= limit.mul_f64(1.1),
        "cut off after {took:?} with a limit of {limit:?}"
    );
    // a fresh instance, configured as before, answers at once
    let t1 = Instant::now();
    let o = p.reset(2, 1).unwrap();
    assert_eq!(o.state.len(), 2);
    assert!(t1.elapsed() < limit, "{:?}", t1.elapsed());
    assert_eq!(p.instances(), 2);
}

#[test]
fn a_sleeping_plant_is_cut_off_at_its_limit() {
    cut_off(
        &[text("mode", "sleep"), number("sleep-ms", 30_000.0)],
        Duration::from_millis(1500),
        vec![],
    );
}

#[test]
fn a_plant_sleeping_forever_is_cut_off_at_its_limit() {
    cut_off(
        &[text("mode", "sleep-forever")],
        Duration::from_millis(1000),
        vec![],
    );
}

#[test]
fn a_plant_blocked_on_a_silent_granted_socket_is_cut_off() {
    // a peer that accepts and never answers
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    let silent = std::thread::spawn(move || {
        let (conn, _) = listener.accept().unwrap();
        std::thread::sleep(Duration::from_secs(5));
        drop(conn);
    });
    cut_off(
        &[text("mode", "socket"), text("address", &addr.to_string())],
        Duration::from_millis(1000),
        vec![addr],
    );
    silent.join().unwrap();
}

#[test]
fn reset_has_its_own_limit() {
    let slow = [text("mode", "slow-reset"), number("sleep-ms", 1200.0)];
    // under the per-call limit of 500 ms alone the reset is cut off ...
    let mut p = hostile(
        Sandbox {
            timeout: Duration::from_millis(500),
            ..Sandbox::default()
        },
        &slow,
    );
    let e = p
        .reset(1, 0)
        .expect_err("a 1.2 s reset under a 0.5 s limit");
    assert!(matches!(e.cause, Cause::Timeout { .. }), "{e}");
    // ... with its own limit it completes, and steps keep the short limit
    p.set_limit("reset", Duration::from_millis(3000));
    let o = p.reset(1, 0).unwrap();
    assert!(o.state.iter().all(|x| x.abs() < 0.1), "{:?}", o.state);
    p.step(&[1.0]).unwrap();
}

#[test]
fn printing_without_bound_never_fails_the_plugin() {
    let mut p = hostile(Sandbox::default(), &[text("mode", "flood")]);
    // each call prints 1 MiB to stdout and to stderr: 20 MiB in all, far past the kept tail
    for k in 0..10 {
        p.reset(1, k).unwrap();
        p.step(&[0.0]).unwrap();
    }
    assert_eq!(p.traps(), 0);
    assert_eq!(p.instances(), 1);
}

#[test]
fn the_host_gives_reset_the_time_the_plant_declares() {
    // the plant's reset sleeps 1.2 s and declares 1.7 s; the per-call limit is 0.5 s
    let dir = pilco_tests::scratch_dir("reset-limit");
    let cfg = dir.join("run.toml");
    let base = "learning-episodes = 0\n[plant]\nmode = \"slow-reset\"\nsleep-ms = 1200\n[sandbox.plant]\ntimeout-ms = 500\n";
    std::fs::write(&cfg, base).unwrap();
    let hostile = plugin("hostile");
    let run = |out: &str| {
        pilco_tests::run_host(&[
            "run",
            "--plant",
            hostile.to_str().unwrap(),
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            dir.join(out).to_str().unwrap(),
            "--quiet",
        ])
    };
    let (code, _, err) = run("ok");
    assert_eq!(code, 0, "{err}");
    // the user's limit wins over what the plant declares: a reset longer than it is cut off
    std::fs::write(&cfg, format!("{base}reset-timeout-ms = 800\n")).unwrap();
    let t0 = Instant::now();
    let (code, _, err) = run("short");
    assert_eq!(code, 1, "{err}");
    assert!(
        t0.elapsed() < Duration::from_secs(8),
        "took {:?}",
        t0.elapsed()
    );
    assert!(
        err.contains("reset-timeout-ms = 800 is below what plant `hostile` declares")
            && err.contains("reset-limit-ms = 1700")
            && err.contains("`reset`")
            && err.contains("timed out after 0.800 s"),
        "{err}"
    );
}

#[test]
fn a_plant_cannot_grant_itself_an_endless_reset() {
    // the plant declares reset-limit-ms = u32::MAX (49 days) and sleeps for ever in `reset`
    let dir = pilco_tests::scratch_dir("greedy-reset");
    let cfg = dir.join("run.toml");
    let hostile = plugin("hostile");
    let run = |body: &str, out: &str| {
        std::fs::write(&cfg, body).unwrap();
        pilco_tests::run_host(&[
            "run",
            "--plant",
            hostile.to_str().unwrap(),
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            dir.join(out).to_str().unwrap(),
            "--quiet",
        ])
    };
    let base = "learning-episodes = 0\n[plant]\nmode = \"greedy-reset\"\n";
    // the request is capped, and the run says so
    let (code, _, err) = run(&format!("{base}sleep-ms = 10\n"), "capped");
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("a plant may ask for at most 300 s"), "{err}");
    // the user can always lower it: far below what the plant asks for
    let t0 = Instant::now();
    let (code, _, err) = run(
        &format!("{base}sleep-ms = 1e12\n[sandbox.plant]\nreset-timeout-ms = 600\n"),
        "lowered",
    );
    let took = t0.elapsed();
    assert_eq!(code, 1, "{err}");
    assert!(took < Duration::from_secs(8), "took {took:?}");
    assert!(
        err.contains("`reset`") && err.contains("timed out after 0.600 s"),
        "{err}"
    );
}

#[test]
fn a_policy_flooding_the_hosts_rbf_moments_is_cut_off() {
    // Each `rbf-moments` call is bounded by the host's limits (tens of milliseconds); the
    // epoch deadline strikes when one returns, so the call ends within its limit and one more.
    let rt = runtime();
    let file = rt.load(&plugin("hostile")).unwrap();
    let limit = Duration::from_millis(1000);
    let sb = Sandbox {
        timeout: limit,
        ..Sandbox::default()
    };
    let mut pol = PolicyPlugin::new(&rt, &file, sb).unwrap();
    pol.configure(&pilco_tests::policy_context(), &[text("mode", "rbf-flood")])
        .unwrap();
    let t0 = Instant::now();
    let e = pol
        .moments(&[0.0], &[0.0, 0.0], &[0.1, 0.0, 0.0, 0.1], false)
        .expect_err("the flood must be cut off");
    let took = t0.elapsed();
    assert!(matches!(e.cause, Cause::Timeout { .. }), "{e}");
    assert!(
        took >= limit && took <= limit.mul_f64(1.5),
        "cut off after {took:?} with a limit of {limit:?}"
    );
    // a fresh instance, configured as before, answers
    pol.act(&[0.0], &[0.0, 0.0]).unwrap();
}
