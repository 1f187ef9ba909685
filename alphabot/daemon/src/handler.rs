//! Answering one request of the client that holds the car.

use crate::car::DutyMode;
use crate::daemon::Daemon;
use alphabot_protocol::{Limits, Reply, Request, State, VERSION, tokens_match};
use std::time::{Duration, Instant};

/// What a line before authentication leads to.
#[derive(Debug)]
pub enum Handshake {
    /// A valid `HELLO`: its reply, sent once the connection has the car.
    Hello(Reply),
    /// Answered (`STATUS` on a daemon without a token); still waiting for `HELLO`.
    Answer(Reply),
    /// Send this and close the connection.
    Refuse(Reply),
}

impl Daemon {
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
            e_stop: Some(p.e_stop),
            back_limit: Some(p.back_limit),
        }
    }

    /// Parse and answer one line; the flag says: close the connection after the reply.
    pub fn handle_line(&self, line: &[u8], hello: &mut bool) -> (Option<Reply>, bool) {
        match std::str::from_utf8(line) {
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
                Ok(req) => self.handle(req, hello),
            },
        }
    }

    /// Answer one line of a connection that has not authenticated yet. Only `HELLO` (with the
    /// token when the daemon has one) opens a session; without a token `STATUS` is answered too.
    /// Anything else — a malformed line, a bad token, a wrong version, another request — gets
    /// its `ERR` and the connection is closed.
    pub fn handshake_line(&self, line: &[u8]) -> Handshake {
        let close = |code: &str, msg: String| Handshake::Refuse(Self::err(code, msg));
        let text = match std::str::from_utf8(line) {
            Ok(t) => t,
            Err(_) => return close("bad-request", "not UTF-8 text; closing".into()),
        };
        let req = match Request::parse(text) {
            Ok(r) => r,
            Err(e) => {
                let code = if self.cfg.token.is_some() {
                    "unauthorized"
                } else if e.0.starts_with("unknown command") {
                    "unknown-command"
                } else {
                    "bad-request"
                };
                return close(code, format!("{}; send HELLO 1 first; closing", e.0));
            }
        };
        match req {
            Request::Hello { .. } => {
                let mut hello = false;
                match self.handle(req, &mut hello) {
                    (Some(r), false) if hello => Handshake::Hello(r),
                    (Some(Reply::Err { code, message }), _) => {
                        let message = if message.ends_with("closing") {
                            message
                        } else {
                            format!("{message}; closing")
                        };
                        Handshake::Refuse(Reply::Err { code, message })
                    }
                    (r, _) => Handshake::Refuse(
                        r.unwrap_or_else(|| Self::err("bad-request", "HELLO refused; closing")),
                    ),
                }
            }
            Request::Status if self.cfg.token.is_none() => {
                let mut hello = false;
                match self.handle(req, &mut hello) {
                    (Some(r), _) => Handshake::Answer(r),
                    (None, _) => close("bad-request", "no status; closing".into()),
                }
            }
            Request::Bye => Handshake::Refuse(Reply::Ok("bye".into())),
            _ if self.cfg.token.is_some() => close(
                "unauthorized",
                "send HELLO 1 token=<token> first; closing".into(),
            ),
            _ => close("out-of-order", "send HELLO 1 first; closing".into()),
        }
    }

    /// Answer one request; the flag says: close the connection after the reply.
    pub fn handle(&self, req: Request, hello: &mut bool) -> (Option<Reply>, bool) {
        let open = matches!(req, Request::Hello { .. } | Request::Bye)
            || (matches!(req, Request::Status) && self.cfg.token.is_none());
        if !*hello && !open {
            if self.cfg.token.is_some() {
                return (
                    Some(Self::err(
                        "unauthorized",
                        "send HELLO 1 token=<token> first; closing",
                    )),
                    true,
                );
            }
            return (Some(Self::err("out-of-order", "send HELLO 1 first")), false);
        }
        match req {
            Request::Hello { version, token } => {
                if let Some(want) = &self.cfg.token {
                    let ok = token.as_deref().is_some_and(|t| tokens_match(t, want));
                    if !ok {
                        return (
                            Some(Self::err(
                                "unauthorized",
                                if token.is_none() {
                                    "this daemon needs its token: HELLO 1 token=<token>; closing"
                                } else {
                                    "wrong token; closing"
                                },
                            )),
                            true,
                        );
                    }
                }
                if version != VERSION {
                    return (
                        Some(Self::err(
                            "version",
                            format!("this daemon speaks version {VERSION}, not {version}"),
                        )),
                        false,
                    );
                }
                *hello = true;
                (Some(Reply::Hello(self.limits())), false)
            }
            Request::Reset { seed } => (Some(self.reset(seed)), false),
            Request::Step { seq, u } => self.step(seq, u),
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

    fn reset(&self, seed: u64) -> Reply {
        {
            let mut st = self.lock_status();
            self.stop_motors(&mut st);
        }
        let r = self.lock_backend().return_to_start(seed);
        let reading = match r {
            Err(e) => return Self::err("bad-request", format!("reset failed: {e}")),
            Ok(reading) => reading,
        };
        let mut est = self.estimator.lock().unwrap_or_else(|e| e.into_inner());
        est.reset();
        let truth = self.lock_backend().has_truth().then_some(reading.truth);
        let mut st = self.lock_status();
        st.episode = true;
        st.estop = false;
        st.steps = 0;
        st.last_sensed = Instant::now();
        Reply::State(State {
            seq: 0,
            t: 0.0,
            x: est.x,
            v: est.v,
            range: reading.range.unwrap_or(f64::NAN).max(0.0),
            duty: 0.0,
            truth,
            estop: false,
        })
    }

    /// One control period under control `u`.
    fn step(&self, seq: u64, u: f64) -> (Option<Reply>, bool) {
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
            if let Some(n) = self.cfg.panic_after
                && st.steps >= n
            {
                panic!("fault injection: --panic-after {n}");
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
            st.last_motion = Instant::now();
            (st.duty, st.steps)
        };
        let (reading, p, truth_known) = {
            let mut b = self.lock_backend();
            let r = b.period(duty, self.cfg.dt);
            (r, b.params().clone(), b.has_truth())
        };
        let mut st = self.lock_status();
        let reading = match reading {
            Ok(r) => r,
            Err(e) => {
                // the motors are cut; brake and end the episode: a car with a broken pin
                // must not be driven on
                self.emergency_stop(&mut st);
                st.episode = false;
                return (Some(Self::err("hardware", e)), false);
            }
        };
        st.last_motion = Instant::now();
        st.last_sensed = Instant::now();
        let mut est = self.estimator.lock().unwrap_or_else(|e| e.into_inner());
        est.update(&reading, &p, self.cfg.dt, duty);
        if crate::control::near_wall(&reading, &p, truth_known, (est.x, est.v), self.cfg.dt) {
            self.emergency_stop(&mut st);
        }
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
}
