//! Talking to the car daemon in tests: a line client for the raw protocol, and the bridge
//! plugin set up for one daemon.

use crate::{plugin, runtime};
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
