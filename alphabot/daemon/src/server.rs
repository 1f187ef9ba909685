//! The daemon's server: one client at a time over TCP (protocol `pilco-alphabot/1`, see
//! `alphabot-protocol`), the control loop (one STEP = one control period), a watchdog that cuts
//! the motors when no command arrives within two control periods, and the emergency stop near
//! the wall. Malformed, oversized and out-of-order messages get an `ERR` reply (an oversized
//! line also closes the connection); nothing a client sends can crash the daemon.

use crate::backend::{Backend, Estimator};
use crate::car::DutyMode;
use alphabot_protocol::{Limits, MAX_LINE, Reply, Request, State, VERSION};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Server settings.
#[derive(Clone, Debug)]
pub struct Config {
    /// Control period (s).
    pub dt: f64,
    pub u_min: f64,
    pub u_max: f64,
    /// Fault injection for tests: stop answering after this many STEPs of an episode.
    pub stall_after: Option<u64>,
    /// Fault injection for tests: drop the connection after this many STEPs.
    pub drop_after: Option<u64>,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            dt: 0.1,
            u_min: -2.0,
            u_max: 2.0,
            stall_after: None,
            drop_after: None,
        }
    }
}

/// What the watchdog and the connection share.
pub struct Status {
    pub duty: f64,
    pub motors_running: bool,
    pub estop: bool,
    pub watchdog_trips: u64,
    pub last_command: Instant,
    pub episode: bool,
    pub steps: u64,
}

pub struct Daemon {
    pub backend: Mutex<Box<dyn Backend>>,
    pub status: Mutex<Status>,
    pub cfg: Config,
    busy: AtomicBool,
    estimator: Mutex<Estimator>,
}

impl Daemon {
    pub fn new(backend: Box<dyn Backend>, cfg: Config) -> Arc<Self> {
        Arc::new(Daemon {
            backend: Mutex::new(backend),
            status: Mutex::new(Status {
                duty: 0.0,
                motors_running: false,
                estop: false,
                watchdog_trips: 0,
                last_command: Instant::now(),
                episode: false,
                steps: 0,
            }),
            cfg,
            busy: AtomicBool::new(false),
            estimator: Mutex::new(Estimator::default()),
        })
    }

    fn lock_status(&self) -> std::sync::MutexGuard<'_, Status> {
        self.status.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn lock_backend(&self) -> std::sync::MutexGuard<'_, Box<dyn Backend>> {
        self.backend.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Cut the motors (watchdog, e-stop, disconnect, STOP).
    pub fn stop_motors(&self, st: &mut Status) {
        self.lock_backend().stop_motors();
        st.duty = 0.0;
        st.motors_running = false;
    }

    /// The watchdog: every 10 ms, cut the motors if no command came for two control periods.
    pub fn spawn_watchdog(self: &Arc<Self>) {
        let d = self.clone();
        std::thread::Builder::new()
            .name("watchdog".into())
            .spawn(move || {
                let limit = Duration::from_secs_f64(2.0 * d.cfg.dt);
                loop {
                    std::thread::sleep(Duration::from_millis(10));
                    let mut st = d.lock_status();
                    if st.motors_running && st.last_command.elapsed() > limit {
                        d.stop_motors(&mut st);
                        st.watchdog_trips += 1;
                    }
                }
            })
            .expect("watchdog thread");
    }

    fn limits(&self) -> Limits {
        let b = self.lock_backend();
        let p = b.params();
        Limits {
            version: VERSION,
            dt: self.cfg.dt,
            u_min: self.cfg.u_min,
            u_max: self.cfg.u_max,
            start: p.start,
            target: p.target,
            backend: b.name().into(),
        }
    }

    fn err(code: &str, message: impl Into<String>) -> Reply {
        Reply::Err {
            code: code.into(),
            message: message.into(),
        }
    }

