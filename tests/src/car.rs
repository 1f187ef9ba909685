//! Talking to the car daemon in tests: a line client for the raw protocol, and the bridge
//! plugin set up for one daemon.

use crate::{plugin, runtime};
use alphabot_daemon::{CarParams, Config};
use pilco_host::bindings::types::Setting;
use pilco_host::plugin::{PlantPlugin, Sandbox};
use std::io::{BufRead, BufReader, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

/// A raw protocol client.
pub struct Client {
    pub s: TcpStream,
    pub r: BufReader<TcpStream>,
}

impl Client {
    pub fn connect(addr: SocketAddr) -> Client {
        let s = TcpStream::connect(addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(40))).unwrap();
        let r = BufReader::new(s.try_clone().unwrap());
        Client { s, r }
    }
    /// Send one line, return the reply ("" when the daemon closed the connection).
    pub fn ask(&mut self, cmd: &str) -> String {
        let _ = writeln!(self.s, "{cmd}");
        let mut line = String::new();
        let _ = self.r.read_line(&mut line);
        line.trim_end().to_string()
    }
    /// The daemon closed the connection.
    pub fn closed(&mut self) -> bool {
        let mut rest = String::new();
        matches!(self.r.read_line(&mut rest), Ok(0) | Err(_))
    }
}

/// The bridge plugin granted `addr` (and only it), configured with `settings`.
pub fn bridge(addr: SocketAddr, settings: &[Setting]) -> PlantPlugin {
    let rt = runtime();
    let sb = Sandbox {
        network: vec![addr],
        timeout: Duration::from_secs(60),
        ..Sandbox::default()
    };
    let mut p = PlantPlugin::new(&rt, &rt.load(&plugin("alphabot_bridge")).unwrap(), sb).unwrap();
    p.configure(settings).unwrap();
    p
}

/// A short track on which one STEP at full control brings the car within braking reach of the
/// wall before the watchdog would cut it: start 0.5 m, e-stop 0.2 m, a control period of 0.2 s.
pub fn short_track() -> (CarParams, Config) {
    let params = CarParams {
        start: 0.5,
        target: 0.3,
        e_stop: 0.2,
        ..CarParams::default()
    };
    let cfg = Config {
        dt: 0.2,
        ..Config::default()
    };
    (params, cfg)
}

/// On a [`short_track`] daemon: one STEP at full control, then nothing; the STATUS 350 ms
/// later (the control loop must have stopped the car by then, before the watchdog).
pub fn one_step_then_status(addr: SocketAddr) -> String {
    let mut c = Client::connect(addr);
    assert!(c.ask("HELLO 1").starts_with("HELLO 1"));
    assert!(c.ask("RESET 1").starts_with("STATE"));
    let st = c.ask("STEP 0 2");
    assert!(!st.contains("estop=1"), "not yet near the wall: {st}");
    std::thread::sleep(Duration::from_millis(350));
    c.ask("STATUS")
}
