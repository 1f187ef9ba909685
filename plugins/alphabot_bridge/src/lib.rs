//! The AlphaBot bridge: a plant plugin that drives the real car (or the daemon's simulated one)
//! through the car daemon over TCP (protocol `pilco-alphabot/1`). The host must grant this
//! plugin network access to the daemon's address (`[sandbox.plant] network = ["host:port"]`);
//! every other address is refused by the sandbox.
//!
//! State: [position travelled from the start (m), velocity (m/s)] as the car estimates them;
//! control: the change of the motors' PWM duty cycle per control period, in [-2, 2] (scaled by
//! the daemon's duty-per-u). A dropped or stalled connection is an `io` error naming the daemon,
//! the step and the cause.
//!
//! The bridge holds the car only during an episode: `reset` connects (and, after a daemon
//! restart or an idle close, reconnects) and `stop` ends with `BYE`, so the car is free while
//! the host learns between episodes. A daemon listening off loopback needs its token
//! (`token`; give it as `token = { file = "..." }` in the run configuration to keep it out of
//! the run folder).

use alphabot_protocol::{Limits, MAX_LINE, Reply, Request, State};
use pilco_sdk::prelude::*;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::Duration;

struct Bridge {
    address: String,
    token: String,
    timeout_ms: u32,
    reset_timeout_ms: u32,
    horizon: u32,
    dt: f64,
    u_max: f64,
    distance: f64,
    /// The track as the daemon has it: the wall's distance from the start, the emergency
    /// stop's distances from the wall and behind the start, and the margin the learner keeps
    /// inside them (m).
    wall: f64,
    e_stop: f64,
    back_limit: f64,
    wall_margin: f64,
    initial_std: [f64; 2],
    scales: [f64; 2],
    tolerance: [f64; 2],
    conn: Option<Conn>,
    seq: u64,
    last: Option<State>,
}

/// One connection (WASI sockets cannot be cloned, so reads and writes share it, with our own
/// line buffer).
struct Conn {
    stream: TcpStream,
    buf: Vec<u8>,
    limits: Limits,
}

impl Clone for Bridge {
    fn clone(&self) -> Self {
        // A copy (the SDK configures a copy) starts without a connection: it reconnects.
        Bridge {
            conn: None,
            last: self.last.clone(),
            address: self.address.clone(),
            token: self.token.clone(),
            ..*self
        }
    }
}

impl Conn {
    /// Read one line (without the newline); at most MAX_LINE + 2 bytes.
    fn read_line(&mut self) -> std::io::Result<Option<String>> {
        loop {
            if let Some(i) = self.buf.iter().position(|b| *b == b'\n') {
                let line: Vec<u8> = self.buf.drain(..=i).collect();
                return Ok(Some(
                    String::from_utf8_lossy(&line[..line.len() - 1])
                        .trim_end_matches('\r')
                        .to_string(),
                ));
            }
            if self.buf.len() > MAX_LINE + 2 {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::InvalidData,
                    format!("reply longer than {MAX_LINE} bytes"),
                ));
            }
            let mut chunk = [0u8; 512];
            let n = self.stream.read(&mut chunk)?;
            if n == 0 {
                return Ok(None);
            }
            self.buf.extend_from_slice(&chunk[..n]);
        }
    }
}

impl Default for Bridge {
    fn default() -> Self {
        Bridge {
            address: "127.0.0.1:7777".into(),
            token: String::new(),
            timeout_ms: 2000,
            reset_timeout_ms: 60_000,
            horizon: 40,
            dt: 0.1,
            u_max: 2.0,
            distance: 1.3,
            wall: 1.8,
            e_stop: 0.15,
            back_limit: 0.3,
            wall_margin: 0.1,
            initial_std: [0.005, 0.005],
            scales: [0.25, 0.25],
            tolerance: [0.1, 0.1],
            conn: None,
            seq: 0,
            last: None,
        }
    }
}

fn io(msg: String) -> PluginError {
    PluginError::Io(msg)
}