    /// Answer one request; `None` means close the connection (after sending the reply, if any).
    pub fn handle(&self, req: Request, hello: &mut bool) -> (Option<Reply>, bool) {
        self.lock_status().last_command = Instant::now();
        if !*hello && !matches!(req, Request::Hello { .. } | Request::Bye | Request::Status) {
            return (Some(Self::err("out-of-order", "send HELLO 1 first")), false);
        }
        match req {
            Request::Hello { version } if version == VERSION => {
                *hello = true;
                (Some(Reply::Hello(self.limits())), false)
            }
            Request::Hello { version } => (
                Some(Self::err(
                    "version",
                    format!("this daemon speaks version {VERSION}, not {version}"),
                )),
                false,
            ),
            Request::Reset { seed } => {
                {
                    let mut st = self.lock_status();
                    self.stop_motors(&mut st);
                }
                let r = self.lock_backend().return_to_start(seed);
                match r {
                    Err(e) => (
                        Some(Self::err("bad-request", format!("reset failed: {e}"))),
                        false,
                    ),
                    Ok(reading) => {
                        let mut est = self.estimator.lock().unwrap_or_else(|e| e.into_inner());
                        est.reset();
                        let mut st = self.lock_status();
                        st.episode = true;
                        st.estop = false;
                        st.steps = 0;
                        let truth = self.lock_backend().has_truth().then_some(reading.truth);
                        (
                            Some(Reply::State(State {
                                seq: 0,
                                t: 0.0,
                                x: est.x,
                                v: est.v,
                                range: reading.range.unwrap_or(f64::NAN).max(0.0),
                                duty: 0.0,
                                truth,
                                estop: false,
                            })),
                            false,
                        )
                    }
                }
            }
            Request::Step { seq, u } => {
                let (duty, steps) = {
                    let mut st = self.lock_status();
                    if !st.episode {
                        return (Some(Self::err("out-of-order", "RESET first")), false);
                    }
                    if seq != st.steps {
                        return (
                            Some(Self::err(
                                "out-of-order",
                                format!("expected STEP {} (got {seq})", st.steps),
                            )),
                            false,
                        );
                    }
                    if let Some(n) = self.cfg.stall_after
                        && st.steps >= n
                    {
                        drop(st);
                        // fault injection: never answer (the client must time out)
                        std::thread::sleep(Duration::from_secs(3600));
                        return (None, true);
                    }
                    if let Some(n) = self.cfg.drop_after
                        && st.steps >= n
                    {
                        return (None, true);
                    }
                    let u = u.clamp(self.cfg.u_min, self.cfg.u_max);
                    let p = self.lock_backend().params().clone();
                    let from = match p.duty_mode {
                        DutyMode::Integrate => st.duty,
                        DutyMode::HoldSpeed => {
                            p.hold_duty(self.estimator.lock().unwrap_or_else(|e| e.into_inner()).v)
                        }
                    };
                    st.duty = if st.estop {
                        0.0
                    } else {
                        (from + p.duty_per_u * u).clamp(-1.0, 1.0)
                    };
                    st.motors_running = st.duty != 0.0;
                    (st.duty, st.steps)
                };
                let (reading, p, truth_known) = {
                    let mut b = self.lock_backend();
                    let r = b.period(duty, self.cfg.dt);
                    (r, b.params().clone(), b.has_truth())
                };
                let mut st = self.lock_status();
                st.last_command = Instant::now();
                // the wall ahead, or too far back along the track
                let near_wall = match (truth_known, reading.range) {
                    (true, _) => {
                        p.start - reading.truth.0 < p.e_stop || reading.truth.0 < -p.back_limit
                    }
                    (false, Some(r)) => r < p.e_stop || r > p.start + p.back_limit,
                    (false, None) => false,
                };
                if near_wall && !st.estop {
                    st.estop = true;
                    self.lock_backend().brake();
                    st.duty = 0.0;
                    st.motors_running = false;
                }
                let mut est = self.estimator.lock().unwrap_or_else(|e| e.into_inner());
                est.update(&reading, &p, self.cfg.dt, duty);
                st.steps = steps + 1;
                let truth = truth_known.then_some(reading.truth);
                let range = reading.range.unwrap_or(p.start - est.x);
                (
                    Some(Reply::State(State {
                        seq: st.steps,
                        t: st.steps as f64 * self.cfg.dt,
                        x: est.x,
                        v: est.v,
                        range,
                        duty: st.duty,
                        truth,
                        estop: st.estop,
                    })),
                    false,
                )
            }
            Request::Stop => {
                let mut st = self.lock_status();
                self.stop_motors(&mut st);
                st.episode = false;
                (Some(Reply::Ok("stopped".into())), false)
            }
            Request::Status => {
                let st = self.lock_status();
                let kv = vec![
                    (
                        "motors".to_string(),
                        if st.motors_running {
                            "running"
                        } else {
                            "stopped"
                        }
                        .to_string(),
                    ),
                    ("duty".into(), format!("{:.4}", st.duty)),
                    ("estop".into(), st.estop.to_string()),
                    ("watchdog-trips".into(), st.watchdog_trips.to_string()),
                    ("episode".into(), st.episode.to_string()),
                    ("steps".into(), st.steps.to_string()),
                ];
                (Some(Reply::Status(kv)), false)
            }
            Request::Bye => (Some(Reply::Ok("bye".into())), true),
        }
    }

