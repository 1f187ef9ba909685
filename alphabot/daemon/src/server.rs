//! The daemon's server: one client at a time over TCP (protocol `pilco-alphabot/1`, see
//! `alphabot-protocol` for the rules of who drives and who may connect), with an idle timeout,
//! an optional pre-shared token, and the requests' handling (`handler.rs`). The control loop
//! (`control.rs`) runs beside it. Malformed, oversized and out-of-order messages get an `ERR`
//! reply (an oversized line also closes the connection); nothing a client sends can crash the
//! daemon, and a panic anywhere stops the motors and ends the process with exit code 70.

use crate::backend::{Backend, Estimator};
use alphabot_protocol::{MAX_LINE, Reply};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Exit code of the daemon after an internal error (the motors were stopped first).
pub const EXIT_INTERNAL: i32 = 70;

/// Server settings.
#[derive(Clone, Debug)]
pub struct Config {
    /// Control period (s).
    pub dt: f64,
    pub u_min: f64,
    pub u_max: f64,
    /// A client that sends nothing for this long loses the car (its connection is closed).
    pub idle_timeout: Duration,
    /// Pre-shared token every client must send in `HELLO` (None: none needed; loopback only).
    pub token: Option<String>,
    /// Fault injection for tests: stop answering after this many STEPs of an episode.
    pub stall_after: Option<u64>,
    /// Fault injection for tests: drop the connection after this many STEPs.
    pub drop_after: Option<u64>,
    /// Fault injection for tests: panic in the control loop after this many STEPs.
    pub panic_after: Option<u64>,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            dt: 0.1,
            u_min: -2.0,
            u_max: 2.0,
            idle_timeout: Duration::from_secs(5),
            token: None,
            stall_after: None,
            drop_after: None,
            panic_after: None,
        }
    }
}

/// What the control loop and the connection share.
pub struct Status {
    pub duty: f64,
    pub motors_running: bool,
    pub estop: bool,
    pub watchdog_trips: u64,
    /// When the last motion command (STEP) was applied: only these feed the watchdog.
    pub last_motion: Instant,
    /// When the sensors were last read (by a STEP's period or by the control loop).
    pub last_sensed: Instant,
    pub episode: bool,
    pub steps: u64,
}

pub struct Daemon {
    pub backend: Mutex<Box<dyn Backend>>,
    pub status: Mutex<Status>,
    pub cfg: Config,
    pub(crate) busy: AtomicBool,
    pub(crate) estimator: Mutex<Estimator>,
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
                last_motion: Instant::now(),
                last_sensed: Instant::now(),
                episode: false,
                steps: 0,
            }),
            cfg,
            busy: AtomicBool::new(false),
            estimator: Mutex::new(Estimator::default()),
        })
    }

    pub(crate) fn lock_status(&self) -> std::sync::MutexGuard<'_, Status> {
        self.status.lock().unwrap_or_else(|e| e.into_inner())
    }

    pub(crate) fn lock_backend(&self) -> std::sync::MutexGuard<'_, Box<dyn Backend>> {
        self.backend.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Cut the motors (watchdog, disconnect, STOP).
    pub fn stop_motors(&self, st: &mut Status) {
        self.lock_backend().stop_motors();
        st.duty = 0.0;
        st.motors_running = false;
    }

    /// Run `f` (a thread's body); if it panics, stop the motors (braking), say so, and end the
    /// process with [`EXIT_INTERNAL`]: a daemon that lost a thread must not keep a car moving.
    pub fn guarded(self: &Arc<Self>, what: &str, f: impl FnOnce()) {
        if let Err(p) = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            {
                let mut b = self.lock_backend();
                b.brake();
                b.stop_motors();
            }
            eprintln!(
                "alphabot-daemon: internal error in the {what}: {msg}; motors stopped, exiting"
            );
            std::process::exit(EXIT_INTERNAL);
        }
    }

    /// The client lost the car: motors off, episode over, the car free for the next client.
    fn release(&self) {
        let mut st = self.lock_status();
        self.stop_motors(&mut st);
        st.episode = false;
        drop(st);
        self.busy.store(false, Ordering::SeqCst);
    }

    /// Serve one connection until it closes, goes idle, or says BYE; the car is released
    /// before the last reply is sent, so a client may reconnect as soon as it has it.
    pub fn serve_connection(&self, stream: TcpStream) {
        let _ = stream.set_nodelay(true);
        let _ = stream.set_read_timeout(Some(self.cfg.idle_timeout));
        let _ = stream.set_write_timeout(Some(self.cfg.idle_timeout));
        let mut out = match stream.try_clone() {
            Ok(s) => s,
            Err(_) => {
                self.release();
                return;
            }
        };
        let mut reader = BufReader::new(stream);
        let mut hello = false;
        let mut last = Instant::now();
        let send = |out: &mut TcpStream, r: &Reply| {
            out.write_all(format!("{r}\n").as_bytes())
                .and_then(|_| out.flush())
                .is_ok()
        };
        loop {
            let mut line = Vec::new();
            // read at most MAX_LINE + 1 bytes of one line
            let n = match (&mut reader)
                .take(MAX_LINE as u64 + 1)
                .read_until(b'\n', &mut line)
            {
                Ok(n) => n,
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    self.release();
                    let _ = send(
                        &mut out,
                        &Self::err(
                            "idle",
                            format!(
                                "nothing received for {:.1} s; the car is released",
                                last.elapsed().as_secs_f64()
                            ),
                        ),
                    );
                    return;
                }
                Err(_) => break,
            };
            if n == 0 {
                break; // closed
            }
            last = Instant::now();
            if line.last() != Some(&b'\n') {
                if line.len() > MAX_LINE {
                    self.release();
                    let _ = send(
                        &mut out,
                        &Self::err(
                            "too-long",
                            format!("lines are at most {MAX_LINE} bytes; closing"),
                        ),
                    );
                    return;
                }
                break;
            }
            line.pop();
            if line.last() == Some(&b'\r') {
                line.pop();
            }
            let (reply, close) = self.handle_line(&line, &mut hello);
            if close {
                self.release();
            }
            if let Some(r) = reply
                && !send(&mut out, &r)
            {
                break;
            }
            if close {
                return;
            }
        }
        self.release();
    }

    /// Accept connections forever; while one client holds the car, others get `ERR busy`.
    pub fn run(self: &Arc<Self>, listener: TcpListener) {
        for conn in listener.incoming() {
            let Ok(stream) = conn else { continue };
            if self.busy.swap(true, Ordering::SeqCst) {
                let mut s = stream;
                let _ = s.set_write_timeout(Some(Duration::from_millis(200)));
                let _ = writeln!(
                    s,
                    "{}",
                    Self::err(
                        "busy",
                        "another client holds the car (until it says BYE, disconnects or is idle)"
                    )
                );
                continue;
            }
            let d = self.clone();
            std::thread::spawn(move || {
                let d2 = d.clone();
                d.guarded("connection", move || d2.serve_connection(stream));
            });
        }
    }

    pub(crate) fn err(code: &str, message: impl Into<String>) -> Reply {
        Reply::Err {
            code: code.into(),
            message: message.into(),
        }
    }
}
