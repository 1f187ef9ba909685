use alphabot_daemon::{CarParams, Config, Daemon, SimBackend, SimCar};
use clap::Parser;
use std::path::PathBuf;

/// The AlphaBot car daemon (protocol pilco-alphabot/1 over TCP).
#[derive(Parser, Debug)]
#[command(name = "alphabot-daemon", version)]
struct Args {
    /// Address to listen on.
    #[arg(long, default_value = "0.0.0.0:7777")]
    listen: String,
    /// `sim` (a simulated car) or `gpio` (the Raspberry Pi; needs the `gpio` feature).
    #[arg(long, default_value = "sim")]
    backend: String,
    /// Car, sensor and track parameters (TOML; every field optional).
    #[arg(long)]
    params: Option<PathBuf>,
    /// Simulated backend: run as fast as commands arrive instead of at 10 Hz wall-clock time.
    #[arg(long)]
    fast: bool,
    /// Control period (s).
    #[arg(long, default_value_t = 0.1)]
    dt: f64,
    /// Seed of the simulated car's noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Fault injection (tests): stop answering after this many STEPs of an episode.
    #[arg(long)]
    stall_after: Option<u64>,
    /// Fault injection (tests): drop the connection after this many STEPs.
    #[arg(long)]
    drop_after: Option<u64>,
    /// Print the car parameters (the defaults, or those of --params) as TOML and exit.
    #[arg(long)]
    print_params: bool,
}

fn main() {
    let a = Args::parse();
    let params = match &a.params {
        Some(p) => match std::fs::read_to_string(p)
            .map_err(|e| format!("{}: {e}", p.display()))
            .and_then(|t| CarParams::from_toml(&t, &p.display().to_string()))
        {
            Ok(p) => p,
            Err(e) => {
                eprintln!("error: {e}");
                std::process::exit(1);
            }
        },
        None => CarParams::default(),
    };
    if a.print_params {
        match toml::to_string(&params) {
            Ok(t) => {
                print!("{t}");
                return;
            }
            Err(e) => {
                eprintln!("error: {e}");
                std::process::exit(1);
            }
        }
    }
    if !(a.dt > 0.0) {
        eprintln!("error: --dt must be > 0");
        std::process::exit(1);
    }
    let backend: Box<dyn alphabot_daemon::Backend> = match a.backend.as_str() {
        "sim" => Box::new(SimBackend {
            car: SimCar::new(params, a.seed),
            realtime: !a.fast,
        }),
        #[cfg(feature = "gpio")]
        "gpio" => match alphabot_daemon::backend::gpio::GpioBackend::open(params) {
            Ok(b) => Box::new(b),
            Err(e) => {
                eprintln!("error: {e}");
                std::process::exit(1);
            }
        },
        other => {
            eprintln!(
                "error: unknown backend `{other}` (sim{})",
                if cfg!(feature = "gpio") {
                    ", gpio"
                } else {
                    "; gpio needs `--features gpio`"
                }
            );
            std::process::exit(1);
        }
    };
    let listener = match std::net::TcpListener::bind(&a.listen) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("error: cannot listen on {}: {e}", a.listen);
            std::process::exit(1);
        }
    };
    eprintln!(
        "alphabot-daemon: {} backend on {}",
        a.backend,
        listener
            .local_addr()
            .map(|a| a.to_string())
            .unwrap_or_default()
    );
    let d = Daemon::new(
        backend,
        Config {
            dt: a.dt,
            stall_after: a.stall_after,
            drop_after: a.drop_after,
            ..Config::default()
        },
    );
    d.spawn_watchdog();
    d.run(listener);
}