impl Bridge {
    fn exchange(
        &mut self,
        req: &Request,
        timeout_ms: u32,
        what: &str,
    ) -> Result<Reply, PluginError> {
        let addr = self.address.clone();
        let c = self
            .conn
            .as_mut()
            .ok_or_else(|| PluginError::BadState("not connected".into()))?;
        let fail = |e: String| io(format!("car daemon at {addr}: {what}: {e}"));
        c.stream
            .set_read_timeout(Some(Duration::from_millis(timeout_ms as u64)))
            .map_err(|e| fail(format!("cannot set a timeout: {e}")))?;
        // one write per message: split writes meet Nagle and delayed ACKs (40 ms a step)
        if let Err(e) = c
            .stream
            .write_all(format!("{req}\n").as_bytes())
            .and_then(|_| c.stream.flush())
        {
            self.conn = None;
            return Err(fail(format!("send failed: {e}")));
        }
        let line = match c.read_line() {
            Ok(None) => {
                self.conn = None;
                return Err(fail("the daemon closed the connection".into()));
            }
            Ok(Some(l)) => l,
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                self.conn = None;
                return Err(fail(format!("no reply within {timeout_ms} ms (stalled?)")));
            }
            Err(e) => {
                self.conn = None;
                return Err(fail(format!("receive failed: {e}")));
            }
        };
        match Reply::parse(line.trim_end()) {
            Ok(Reply::Err { code, message }) => {
                Err(fail(format!("daemon error {code}: {message}")))
            }
            Ok(r) => Ok(r),
            Err(e) => Err(fail(format!("malformed reply {:?}: {e}", line.trim_end()))),
        }
    }

    fn connect(&mut self) -> Result<(), PluginError> {
        if self.conn.is_some() {
            return Ok(());
        }
        let addr = self.address.clone();
        let stream = TcpStream::connect(&addr).map_err(|e| io(format!("cannot connect to the car daemon at {addr}: {e} (is it running, and is {addr} in [sandbox.plant] network?)")))?;
        let _ = stream.set_nodelay(true);
        let placeholder = Limits {
            version: 0,
            dt: 0.0,
            u_min: 0.0,
            u_max: 0.0,
            start: 0.0,
            target: 0.0,
            backend: String::new(),
            e_stop: None,
            back_limit: None,
        };
        self.conn = Some(Conn {
            stream,
            buf: Vec::new(),
            limits: placeholder,
        });
        let reply = self.exchange(
            &Request::Hello {
                version: alphabot_protocol::VERSION,
                token: (!self.token.is_empty()).then(|| self.token.clone()),
            },
            self.timeout_ms,
            "handshake",
        )?;
        let Reply::Hello(l) = reply else {
            return Err(io(format!(
                "car daemon at {addr}: unexpected handshake reply"
            )));
        };
        if (l.dt - self.dt).abs() > 1e-9
            || (l.u_max - self.u_max).abs() > 1e-9
            || (l.u_min + self.u_max).abs() > 1e-9
        {
            self.conn = None;
            return Err(io(format!(
                "car daemon at {addr} runs with dt = {} s and u in [{}, {}], the plugin is configured for dt = {} and ±{}",
                l.dt, l.u_min, l.u_max, self.dt, self.u_max
            )));
        }
        if ((l.start - l.target) - self.distance).abs() > 1e-6 {
            self.conn = None;
            return Err(io(format!(
                "car daemon at {addr} drives {} m (start {} m, target {} m from the wall); the plugin's distance is {} m",
                l.start - l.target,
                l.start,
                l.target,
                self.distance
            )));
        }
        // the limits the plugin declares come from the track: it must be the daemon's
        let track = [
            ("wall", l.start, Some(self.wall)),
            ("e-stop", l.e_stop.unwrap_or(self.e_stop), Some(self.e_stop)),
            (
                "back-limit",
                l.back_limit.unwrap_or(self.back_limit),
                Some(self.back_limit),
            ),
        ];
        if let Some((key, theirs, ours)) = track
            .iter()
            .find(|(_, theirs, ours)| ours.is_some_and(|o| (o - theirs).abs() > 1e-6))
        {
            self.conn = None;
            return Err(io(format!(
                "car daemon at {addr} has {key} = {theirs} m, the plugin's {key} is {} m: set [plant] {key} = {theirs} (the limits the learner keeps come from it)",
                ours.unwrap_or(f64::NAN)
            )));
        }
        if let Some(c) = self.conn.as_mut() {
            c.limits = l;
        }
        Ok(())
    }

    fn state(&mut self, r: Reply, what: &str) -> Result<Vec<f64>, PluginError> {
        match r {
            Reply::State(s) => {
                let x = vec![s.x, s.v];
                self.seq = s.seq;
                self.last = Some(s);
                Ok(x)
            }
            other => Err(io(format!(
                "car daemon at {}: {what}: expected STATE, got {other}",
                self.address
            ))),
        }
    }
}

