//! The car daemon fails safe and lets only its learner drive (on loopback, simulated car): a
//! silent client loses the car after the idle timeout, a client that said BYE can reconnect at
//! once, only STEPs feed the watchdog, the emergency stop acts between STEPs, a daemon with a
//! token admits only clients that send it, and the bridge reconnects at `reset` after the
//! daemon went away between episodes.

use alphabot_daemon::{CarParams, Config, spawn_sim};
use pilco_host::bindings::types::{Setting, SettingValue};
use pilco_tests::car::{Client, bridge, one_step_then_status, short_track};
use std::io::BufRead;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

fn daemon(cfg: Config, realtime: bool) -> SocketAddr {
    spawn_sim("127.0.0.1:0", CarParams::default(), cfg, realtime, 5).unwrap()
}

#[test]
fn a_silent_client_loses_the_car_after_the_idle_timeout() {
    let addr = daemon(
        Config {
            idle_timeout: Duration::from_millis(400),
            ..Config::default()
        },
        false,
    );
    let mut a = Client::connect(addr);
    assert!(a.ask("HELLO 1").starts_with("HELLO 1"));
    let mut b = Client::connect(addr);
    assert!(b.ask("HELLO 1").starts_with("ERR busy"), "the car is held");
    std::thread::sleep(Duration::from_millis(700));
    let mut rest = String::new();
    a.r.read_line(&mut rest).unwrap();
    assert!(rest.starts_with("ERR idle"), "{rest}");
    assert!(a.closed());
    let mut c = Client::connect(addr);
    assert!(
        c.ask("HELLO 1").starts_with("HELLO 1"),
        "free after the timeout"
    );
}

#[test]
fn a_client_that_said_bye_can_reconnect_at_once() {
    let addr = daemon(Config::default(), false);
    for k in 0..50 {
        let mut c = Client::connect(addr);
        let hello = c.ask("HELLO 1");
        assert!(hello.starts_with("HELLO 1"), "try {k}: {hello}");
        assert_eq!(c.ask("BYE"), "OK bye", "try {k}");
    }
}

#[test]
fn only_steps_feed_the_watchdog() {
    let addr = daemon(Config::default(), false);
    let mut c = Client::connect(addr);
    for cmd in ["HELLO 1", "RESET 1", "STEP 0 2", "STEP 1 2"] {
        assert!(!c.ask(cmd).starts_with("ERR"), "{cmd}");
    }
    assert!(c.ask("STATUS").contains("motors=running"));
    // STATUS and HELLO every 50 ms for 1 s: the motors must stop two periods after the STEP
    let t0 = Instant::now();
    let mut stopped_at = None;
    while t0.elapsed() < Duration::from_secs(1) {
        let st = c.ask(if stopped_at.is_none() {
            "STATUS"
        } else {
            "HELLO 1"
        });
        if stopped_at.is_none() && st.contains("motors=stopped") {
            stopped_at = Some(t0.elapsed());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let at = stopped_at.expect("the watchdog cut the motors");
    assert!(at < Duration::from_millis(400), "cut after {at:?}");
    let st = c.ask("STATUS");
    assert!(st.contains("watchdog-trips=1"), "{st}");
}

#[test]
fn the_emergency_stop_acts_between_steps() {
    // real time: the car keeps moving after a STEP as a real one does
    let (params, cfg) = short_track();
    let addr = spawn_sim("127.0.0.1:0", params, cfg, true, 5).unwrap();
    let st = one_step_then_status(addr);
    assert!(st.contains("estop=true"), "{st}");
    assert!(
        st.contains("watchdog-trips=0"),
        "the e-stop came first: {st}"
    );
}

fn token_file(token: &str) -> std::path::PathBuf {
    let d = pilco_tests::scratch_dir("token");
    let f = d.join("car.token");
    std::fs::write(&f, format!("{token}\n")).unwrap();
    f
}

#[test]
fn with_a_token_only_clients_that_send_it_may_drive() {
    let token = "car-7f3a9c1e5b2d4f60";
    let addr = daemon(
        Config {
            token: Some(token.into()),
            ..Config::default()
        },
        false,
    );
    let mut c = Client::connect(addr);
    assert!(c.ask("STATUS").starts_with("ERR unauthorized"));
    assert!(c.closed());
    let mut c = Client::connect(addr);
    assert!(c.ask("HELLO 1").starts_with("ERR unauthorized"));
    assert!(c.closed());
    let mut c = Client::connect(addr);
    let wrong = c.ask("HELLO 1 token=car-7f3a9c1e5b2d4f61");
    assert!(wrong.starts_with("ERR unauthorized wrong token"), "{wrong}");
    assert!(c.closed());
    let mut c = Client::connect(addr);
    assert!(
        c.ask(&format!("HELLO 1 token={token}"))
            .starts_with("HELLO 1")
    );
    assert!(c.ask("RESET 2").starts_with("STATE"));
    assert_eq!(c.ask("BYE"), "OK bye");
    // the bridge, with the token read from a file by the host
    let table: toml::Table = toml::from_str(&format!(
        "address = \"{addr}\"\ntoken = {{ file = {:?} }}",
        token_file(token).display().to_string()
    ))
    .unwrap();
    let mut p = bridge(addr, &pilco_host::settings::from_table(&table).unwrap());
    let o = p.reset(1, 0).unwrap();
    assert_eq!(o.state.len(), 2);
    p.step(&[1.0]).unwrap();
    p.stop().unwrap();
}

#[test]
fn the_bridge_frees_the_car_between_episodes_and_reconnects_at_reset() {
    let addr = daemon(Config::default(), false);
    let mut p = bridge(
        addr,
        &[Setting {
            key: "address".into(),
            value: SettingValue::Text(addr.to_string()),
        }],
    );
    p.reset(1, 0).unwrap();
    p.step(&[1.0]).unwrap();
    // mid-episode another client is refused ...
    assert!(Client::connect(addr).ask("HELLO 1").starts_with("ERR busy"));
    p.stop().unwrap();
    // ... between episodes the car is free (the bridge said BYE)
    let mut other = Client::connect(addr);
    assert!(other.ask("HELLO 1").starts_with("HELLO 1"));
    assert_eq!(other.ask("BYE"), "OK bye");
    // and the next episode connects again
    let o = p.reset(1, 1).unwrap();
    assert!(o.state[0].abs() < 0.02);
    p.step(&[1.0]).unwrap();
    p.stop().unwrap();
}
