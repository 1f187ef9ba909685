use alphabot_daemon::{CarParams, Config, Daemon, PinBackend, SimBackend, SimCar};
use clap::Parser;
use std::net::{SocketAddr, ToSocketAddrs};
use std::path::PathBuf;
use std::time::Duration;

/// The AlphaBot car daemon (protocol pilco-alphabot/1 over TCP). It listens on loopback by
/// default; to listen on a network interface, give that interface's address and --token-file.
#[derive(Parser, Debug)]
#[command(name = "alphabot-daemon", version)]
struct Args {
    #[command(subcommand)]
    cmd: Option<Cmd>,
    /// Address to listen on. Anything but loopback must name one interface's address (not
    /// 0.0.0.0) and needs --token-file.
    #[arg(long, default_value = "127.0.0.1:7777")]
    listen: String,
    /// File holding the pre-shared token clients must send in HELLO (16 to 128 printable
    /// characters, no spaces; surrounding whitespace is ignored). Required off loopback.
    #[arg(long)]
    token_file: Option<PathBuf>,
    /// `sim` (a simulated car), `gpio` (the Raspberry Pi; needs the `gpio` feature) or
    /// `gpio-sim` (the gpio backend's code on a simulated pin layer: the car model produces
    /// the encoder edges and echo pulses, in real time).
    #[arg(long, default_value = "sim")]
    backend: String,
    /// Car, sensor and track parameters (TOML; every field optional, `--print-params` lists
    /// them with their defaults).
    #[arg(long)]
    params: Option<PathBuf>,
    /// Simulated backend: run as fast as commands arrive instead of at 10 Hz wall-clock time.
    #[arg(long)]
    fast: bool,
    /// Control period (s), 0.01 to 1.
    #[arg(long, default_value_t = 0.1)]
    dt: f64,
    /// A client that sends nothing for this long loses the car (ms, 100 to 600000).
    #[arg(long, default_value_t = 5000)]
    idle_timeout_ms: u64,
    /// Seed of the simulated car's noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Fault injection (tests): stop answering after this many STEPs of an episode.
    #[arg(long)]
    stall_after: Option<u64>,
    /// Fault injection (tests): drop the connection after this many STEPs.
    #[arg(long)]
    drop_after: Option<u64>,
    /// Fault injection (tests): an internal error in the control loop after this many STEPs.
    #[arg(long)]
    panic_after: Option<u64>,
    /// Print the car parameters (the defaults, or those of --params) as TOML and exit.
    #[arg(long)]
    print_params: bool,
}

#[derive(clap::Subcommand, Debug)]
enum Cmd {
    /// Measure the car on the track instead of serving: pings at rest, then from the start one
    /// run per duty (0.1 to 1: drive up to 1.5 s, then coast; a last run at full duty brakes),
    /// each ending well before the wall, with the slow return to the start between them. Fits
    /// the car model to it and writes the parameters with their standard deviations; the file
    /// works as `--params` (its `[car]`). Uses --backend, --params (the track and the nominal
    /// car), --seed, --fast as the daemon does.
    Calibrate {
        /// Where to write the calibration (TOML).
        #[arg(long, default_value = "calibration.toml")]
        out: PathBuf,
    },
    /// Print the car's best possible rest-to-rest run from the start to the target by its
    /// model (--params): full duty, then the best constant braking duty, the duty changing by
    /// at most 2 duty-per-u per 0.1 s step, stopping within 3 cm of the target.
    Optimum,
    /// Fit the car model to a learning run's episodes on the car (a pilco-host run folder
    /// through the bridge), starting from a calibration, and report per episode how far the
    /// calibrated and the refitted simulation are from what the car did. --params must be the
    /// parameters the car's daemon ran with (its duty mode and hold-speed duty rebuild the
    /// duties). The output works as --params.
    Refit {
        /// The calibration file (`calibrate --out`).
        #[arg(long)]
        calibration: PathBuf,
        /// The run folder (its `episodes/`).
        #[arg(long)]
        run: PathBuf,
        /// Where to write the refitted car (TOML).
        #[arg(long, default_value = "refit.toml")]
        out: PathBuf,
    },
}

/// Largest `--token-file` (a token is at most 128 characters).
const MAX_TOKEN_FILE: u64 = 4096;
/// Largest `--params` or `--calibration` file.
pub const MAX_PARAMS_FILE: u64 = 1 << 20;

fn fail(msg: impl std::fmt::Display) -> ! {
    eprintln!("error: {msg}");
    std::process::exit(1);
}

