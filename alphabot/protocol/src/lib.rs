//! Protocol `pilco-alphabot/1` between the bridge plugin (client) and the car daemon (server).
//!
//! Plain text over TCP, one ASCII line per message, `\n`-terminated, at most [`MAX_LINE`] bytes,
//! so a person can drive the car with `nc`. Requests and replies alternate; the daemon answers
//! every request with exactly one line.
//!
//! | request | reply | meaning |
//! |---|---|---|
//! | `HELLO 1 [token=<t>]` | `HELLO 1 dt=0.1 u-min=-2 u-max=2 start=1.8 target=0.5 backend=sim e-stop=0.15 back-limit=0.3` | version handshake (with the pre-shared token when the daemon has one); limits of the car (the emergency stop's distances from the wall and behind the start are optional: older daemons leave them out) |
//! | `RESET <seed>` | `STATE seq=0 t=0 x=… v=… range=… duty=0 [true-x=… true-v=…]` | return slowly to the start, wait until still, start an episode |
//! | `STEP <seq> <u>` | `STATE seq=<seq+1> t=… x=… v=… range=… duty=… [estop=1]` | apply control u (clipped to [u-min, u-max]) for one control period |
//! | `STOP` | `OK stopped` | stop the motors, end the episode |
//! | `STATUS` | `STATUS motors=… duty=… estop=… watchdog-trips=… episode=…` | diagnostics |
//! | `BYE` | `OK bye` | close the connection |
//!
//! Errors: `ERR <code> <message>` with code `bad-request`, `unknown-command`, `version`,
//! `out-of-order`, `e-stop`, `busy`, `unauthorized`, `idle`, `too-long` or `hardware` (a pin
//! could not be set: the motors are cut and the episode ended). A line longer than
//! [`MAX_LINE`] gets `ERR too-long` and the connection is closed.
//!
//! **Who drives.** A connection first authenticates: its first line must be a valid `HELLO`
//! (with the token, when the daemon has one; a daemon without a token also answers `STATUS`
//! before it), sent within the daemon's HELLO deadline (2 s); anything else gets its `ERR` and
//! the connection is closed. Only then does the client take the car, one at a time, until it
//! sends `BYE`, disconnects, or sends no complete line for the daemon's idle timeout (`ERR
//! idle`, then the daemon closes the connection; bytes without a newline do not count); the
//! car is free again at once — a client that reconnects right after `OK bye` is served. Any
//! other client meanwhile gets `ERR busy` after its `HELLO` and is closed.
//! The motors run only while `STEP`s arrive: the watchdog cuts them two control periods after
//! the last `STEP` (other requests do not feed it), and the emergency stop near the wall or
//! behind the start is checked every control period, between `STEP`s too.
//!
//! **Who may connect.** The daemon listens on loopback unless told otherwise. To listen on a
//! network interface it must be given that interface's address and a pre-shared token (read
//! from a file); every client must then send the token in `HELLO` (`HELLO 1 token=<t>`,
//! compared in constant time) before anything else, or it gets `ERR unauthorized` and is
//! closed. A token is 16 to 128 printable ASCII characters without spaces. `x` is the distance travelled from the start
//! (m), `v` the velocity (m/s), `range` the ultrasonic distance to the wall (m), `duty` the PWM
//! duty cycle in [-1, 1]; `estop=1` once the emergency stop near the wall has cut the motors
//! (the car ignores controls until the next `RESET`); `true-x`/`true-v` only from the simulated
//! backend.

use std::fmt;

/// Protocol version.
pub const VERSION: u32 = 1;
/// Longest line either side sends, in bytes (without the newline).
pub const MAX_LINE: usize = 256;

#[derive(Clone, Debug, PartialEq)]
pub enum Request {
    /// `token` is the pre-shared token, if the client has one.
    Hello {
        version: u32,
        token: Option<String>,
    },
    Reset {
        seed: u64,
    },
    Step {
        seq: u64,
        u: f64,
    },
    Stop,
    Status,
    Bye,
}

