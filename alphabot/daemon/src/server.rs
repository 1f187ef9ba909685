//! The daemon's server: one client at a time over TCP (protocol `pilco-alphabot/1`, see
//! `alphabot-protocol` for the rules of who drives and who may connect), with an idle timeout,
//! an optional pre-shared token, and the requests' handling (`handler.rs`). The control loop
//! (`control.rs`) runs beside it. A connection authenticates first (a `HELLO` within a short
//! deadline; anything else gets its `ERR` and the connection is closed) and only then takes the
//! car. Malformed and out-of-order messages of a session get an `ERR` reply (an oversized line
//! also closes the connection); nothing a client sends can crash the daemon, and a panic
//! anywhere stops the motors and ends the process with exit code 70.

use crate::daemon::Daemon;
use crate::handler::Handshake;
use crate::lines::{Lines, NoLine};
use alphabot_protocol::{MAX_LINE, Reply};
use std::io::Write;
use std::net::{TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

impl Daemon {
    /// The client lost the car: motors off, episode over, the car free for the next client.
    fn release(&self) {
        let mut st = self.lock_status();
        self.stop_motors(&mut st);
        st.episode = false;
        drop(st);
        self.busy.store(false, Ordering::SeqCst);
    }

    /// Serve one connection: first the handshake — a `HELLO` (with the token, when the daemon
    /// has one) within [`Config::hello_timeout`] of the connection, every other line an `ERR`
    /// and the end of the connection — then, only then, the car (`ERR busy` if another client
    /// holds it). The session lasts until the client closes, says BYE, or sends no complete
    /// line for [`Config::idle_timeout`]; the car is released before the last reply is sent, so
    /// a client may reconnect as soon as it has it.
    pub fn serve_connection(&self, stream: TcpStream) {
        self.handshakes.fetch_add(1, Ordering::SeqCst);
        self.serve(stream, Pending(&self.handshakes));
    }

    /// [`Self::serve_connection`] for a connection already counted among the handshakes.
    fn serve(&self, stream: TcpStream, pending: Pending<'_>) {
        let _ = stream.set_nodelay(true);
        let _ = stream.set_write_timeout(Some(self.cfg.idle_timeout.min(HELLO_WRITE_LIMIT)));
        let Ok(mut out) = stream.try_clone() else {
            return;
        };
        let mut lines = Lines::new(stream);
        let hello = self.handshake(&mut lines, &mut out);
        drop(pending);
        let Some(hello) = hello else { return };
        if self.busy.swap(true, Ordering::SeqCst) {
            let _ = send(
                &mut out,
                &Self::err(
                    "busy",
                    "another client holds the car (until it says BYE, disconnects or is idle); closing",
                ),
            );
            return;
        }
        let _ = out.set_write_timeout(Some(self.cfg.idle_timeout));
        if send(&mut out, &hello) {
            self.session(&mut lines, &mut out);
        } else {
            self.release();
        }
    }

    /// Wait for a valid `HELLO`: its reply, or None when the connection was refused or ended.
    fn handshake(&self, lines: &mut Lines, out: &mut TcpStream) -> Option<Reply> {
        let deadline = Instant::now() + self.cfg.hello_timeout;
        loop {
            let line = match lines.next(deadline) {
                Ok(l) => l,
                Err(NoLine::Timeout) => {
                    let _ = send(
                        out,
                        &Self::err(
                            "idle",
                            format!(
                                "no HELLO within {:.1} s of connecting; closing",
                                self.cfg.hello_timeout.as_secs_f64()
                            ),
                        ),
                    );
                    return None;
                }
                Err(NoLine::TooLong) => {
                    let _ = send(out, &too_long());
                    return None;
                }
                Err(NoLine::Closed | NoLine::Io) => return None,
            };
            match self.handshake_line(&line) {
                Handshake::Hello(r) => return Some(r),
                Handshake::Answer(r) => {
                    if !send(out, &r) {
                        return None;
                    }
                }
                Handshake::Refuse(r) => {
                    let _ = send(out, &r);
                    return None;
                }
            }
        }
    }

    /// The authenticated client's requests, while it holds the car; the car is released
    /// exactly once, on the way out (before the last reply, when there is one).
    fn session(&self, lines: &mut Lines, out: &mut TcpStream) {
        let mut hello = true;
        let mut last = Instant::now();
        loop {
            let line = match lines.next(last + self.cfg.idle_timeout) {
                Ok(l) => l,
                Err(NoLine::Timeout) => {
                    self.release();
                    let _ = send(
                        out,
                        &Self::err(
                            "idle",
                            format!(
                                "no complete line for {:.1} s; the car is released",
                                last.elapsed().as_secs_f64()
                            ),
                        ),
                    );
                    return;
                }
                Err(NoLine::TooLong) => {
                    self.release();
                    let _ = send(out, &too_long());
                    return;
                }
                Err(NoLine::Closed | NoLine::Io) => {
                    self.release();
                    return;
                }
            };
            last = Instant::now();
            let (reply, close) = self.handle_line(&line, &mut hello);
            if close {
                self.release();
            }
            let sent = reply.is_none_or(|r| send(out, &r));
            if close {
                return;
            }
            if !sent {
                self.release();
                return;
            }
        }
    }

    /// Accept connections forever, each on its own thread; at most [`MAX_HANDSHAKES`]
    /// connections may be waiting for their `HELLO` at once (more get `ERR busy`).
    pub fn run(self: &Arc<Self>, listener: TcpListener) {
        for conn in listener.incoming() {
            let Ok(stream) = conn else { continue };
            if self.handshakes.fetch_add(1, Ordering::SeqCst) >= MAX_HANDSHAKES {
                self.handshakes.fetch_sub(1, Ordering::SeqCst);
                let mut s = stream;
                let _ = s.set_write_timeout(Some(Duration::from_millis(200)));
                let _ = writeln!(
                    s,
                    "{}",
                    Self::err(
                        "busy",
                        "too many connections waiting to authenticate; closing"
                    )
                );
                continue;
            }
            let d = self.clone();
            std::thread::spawn(move || {
                let d2 = d.clone();
                d.guarded("connection", move || {
                    d2.serve(stream, Pending(&d2.handshakes))
                });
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

/// Connections that may wait for their `HELLO` at once.
pub const MAX_HANDSHAKES: usize = 16;

/// Longest a reply may take to write before authentication.
const HELLO_WRITE_LIMIT: Duration = Duration::from_secs(1);

/// One connection counted among those waiting for `HELLO`, until dropped.
struct Pending<'a>(&'a AtomicUsize);

impl Drop for Pending<'_> {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}

fn send(out: &mut TcpStream, r: &Reply) -> bool {
    out.write_all(format!("{r}\n").as_bytes())
        .and_then(|_| out.flush())
        .is_ok()
}

fn too_long() -> Reply {
    Daemon::err(
        "too-long",
        format!("lines are at most {MAX_LINE} bytes; closing"),
    )
}
