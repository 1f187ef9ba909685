//! The car daemon authenticates before it gives the car: a connection must send a valid
//! `HELLO` (with the token, when the daemon has one) within a short deadline; anything else
//! gets its `ERR` and the connection is closed, and only then does a client take the car.
//! Idle means no complete line: bytes trickled without a newline hold neither a handshake nor
//! the car. (On loopback, simulated car.)

use alphabot_daemon::{CarParams, Config, spawn_sim};
use pilco_tests::car::Client;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

const TOKEN: &str = "car-7f3a9c1e5b2d4f60";

fn daemon(token: bool, idle_ms: u64, hello_ms: u64) -> SocketAddr {
    let cfg = Config {
        token: token.then(|| TOKEN.to_string()),
        idle_timeout: Duration::from_millis(idle_ms),
        hello_timeout: Duration::from_millis(hello_ms),
        ..Config::default()
    };
    spawn_sim("127.0.0.1:0", CarParams::default(), cfg, false, 5).unwrap()
}

fn hello() -> String {
    format!("HELLO 1 token={TOKEN}")
}

#[test]
fn anything_but_a_valid_hello_ends_the_connection() {
    let addr = daemon(true, 5000, 2000);
    for (line, code) in [
        ("HELLO 1 token=short", "ERR unauthorized"),
        ("HELLO 1 token=car-7f3a9c1e5b2d4f61", "ERR unauthorized"),
        ("HELLO", "ERR unauthorized"),
        ("\u{7f}garbage", "ERR unauthorized"),
        ("RESET 1", "ERR unauthorized"),
        ("STATUS", "ERR unauthorized"),
        ("HELLO 2 token=car-7f3a9c1e5b2d4f60", "ERR version"),
    ] {
        let mut c = Client::connect(addr);
        let r = c.ask(line);
        assert!(r.starts_with(code), "{line}: {r}");
        assert!(r.ends_with("closing"), "{line}: {r}");
        assert!(c.closed(), "{line}: the connection stays open");
    }
    // and the car was never taken: a client with the token gets it at once
    let mut c = Client::connect(addr);
    assert!(c.ask(&hello()).starts_with("HELLO 1"));
    assert_eq!(c.ask("BYE"), "OK bye");
}

#[test]
fn without_a_token_a_bad_first_line_closes_too_and_status_is_answered() {
    let addr = daemon(false, 5000, 2000);
    let mut c = Client::connect(addr);
    assert!(c.ask("STATUS").starts_with("STATUS"), "status before HELLO");
    assert!(c.ask("STEP 0 1").starts_with("ERR out-of-order"));
    assert!(c.closed());
    let mut c = Client::connect(addr);
    assert!(c.ask("FLY 1").starts_with("ERR unknown-command"));
    assert!(c.closed());
}

#[test]
fn a_connection_that_does_not_authenticate_in_time_is_closed_without_the_car() {
    let addr = daemon(true, 5000, 400);
    // an attacker trickles one byte every 100 ms and never finishes a line
    let mut a = TcpStream::connect(addr).unwrap();
    a.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    // meanwhile the client with the token gets the car at once
    let mut c = Client::connect(addr);
    assert!(c.ask(&hello()).starts_with("HELLO 1"), "the car is free");
    let t0 = Instant::now();
    let mut closed_after = None;
    for _ in 0..30 {
        if a.write_all(b"H").is_err() {
            closed_after = Some(t0.elapsed());
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let mut rest = String::new();
    let _ = a.read_to_string(&mut rest);
    assert!(
        rest.starts_with("ERR idle no HELLO within 0.4 s"),
        "{rest:?}"
    );
    if let Some(t) = closed_after {
        assert!(t < Duration::from_millis(1500), "closed after {t:?}");
    }
    assert!(
        c.ask("RESET 1").starts_with("STATE"),
        "the client kept the car"
    );
    assert_eq!(c.ask("BYE"), "OK bye");
}

#[test]
fn idle_means_no_complete_line() {
    let addr = daemon(true, 400, 2000);
    let mut c = Client::connect(addr);
    assert!(c.ask(&hello()).starts_with("HELLO 1"));
    let t0 = Instant::now();
    // one byte every 150 ms (far more often than the 400 ms idle timeout), never a newline
    for _ in 0..20 {
        if c.s.write_all(b"S").is_err() {
            break;
        }
        std::thread::sleep(Duration::from_millis(150));
        if t0.elapsed() > Duration::from_millis(1500) {
            break;
        }
    }
    let mut rest = String::new();
    let _ = c.r.read_to_string(&mut rest);
    assert!(rest.starts_with("ERR idle"), "{rest:?}");
    // the car is free for the next client
    let mut d = Client::connect(addr);
    assert!(d.ask(&hello()).starts_with("HELLO 1"));
}

#[test]
fn many_waiting_connections_do_not_keep_the_car_from_its_client() {
    let addr = daemon(true, 5000, 1500);
    // 12 connections that never say anything
    let idle: Vec<TcpStream> = (0..12).map(|_| TcpStream::connect(addr).unwrap()).collect();
    for k in 0..12 {
        let mut c = Client::connect(addr);
        let r = c.ask(&hello());
        assert!(r.starts_with("HELLO 1"), "try {k}: {r}");
        assert_eq!(c.ask("BYE"), "OK bye", "try {k}");
    }
    drop(idle);
}