/// A measured state.
#[derive(Clone, Debug, PartialEq)]
pub struct State {
    pub seq: u64,
    pub t: f64,
    pub x: f64,
    pub v: f64,
    pub range: f64,
    pub duty: f64,
    /// Noise-free (x, v), simulated backend only.
    pub truth: Option<(f64, f64)>,
    /// The emergency stop has cut the motors: the car no longer follows the controls until the
    /// next `RESET` (`estop=1`; absent means 0).
    pub estop: bool,
}

/// What the daemon reports in its `HELLO`.
#[derive(Clone, Debug, PartialEq)]
pub struct Limits {
    pub version: u32,
    pub dt: f64,
    pub u_min: f64,
    pub u_max: f64,
    pub start: f64,
    pub target: f64,
    pub backend: String,
    /// The emergency stop's distances (m): from the wall, and behind the start (optional in
    /// the reply; daemons before them did not send them).
    pub e_stop: Option<f64>,
    pub back_limit: Option<f64>,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Reply {
    Hello(Limits),
    State(State),
    Ok(String),
    Status(Vec<(String, String)>),
    Err { code: String, message: String },
}

/// Why a line could not be parsed.
#[derive(Clone, Debug, PartialEq)]
pub struct ParseError(pub String);

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// A well-formed token: 16 to 128 printable ASCII characters, no spaces.
pub fn valid_token(t: &str) -> bool {
    (16..=128).contains(&t.len()) && t.bytes().all(|b| b.is_ascii_graphic())
}

/// Compare two tokens in time that depends only on their lengths.
pub fn tokens_match(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    let mut diff = (a.len() != b.len()) as u8;
    for i in 0..a.len().max(b.len()) {
        diff |= a.get(i).copied().unwrap_or(0) ^ b.get(i).copied().unwrap_or(0);
    }
    std::hint::black_box(diff) == 0
}

fn num<T: std::str::FromStr>(what: &str, s: Option<&str>) -> Result<T, ParseError> {
    let s = s.ok_or_else(|| ParseError(format!("missing {what}")))?;
    s.parse()
        .map_err(|_| ParseError(format!("{what} `{s}` is not a valid number")))
}

fn finite(what: &str, x: f64) -> Result<f64, ParseError> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(ParseError(format!("{what} must be finite, got {x}")))
    }
}

fn no_more<'a>(mut it: impl Iterator<Item = &'a str>, cmd: &str) -> Result<(), ParseError> {
    match it.next() {
        None => Ok(()),
        Some(extra) => Err(ParseError(format!("{cmd}: unexpected `{extra}`"))),
    }
}

impl Request {
    /// Parse one request line (without the newline).
    pub fn parse(line: &str) -> Result<Request, ParseError> {
        if line.len() > MAX_LINE {
            return Err(ParseError(format!(
                "line of {} bytes exceeds {MAX_LINE}",
                line.len()
            )));
        }
        let mut it = line.split_ascii_whitespace();
        let cmd = it
            .next()
            .ok_or_else(|| ParseError("empty request".into()))?;
        let r = match cmd {
            "HELLO" => Request::Hello {
                version: num("version", it.next())?,
                token: match it.next() {
                    None => None,
                    Some(t) => Some(
                        t.strip_prefix("token=")
                            .filter(|t| valid_token(t))
                            .ok_or_else(|| {
                                ParseError(
                                    "HELLO: expected `token=<16 to 128 printable characters>`"
                                        .into(),
                                )
                            })?
                            .to_string(),
                    ),
                },
            },
            "RESET" => Request::Reset {
                seed: num("seed", it.next())?,
            },
            "STEP" => {
                let seq = num("seq", it.next())?;
                let u = finite("u", num("u", it.next())?)?;
                Request::Step { seq, u }
            }
            "STOP" => Request::Stop,
            "STATUS" => Request::Status,
            "BYE" => Request::Bye,
            other => {
                let shown: String = other.chars().take(32).collect();
                return Err(ParseError(format!("unknown command `{shown}`")));
            }
        };
        no_more(it, cmd)?;
        Ok(r)
    }
}

impl fmt::Display for Request {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Request::Hello {
                version,
                token: None,
            } => write!(f, "HELLO {version}"),
            Request::Hello {
                version,
                token: Some(t),
            } => write!(f, "HELLO {version} token={t}"),
            Request::Reset { seed } => write!(f, "RESET {seed}"),
            Request::Step { seq, u } => write!(f, "STEP {seq} {u}"),
            Request::Stop => f.write_str("STOP"),
            Request::Status => f.write_str("STATUS"),
            Request::Bye => f.write_str("BYE"),
        }
    }
}

