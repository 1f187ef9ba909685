//! The AlphaBot car daemon: runs the 10 Hz control loop on the car (or its simulation), reads
//! the sensors, drives the motors, stops them when commands stop arriving or the wall is near,
//! and returns the car to the start between episodes. See `alphabot-protocol` for the protocol.

pub mod backend;
pub mod calibrate;
pub mod calibrate_fit;
pub mod calibration;
pub mod car;
pub mod car_params;
pub mod control;
pub mod daemon;
pub mod gpio;
pub mod handler;
mod lines;
pub mod pins;
pub mod refit;
#[cfg(feature = "gpio")]
pub mod rppal_pins;
pub mod server;
pub mod sim_pins;
pub mod tasks;

/// Largest calibration or episode file a command reads.
pub const MAX_INPUT: u64 = 64 << 20;

pub use backend::{Backend, SimBackend};
pub use car::{CarParams, SimCar};
pub use daemon::{Config, Daemon};
pub use gpio::PinBackend;
pub use sim_pins::SimPins;

/// Start a simulated daemon on `addr` (e.g. 127.0.0.1:0) in a background thread; returns the
/// bound address. For tests and the `--fast` simulated mode.
pub fn spawn_sim(
    addr: &str,
    params: CarParams,
    cfg: Config,
    realtime: bool,
    seed: u64,
) -> std::io::Result<std::net::SocketAddr> {
    let listener = std::net::TcpListener::bind(addr)?;
    let local = listener.local_addr()?;
    let d = Daemon::new(
        Box::new(SimBackend::new(SimCar::new(params, seed), realtime)),
        cfg,
    );
    d.spawn_control_loop();
    std::thread::spawn(move || d.run(listener));
    Ok(local)
}

/// Start a daemon with the `gpio` backend on the simulated pin layer (real time) on `addr`;
/// returns the bound address and the pin layer (whose world holds the car's true state).
pub fn spawn_pins_sim(
    addr: &str,
    params: CarParams,
    cfg: Config,
    seed: u64,
) -> std::io::Result<(std::net::SocketAddr, SimPins)> {
    let pins = SimPins::new(params.clone(), seed);
    let backend = PinBackend::new(pins.clone(), params).map_err(std::io::Error::other)?;
    let listener = std::net::TcpListener::bind(addr)?;
    let local = listener.local_addr()?;
    let d = Daemon::new(Box::new(backend), cfg);
    d.spawn_control_loop();
    std::thread::spawn(move || d.run(listener));
    Ok((local, pins))
}