impl Plant for Bridge {
    fn info(&self) -> PlantInfo {
        PlantInfo {
            name: "alphabot-bridge".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            description: "Waveshare AlphaBot driven through the car daemon (pilco-alphabot/1 over TCP): position travelled \
                          and velocity estimated on the car; the control changes the PWM duty cycle."
                .into(),
            state: vec![
                state("position", "m", self.scales[0]),
                state("velocity", "m/s", self.scales[1]),
            ],
            control: vec![var("duty-change", "")],
            dt: self.dt,
            control_min: vec![-self.u_max],
            control_max: vec![self.u_max],
            initial_state: diag_gaussian(&[0.0, 0.0], &[self.initial_std[0].powi(2), self.initial_std[1].powi(2)]),
            task: Task {
                // the emergency stop's distances with a margin inside: the learner keeps the
                // car from them (hard limits — crossing them halts the car)
                limits: vec![limit(
                    0,
                    Some(-(self.back_limit - self.wall_margin)),
                    Some(self.wall - self.e_stop - self.wall_margin),
                    true,
                )],
                ..task(&[self.distance, 0.0], &self.tolerance)
            },
            horizon: self.horizon,
            // the host gives `reset` as long as the bridge waits for the car to return
            reset_limit_ms: self.reset_timeout_ms,
            settings: vec![
                settings::unobserved(settings::text("address", "127.0.0.1:7777", "host:port of the car daemon (grant it in [sandbox.plant] network)")),
                settings::unobserved(settings::text("token", "", "the daemon's pre-shared token, if it has one (16 to 128 printable characters; best given as { file = \"...\" })")),
                settings::unobserved(settings::integer("timeout-ms", 2000, "longest wait for a reply to a step (ms), >= 1")),
                settings::integer("reset-timeout-ms", 60000, "longest wait for the car to return to the start (ms), >= 1"),
                settings::integer("horizon", 40, "episode length in steps, >= 1"),
                settings::number("dt", 0.1, "s", "control period; must match the daemon's"),
                settings::number("u-max", 2.0, "", "control bound |u| <= u-max; must match the daemon's"),
                settings::number("distance", 1.3, "m", "start-to-target distance; must match the daemon's track"),
                settings::number("wall", 1.8, "m", "the wall's distance from the start; must match the daemon's (its `start`)"),
                settings::number("e-stop", 0.15, "m", "the daemon's emergency stop distance from the wall; must match the daemon's"),
                settings::number("back-limit", 0.3, "m", "the daemon's emergency stop distance behind the start; must match the daemon's"),
                settings::number("wall-margin", 0.1, "m", "how far inside the emergency stops the learner keeps the car (the position limit), >= 0"),
                settings::numbers("initial-std", &[0.005, 0.005], "m, m/s", "std of the start state for the predictions"),
                settings::numbers("scales", &[0.25, 0.25], "m, m/s", "the task's characteristic scales [position, velocity], each > 0"),
                settings::numbers("tolerance", &[0.1, 0.1], "m, m/s", "the target region's half-widths, each > 0 (the car stops with the dead zone holding it)"),
            ],
        }
    }