/// key=value pairs of a reply.
fn pairs<'a>(it: impl Iterator<Item = &'a str>) -> Result<Vec<(String, String)>, ParseError> {
    it.map(|p| {
        p.split_once('=')
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .ok_or_else(|| ParseError(format!("`{p}` is not key=value")))
    })
    .collect()
}

fn get(kv: &[(String, String)], k: &str) -> Result<f64, ParseError> {
    let v = kv.iter().find(|(kk, _)| kk == k).map(|(_, v)| v.as_str());
    finite(k, num(k, v)?)
}

impl Reply {
    /// Parse one reply line.
    pub fn parse(line: &str) -> Result<Reply, ParseError> {
        if line.len() > MAX_LINE {
            return Err(ParseError(format!(
                "reply of {} bytes exceeds {MAX_LINE}",
                line.len()
            )));
        }
        let mut it = line.split_ascii_whitespace();
        match it.next() {
            Some("HELLO") => {
                let version = num("version", it.next())?;
                let kv = pairs(it)?;
                Ok(Reply::Hello(Limits {
                    version,
                    dt: get(&kv, "dt")?,
                    u_min: get(&kv, "u-min")?,
                    u_max: get(&kv, "u-max")?,
                    start: get(&kv, "start")?,
                    target: get(&kv, "target")?,
                    backend: kv
                        .iter()
                        .find(|(k, _)| k == "backend")
                        .map(|(_, v)| v.clone())
                        .unwrap_or_default(),
                    e_stop: kv
                        .iter()
                        .any(|(k, _)| k == "e-stop")
                        .then(|| get(&kv, "e-stop"))
                        .transpose()?,
                    back_limit: kv
                        .iter()
                        .any(|(k, _)| k == "back-limit")
                        .then(|| get(&kv, "back-limit"))
                        .transpose()?,
                }))
            }
            Some("STATE") => {
                let kv = pairs(it)?;
                let truth = match (
                    kv.iter().any(|(k, _)| k == "true-x"),
                    kv.iter().any(|(k, _)| k == "true-v"),
                ) {
                    (true, true) => Some((get(&kv, "true-x")?, get(&kv, "true-v")?)),
                    _ => None,
                };
                let seq = kv.iter().find(|(k, _)| k == "seq").map(|(_, v)| v.as_str());
                Ok(Reply::State(State {
                    seq: num("seq", seq)?,
                    t: get(&kv, "t")?,
                    x: get(&kv, "x")?,
                    v: get(&kv, "v")?,
                    range: get(&kv, "range")?,
                    duty: get(&kv, "duty")?,
                    truth,
                    estop: match kv
                        .iter()
                        .find(|(k, _)| k == "estop")
                        .map(|(_, v)| v.as_str())
                    {
                        None | Some("0") => false,
                        Some("1") => true,
                        Some(v) => {
                            return Err(ParseError(format!(
                                "estop must be 0 or 1, got `{}`",
                                v.chars().take(16).collect::<String>()
                            )));
                        }
                    },
                }))
            }
            Some("OK") => Ok(Reply::Ok(it.collect::<Vec<_>>().join(" "))),
            Some("STATUS") => Ok(Reply::Status(pairs(it)?)),
            Some("ERR") => {
                let code = it
                    .next()
                    .ok_or_else(|| ParseError("ERR without a code".into()))?
                    .to_string();
                Ok(Reply::Err {
                    code,
                    message: it.collect::<Vec<_>>().join(" "),
                })
            }
            Some(other) => Err(ParseError(format!(
                "unknown reply `{}`",
                other.chars().take(32).collect::<String>()
            ))),
            None => Err(ParseError("empty reply".into())),
        }
    }
}