/// The address to listen on, and the token: loopback needs none (one may be given), anything
/// else must name an interface and have a token.
fn listen_rules(a: &Args) -> Result<(SocketAddr, Option<String>), String> {
    let addr = a
        .listen
        .to_socket_addrs()
        .map_err(|e| format!("--listen {}: {e}", a.listen))?
        .next()
        .ok_or_else(|| format!("--listen {}: no address", a.listen))?;
    let token = match &a.token_file {
        None => None,
        Some(p) => {
            let text = pilco_files::read_regular_text(p, MAX_TOKEN_FILE)
                .map_err(|e| format!("--token-file: {e}"))?;
            let t = text.trim();
            if !alphabot_protocol::valid_token(t) {
                return Err(format!(
                    "--token-file {}: the token must be 16 to 128 printable ASCII characters without spaces (it has {} characters)",
                    p.display(),
                    t.chars().count()
                ));
            }
            Some(t.to_string())
        }
    };
    // an IPv4-mapped IPv6 address is that IPv4 address ([::ffff:0.0.0.0] is every interface)
    let ip = match addr.ip() {
        std::net::IpAddr::V6(v6) => v6
            .to_ipv4_mapped()
            .map(std::net::IpAddr::V4)
            .unwrap_or(std::net::IpAddr::V6(v6)),
        v4 => v4,
    };
    if !ip.is_loopback() {
        if ip.is_unspecified() {
            return Err(format!(
                "--listen {addr}: name the one interface to listen on (e.g. 192.168.1.20:{}), not all of them",
                addr.port()
            ));
        }
        if token.is_none() {
            return Err(format!(
                "--listen {addr} is not loopback: anyone on that network could drive the car; give --token-file with a pre-shared token"
            ));
        }
    }
    Ok((addr, token))
}

fn main() {
    let a = Args::parse();
    let params = match &a.params {
        Some(p) => pilco_files::read_regular_text(p, MAX_PARAMS_FILE)
            .map_err(|e| format!("--params: {e}"))
            .and_then(|t| {
                alphabot_daemon::calibration::params_from_toml(&t, &p.display().to_string())
            })
            .unwrap_or_else(|e| fail(e)),
        None => CarParams::default(),
    };
    if a.print_params {
        match toml::to_string(&params) {
            Ok(t) => {
                print!("{t}");
                return;
            }
            Err(e) => fail(e),
        }
    }
    if !(a.dt.is_finite() && (0.01..=1.0).contains(&a.dt)) {
        fail(format!("--dt must be in [0.01, 1] s, got {}", a.dt));
    }
    if !(100..=600_000).contains(&a.idle_timeout_ms) {
        fail(format!(
            "--idle-timeout-ms must be in 100..=600000, got {}",
            a.idle_timeout_ms
        ));
    }
    if let Some(Cmd::Refit {
        calibration,
        run,
        out,
    }) = &a.cmd
    {
        alphabot_daemon::tasks::refit(&params, calibration, run, out, Config::default().u_max)
            .unwrap_or_else(|e| fail(e));
        return;
    }
    if let Some(Cmd::Optimum) = &a.cmd {
        let t = alphabot_daemon::car::best_run(&params);
        if !t.is_finite() {
            fail("no rest-to-rest run of this car stops at the target within 10 s");
        }
        println!(
            "best rest-to-rest run over {:.3} m: {t:.1} s",
            params.start - params.target
        );
        return;
    }
    let backend: Box<dyn alphabot_daemon::Backend> = match a.backend.as_str() {
        "sim" => Box::new(SimBackend::new(SimCar::new(params, a.seed), !a.fast)),
        "gpio-sim" => {
            if a.fast {
                fail("--fast: the gpio-sim backend runs in real time (its pins are timed)");
            }
            let pins = alphabot_daemon::SimPins::new(params.clone(), a.seed);
            Box::new(PinBackend::new(pins, params).unwrap_or_else(|e| fail(e)))
        }
        #[cfg(feature = "gpio")]
        "gpio" => {
            let pins = alphabot_daemon::rppal_pins::RppalPins::open().unwrap_or_else(|e| fail(e));
            Box::new(PinBackend::new(pins, params).unwrap_or_else(|e| fail(e)))
        }
        other => fail(format!(
            "unknown backend `{other}` (sim, gpio-sim{})",
            if cfg!(feature = "gpio") {
                ", gpio"
            } else {
                "; gpio needs `--features gpio`"
            }
        )),
    };
    let mut backend = backend;
    if let Some(Cmd::Calibrate { out }) = &a.cmd {
        // before the car moves: the file must be writable where asked
        alphabot_daemon::tasks::check_out(out, "calibrate --out").unwrap_or_else(|e| fail(e));
        if let Err(e) = alphabot_daemon::tasks::calibrate(backend.as_mut(), out) {
            backend.stop_motors();
            fail(e);
        }
        return;
    }
    let (addr, token) = listen_rules(&a).unwrap_or_else(|e| fail(e));
    let listener = std::net::TcpListener::bind(addr)
        .unwrap_or_else(|e| fail(format!("cannot listen on {addr}: {e}")));
    eprintln!(
        "alphabot-daemon: {} backend on {}{}",
        a.backend,
        listener
            .local_addr()
            .map(|a| a.to_string())
            .unwrap_or_default(),
        if token.is_some() {
            " (token required)"
        } else {
            ""
        }
    );
    let d = Daemon::new(
        backend,
        Config {
            dt: a.dt,
            idle_timeout: Duration::from_millis(a.idle_timeout_ms),
            token,
            stall_after: a.stall_after,
            drop_after: a.drop_after,
            panic_after: a.panic_after,
            ..Config::default()
        },
    );
    d.spawn_control_loop();
    let d2 = d.clone();
    d.guarded("server", move || d2.run(listener));
}