    fn set(&mut self, key: &str, v: &SettingValue) -> Result<(), String> {
        let ms = |v: &SettingValue| -> Result<u32, String> {
            let n = v.count()?;
            if n == 0 {
                Err("must be >= 1".into())
            } else {
                Ok(n)
            }
        };
        match key {
            "address" => {
                let a = v.text()?;
                if !a.contains(':') {
                    return Err(format!("expected host:port, got {a:?}"));
                }
                self.address = a;
            }
            "token" => {
                let t = v.text()?;
                if !t.is_empty() && !alphabot_protocol::valid_token(&t) {
                    return Err(format!(
                        "a token is 16 to 128 printable ASCII characters without spaces (this one has {})",
                        t.chars().count()
                    ));
                }
                self.token = t;
            }
            "timeout-ms" => self.timeout_ms = ms(v)?,
            "reset-timeout-ms" => self.reset_timeout_ms = ms(v)?,
            "horizon" => self.horizon = ms(v)?,
            "dt" => self.dt = v.positive()?,
            "u-max" => self.u_max = v.positive()?,
            "distance" => self.distance = v.positive()?,
            "wall" => self.wall = v.positive()?,
            "e-stop" => self.e_stop = v.non_negative()?,
            "back-limit" => self.back_limit = v.non_negative()?,
            "wall-margin" => self.wall_margin = v.non_negative()?,
            "scales" | "tolerance" => {
                let s = v.numbers()?;
                if s.len() != 2 || s.iter().any(|x| !(*x > 0.0)) {
                    return Err(format!("expected two numbers > 0, got {s:?}"));
                }
                if key == "scales" {
                    self.scales = [s[0], s[1]];
                } else {
                    self.tolerance = [s[0], s[1]];
                }
            }
            "initial-std" => {
                let s = v.numbers()?;
                if s.len() != 2 || s.iter().any(|x| *x < 0.0) {
                    return Err(format!("expected two stds >= 0, got {s:?}"));
                }
                self.initial_std = [s[0], s[1]];
            }
            _ => return Err("not a setting of this plant".into()),
        }
        self.conn = None;
        Ok(())
    }

    fn reset(&mut self, seed: u64, episode: u32) -> Result<Vec<f64>, PluginError> {
        let seed = seed.wrapping_mul(1_000_003).wrapping_add(episode as u64);
        let had = self.conn.is_some();
        self.connect()?;
        let r = match self.exchange(&Request::Reset { seed }, self.reset_timeout_ms, "reset") {
            // a connection kept from before may have been closed by the daemon (restarted,
            // idle timeout): connect once more before giving up
            Err(PluginError::Io(_)) if had && self.conn.is_none() => {
                self.connect()?;
                self.exchange(&Request::Reset { seed }, self.reset_timeout_ms, "reset")?
            }
            other => other?,
        };
        self.state(r, "reset")
    }

    fn step(&mut self, u: &[f64]) -> Result<Vec<f64>, PluginError> {
        let what = format!("step {}", self.seq);
        let r = self.exchange(
            &Request::Step {
                seq: self.seq,
                u: u[0],
            },
            self.timeout_ms,
            &what,
        )?;
        self.state(r, &what)
    }

    fn truth(&self) -> Option<Vec<f64>> {
        self.last
            .as_ref()
            .and_then(|s| s.truth)
            .map(|(x, v)| vec![x, v])
    }

    fn time(&self) -> Option<f64> {
        self.last.as_ref().map(|s| s.t)
    }

    /// The daemon's emergency stop near the wall has cut the motors.
    fn halted(&self) -> bool {
        self.last.as_ref().is_some_and(|s| s.estop)
    }

    /// Stop the motors and give the car back (`BYE`): it is free while the host learns.
    fn stop(&mut self) -> Result<(), PluginError> {
        if self.conn.is_some() {
            self.exchange(&Request::Stop, self.timeout_ms, "stop")?;
            let _ = self.exchange(&Request::Bye, self.timeout_ms, "bye");
            self.conn = None;
        }
        Ok(())
    }
}

pilco_sdk::export_plant!(Bridge);