impl fmt::Display for Reply {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Reply::Hello(l) => {
                write!(
                    f,
                    "HELLO {} dt={} u-min={} u-max={} start={} target={} backend={}",
                    l.version, l.dt, l.u_min, l.u_max, l.start, l.target, l.backend
                )?;
                if let Some(e) = l.e_stop {
                    write!(f, " e-stop={e}")?;
                }
                if let Some(b) = l.back_limit {
                    write!(f, " back-limit={b}")?;
                }
                Ok(())
            }
            Reply::State(s) => {
                write!(
                    f,
                    "STATE seq={} t={:.4} x={:.6} v={:.6} range={:.6} duty={:.4}",
                    s.seq, s.t, s.x, s.v, s.range, s.duty
                )?;
                if s.estop {
                    f.write_str(" estop=1")?;
                }
                if let Some((x, v)) = s.truth {
                    write!(f, " true-x={x:.9} true-v={v:.9}")?;
                }
                Ok(())
            }
            Reply::Ok(m) => write!(f, "OK {m}"),
            Reply::Status(kv) => {
                f.write_str("STATUS")?;
                for (k, v) in kv {
                    write!(f, " {k}={v}")?;
                }
                Ok(())
            }
            Reply::Err { code, message } => {
                // one line, bounded: replies must stay within MAX_LINE
                let m: String = message
                    .chars()
                    .filter(|c| !c.is_control())
                    .take(200)
                    .collect();
                write!(f, "ERR {code} {m}")
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_and_replies_round_trip() {
        for r in [
            Request::Hello {
                version: 1,
                token: None,
            },
            Request::Hello {
                version: 1,
                token: Some("0123456789abcdef-XYZ".into()),
            },
            Request::Reset { seed: 7 },
            Request::Step { seq: 3, u: -1.25 },
            Request::Stop,
            Request::Status,
            Request::Bye,
        ] {
            assert_eq!(Request::parse(&r.to_string()).unwrap(), r);
        }
        let s = Reply::State(State {
            seq: 4,
            t: 0.4,
            x: 0.123456,
            v: 0.5,
            range: 1.676544,
            duty: 0.75,
            truth: Some((0.1234, 0.5001)),
            estop: true,
        });
        let back = Reply::parse(&s.to_string()).unwrap();
        let Reply::State(b) = back else { panic!() };
        assert_eq!(b.seq, 4);
        assert!(b.estop);
        assert!((b.x - 0.123456).abs() < 1e-9 && b.truth.is_some());
        let h = Reply::Hello(Limits {
            version: 1,
            dt: 0.1,
            u_min: -2.0,
            u_max: 2.0,
            start: 1.8,
            target: 0.5,
            backend: "sim".into(),
            e_stop: Some(0.15),
            back_limit: Some(0.3),
        });
        assert_eq!(Reply::parse(&h.to_string()).unwrap(), h);
        // an older daemon's reply, without the emergency stop's distances
        let Reply::Hello(old) =
            Reply::parse("HELLO 1 dt=0.1 u-min=-2 u-max=2 start=1.8 target=0.5 backend=sim")
                .unwrap()
        else {
            panic!()
        };
        assert_eq!((old.e_stop, old.back_limit), (None, None));
        assert_eq!(
            Reply::parse("ERR e-stop too close to the wall").unwrap(),
            Reply::Err {
                code: "e-stop".into(),
                message: "too close to the wall".into()
            }
        );
    }

    #[test]
    fn tokens_compare_whole() {
        assert!(tokens_match("0123456789abcdef", "0123456789abcdef"));
        assert!(!tokens_match("0123456789abcdef", "0123456789abcdeF"));
        assert!(!tokens_match("0123456789abcdef", "0123456789abcde"));
        assert!(!tokens_match("", "x"));
        assert!(valid_token("0123456789abcdef") && !valid_token("0123456789 abcdef"));
    }

    #[test]
    fn malformed_requests_are_errors() {
        for bad in [
            "",
            "   ",
            "STEP",
            "STEP 1",
            "STEP x 1.0",
            "STEP 1 nan",
            "STEP 1 inf",
            "RESET -3",
            "HELLO",
            "FLY 1",
            "STOP now",
            "HELLO 1 token=short",
            "HELLO 1 secret0123456789abcdef",
            "HELLO 1 token=0123456789abcdef extra",
            &"A".repeat(300),
        ] {
            assert!(Request::parse(bad).is_err(), "{bad:?} parsed");
        }
    }
}