    /// Serve one connection until it closes.
    pub fn serve_connection(&self, stream: TcpStream) {
        let _ = stream.set_nodelay(true);
        let mut out = match stream.try_clone() {
            Ok(s) => s,
            Err(_) => return,
        };
        let mut reader = BufReader::new(stream);
        let mut hello = false;
        loop {
            let mut line = Vec::new();
            // read at most MAX_LINE + 1 bytes of one line
            let n = match (&mut reader)
                .take(MAX_LINE as u64 + 1)
                .read_until(b'\n', &mut line)
            {
                Ok(n) => n,
                Err(_) => break,
            };
            if n == 0 {
                break; // closed
            }
            if line.last() != Some(&b'\n') {
                if line.len() > MAX_LINE {
                    let _ = writeln!(
                        out,
                        "{}",
                        Self::err(
                            "too-long",
                            format!("lines are at most {MAX_LINE} bytes; closing")
                        )
                    );
                }
                break;
            }
            line.pop();
            if line.last() == Some(&b'\r') {
                line.pop();
            }
            let reply = match std::str::from_utf8(&line) {
                Err(_) => (Some(Self::err("bad-request", "not UTF-8 text")), false),
                Ok(text) => match Request::parse(text) {
                    Err(e) => (
                        Some(Self::err(
                            if e.0.starts_with("unknown command") {
                                "unknown-command"
                            } else {
                                "bad-request"
                            },
                            e.0,
                        )),
                        false,
                    ),
                    Ok(req) => self.handle(req, &mut hello),
                },
            };
            if let Some(r) = reply.0
                && out
                    .write_all(format!("{r}\n").as_bytes())
                    .and_then(|_| out.flush())
                    .is_err()
            {
                break;
            }
            if reply.1 {
                break;
            }
        }
        let mut st = self.lock_status();
        self.stop_motors(&mut st);
        st.episode = false;
    }

    /// Accept connections forever; a second client while one is served gets `ERR busy`.
    pub fn run(self: &Arc<Self>, listener: TcpListener) {
        for conn in listener.incoming() {
            let Ok(stream) = conn else { continue };
            if self.busy.swap(true, Ordering::SeqCst) {
                let mut s = stream;
                let _ = writeln!(s, "{}", Self::err("busy", "another client is connected"));
                continue;
            }
            let d = self.clone();
            std::thread::spawn(move || {
                d.serve_connection(stream);
                d.busy.store(false, Ordering::SeqCst);
            });
        }
    }
}
