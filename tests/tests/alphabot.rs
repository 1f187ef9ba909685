//! The AlphaBot bridge plugin against the car daemon's simulated backend on loopback: a full
//! episode through the sandbox, a connection the sandbox does not grant, a daemon that stalls
//! or drops the connection mid-episode, and the daemon's watchdog.

use alphabot_daemon::{CarParams, Config, spawn_sim};
use pilco_host::bindings::types::{PluginError, Setting, SettingValue};
use pilco_host::plugin::{Cause, PlantPlugin, Sandbox};
use pilco_tests::{plugin, runtime};
use std::io::{BufRead, BufReader, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

fn daemon(cfg: Config) -> SocketAddr {
    spawn_sim("127.0.0.1:0", CarParams::default(), cfg, false, 3).unwrap()
}

fn bridge(addr: SocketAddr, granted: &[SocketAddr], timeout_ms: i64) -> PlantPlugin {
    let rt = runtime();
    let sb = Sandbox {
        network: granted.to_vec(),
        timeout: Duration::from_secs(20),
        ..Sandbox::default()
    };
    let mut p = PlantPlugin::new(&rt, &rt.load(&plugin("alphabot_bridge")).unwrap(), sb).unwrap();
    p.configure(&[
        Setting {
            key: "address".into(),
            value: SettingValue::Text(addr.to_string()),
        },
        Setting {
            key: "timeout-ms".into(),
            value: SettingValue::Integer(timeout_ms),
        },
    ])
    .unwrap();
    p
}

fn io_error(e: pilco_host::plugin::CallError) -> String {
    match e.cause {
        Cause::Guest(PluginError::Io(m)) => m,
        other => panic!("expected an io error, got {other:?}"),
    }
}

#[test]
fn an_episode_through_the_sandbox() {
    let addr = daemon(Config::default());
    let mut p = bridge(addr, &[addr], 2000);
    let o = p.reset(1, 0).unwrap();
    assert_eq!(o.state.len(), 2);
    assert!(
        o.state[0].abs() < 0.02 && o.state[1].abs() < 1e-9,
        "{:?}",
        o.state
    );
    let mut last = o;
    for k in 0..15 {
        last = p.step(&[if k < 8 { 2.0 } else { -2.0 }]).unwrap();
        assert!((last.time - 0.1 * (k + 1) as f64).abs() < 1e-9);
        let truth = last
            .truth
            .as_ref()
            .expect("the simulated car reports the truth");
        assert!(
            (truth[0] - last.state[0]).abs() < 0.1,
            "estimate {:?} vs truth {truth:?}",
            last.state
        );
    }
    assert!(last.state[0] > 0.3, "the car moved: {:?}", last.state);
    p.stop().unwrap();
    // A second episode starts at the start again (the car returned), and the same seed
    // reproduces the same noise.
    let a = p.reset(9, 1).unwrap();
    assert!(a.state[0].abs() < 0.02);
    let s1: Vec<Vec<f64>> = (0..5).map(|_| p.step(&[1.0]).unwrap().state).collect();
    let _ = p.reset(9, 1).unwrap();
    let s2: Vec<Vec<f64>> = (0..5).map(|_| p.step(&[1.0]).unwrap().state).collect();
    assert_eq!(s1, s2);
}

#[test]
fn the_sandbox_refuses_addresses_it_did_not_grant() {
    let addr = daemon(Config::default());
    let other: SocketAddr = "127.0.0.1:9".parse().unwrap();
    let mut p = bridge(addr, &[other], 2000);
    let m = io_error(p.reset(1, 0).unwrap_err());
    assert!(
        m.contains("cannot connect to the car daemon") && m.contains(&addr.to_string()),
        "{m}"
    );
    assert!(
        m.to_lowercase().contains("permission")
            || m.to_lowercase().contains("denied")
            || m.contains("not permitted"),
        "{m}"
    );
    let mut none = bridge(addr, &[], 2000);
    let m = io_error(none.reset(1, 0).unwrap_err());
    assert!(m.contains("cannot connect"), "{m}");
}

#[test]
fn a_stalled_daemon_times_out_and_a_dropped_connection_is_reported() {
    let stall = daemon(Config {
        stall_after: Some(3),
        ..Config::default()
    });
    let mut p = bridge(stall, &[stall], 400);
    p.reset(1, 0).unwrap();
    for _ in 0..3 {
        p.step(&[1.0]).unwrap();
    }
    let t0 = std::time::Instant::now();
    let m = io_error(p.step(&[1.0]).unwrap_err());
    assert!(
        m.contains("no reply within 400 ms") && m.contains("step 3"),
        "{m}"
    );
    assert!(
        t0.elapsed() < Duration::from_secs(5),
        "took {:?}",
        t0.elapsed()
    );
    let drop = daemon(Config {
        drop_after: Some(2),
        ..Config::default()
    });
    let mut p = bridge(drop, &[drop], 2000);
    p.reset(1, 0).unwrap();
    p.step(&[1.0]).unwrap();
    p.step(&[1.0]).unwrap();
    let m = io_error(p.step(&[1.0]).unwrap_err());
    assert!(
        m.contains("closed the connection") && m.contains("step 2"),
        "{m}"
    );
}

fn line(r: &mut BufReader<TcpStream>) -> String {
    let mut s = String::new();
    r.read_line(&mut s).unwrap();
    s.trim_end().to_string()
}

#[test]
fn the_watchdog_stops_the_motors_when_commands_stop() {
    let addr = daemon(Config::default());
    let mut s = TcpStream::connect(addr).unwrap();
    let mut r = BufReader::new(s.try_clone().unwrap());
    for cmd in ["HELLO 1", "RESET 1", "STEP 0 2", "STEP 1 2"] {
        writeln!(s, "{cmd}").unwrap();
        let reply = line(&mut r);
        assert!(!reply.starts_with("ERR"), "{cmd}: {reply}");
    }
    writeln!(s, "STATUS").unwrap();
    let st = line(&mut r);
    assert!(
        st.contains("motors=running") && st.contains("watchdog-trips=0"),
        "{st}"
    );
    std::thread::sleep(Duration::from_millis(350)); // > two control periods
    writeln!(s, "STATUS").unwrap();
    let st = line(&mut r);
    assert!(
        st.contains("motors=stopped")
            && st.contains("duty=0.0000")
            && st.contains("watchdog-trips=1"),
        "{st}"
    );
}

#[test]
fn the_daemon_answers_malformed_oversized_and_out_of_order_messages() {
    let addr = daemon(Config::default());
    // before HELLO: the error, then the daemon closes the connection
    for (cmd, want) in [
        ("STEP 0 1", "ERR out-of-order send HELLO 1 first; closing"),
        ("HELLO 2", "ERR version"),
    ] {
        let mut s = TcpStream::connect(addr).unwrap();
        let mut r = BufReader::new(s.try_clone().unwrap());
        writeln!(s, "{cmd}").unwrap();
        let reply = line(&mut r);
        assert!(reply.starts_with(want), "{cmd}: {reply}");
        let mut rest = String::new();
        assert_eq!(r.read_line(&mut rest).unwrap_or(0), 0, "{cmd}: still open");
    }
    let mut s = TcpStream::connect(addr).unwrap();
    let mut r = BufReader::new(s.try_clone().unwrap());
    for (cmd, want) in [
        ("HELLO 1", "HELLO 1 dt=0.1 u-min=-2 u-max=2"),
        ("STEP 0 1", "ERR out-of-order RESET first"),
        ("FLY 3", "ERR unknown-command"),
        ("STEP x", "ERR bad-request"),
        ("RESET 4", "STATE seq=0"),
        ("STEP 5 1", "ERR out-of-order expected STEP 0"),
        ("STEP 0 nan", "ERR bad-request"),
        ("STEP 0 1.5", "STATE seq=1"),
    ] {
        writeln!(s, "{cmd}").unwrap();
        let reply = line(&mut r);
        assert!(reply.starts_with(want), "{cmd}: {reply}");
    }
    // A line over the limit: ERR too-long, then the daemon closes the connection.
    writeln!(s, "{}", "A".repeat(1000)).unwrap();
    assert!(line(&mut r).starts_with("ERR too-long"));
    let mut rest = String::new();
    assert_eq!(
        r.read_line(&mut rest).unwrap_or(0),
        0,
        "connection should be closed"
    );
    // The daemon still serves the next client.
    let mut s2 = TcpStream::connect(addr).unwrap();
    let mut r2 = BufReader::new(s2.try_clone().unwrap());
    writeln!(s2, "HELLO 1").unwrap();
    assert!(line(&mut r2).starts_with("HELLO 1"));
}

#[test]
fn the_emergency_stop_halts_the_plant_and_stops_the_car_before_the_wall() {
    let addr = daemon(Config::default());
    let mut p = bridge(addr, &[addr], 2000);
    let o = p.reset(1, 0).unwrap();
    assert!(!o.halted);
    // full speed ahead until the daemon's emergency stop cuts the motors
    let mut first = None;
    let mut obs = Vec::new();
    for k in 0..40 {
        let o = p.step(&[2.0]).unwrap();
        if o.halted && first.is_none() {
            first = Some(k);
        }
        if first.is_some() {
            assert!(
                o.halted,
                "halted stays true until the next reset (step {k})"
            );
        }
        obs.push(o);
    }
    let first = first.expect("the car reached the emergency-stop distance");
    let p_default = CarParams::default();
    let wall = p_default.start; // the wall is this far from the start
    let last = obs.last().unwrap().truth.clone().unwrap();
    assert!(
        last[0] < wall && last[1].abs() < 1e-6,
        "the car stopped short of the wall at rest: {last:?} (halted from step {first})"
    );
    // the controls no longer act: it stays put under full throttle
    let x_then = obs[(first + 10).min(obs.len() - 1)].truth.clone().unwrap()[0];
    assert!((last[0] - x_then).abs() < 1e-3, "{x_then} vs {}", last[0]);
    p.stop().unwrap();
    let o = p.reset(1, 1).unwrap();
    assert!(!o.halted && o.state[0].abs() < 0.02, "{o:?}");
}
