//! The daemon's shared state: its configuration, the car's status and the [`Daemon`] that
//! owns the backend — what the server (`server.rs`), the requests' handling (`handler.rs`)
//! and the control loop (`control.rs`) all work on.

use crate::backend::{Backend, Estimator};
use std::sync::atomic::{AtomicBool, AtomicUsize};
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
    /// A client that sends no complete line for this long loses the car (its connection is
    /// closed); bytes without a newline do not count.
    pub idle_timeout: Duration,
    /// A connection must send its `HELLO` within this long of connecting, or it is closed.
    pub hello_timeout: Duration,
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
            hello_timeout: Duration::from_secs(2),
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
    /// Connections waiting for their `HELLO` (at most [`crate::server::MAX_HANDSHAKES`]).
    pub(crate) handshakes: AtomicUsize,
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
            handshakes: AtomicUsize::new(0),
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
}
