//! The daemon's `gpio` backend through the simulated pin layer, in real time on loopback: the
//! L298P's direction and PWM pins drive the car model, which produces the encoder edges and
//! the ultrasonic echo pulses the backend times — the same episode, watchdog and emergency-stop
//! tests as for the `sim` backend, plus a pin that fails mid-episode. The backend knows no
//! truth: the tests read it from the pin layer's world.

use alphabot_daemon::backend::Estimator;
use alphabot_daemon::car::Reading;
use alphabot_daemon::pins::ENA;
use alphabot_daemon::{
    Backend, CarParams, Config, PinBackend, SimBackend, SimCar, SimPins, spawn_pins_sim,
};
use pilco_host::bindings::types::{Setting, SettingValue};
use pilco_tests::car::{Client, bridge, one_step_then_status, short_track};
use std::net::SocketAddr;
use std::time::Duration;

fn daemon(params: CarParams, cfg: Config) -> (SocketAddr, SimPins) {
    spawn_pins_sim("127.0.0.1:0", params, cfg, 7).unwrap()
}

fn address(addr: SocketAddr) -> Vec<Setting> {
    vec![Setting {
        key: "address".into(),
        value: SettingValue::Text(addr.to_string()),
    }]
}

/// The car's true distance from the start and velocity.
fn truth(pins: &SimPins) -> (f64, f64) {
    let w = pins.car();
    (w.car.x, w.car.v)
}

#[test]
fn an_episode_through_the_pin_layer() {
    let (addr, pins) = daemon(CarParams::default(), Config::default());
    let mut p = bridge(addr, &address(addr));
    let o = p.reset(1, 0).unwrap();
    assert!(o.state[0].abs() < 0.03, "{:?}", o.state);
    assert!(o.truth.is_none(), "the gpio backend knows no truth");
    let mut worst: f64 = 0.0;
    let (mut x0, mut furthest) = (0.0, 0.0_f64);
    for k in 0..14 {
        let o = p.step(&[if k < 7 { 2.0 } else { -2.0 }]).unwrap();
        let (x, _) = truth(&pins);
        // the encoders measure the period's mean speed while the car drives forward (the
        // first period's is a tick count: edge timing needs two edges; when the car reverses
        // the unsigned ticks take their sign from the motor model, checked by position only)
        let mean = (x - x0) / 0.1;
        x0 = x;
        worst = worst.max((o.state[0] - x).abs());
        furthest = furthest.max(x);
        assert!(
            (o.state[0] - x).abs() < 0.08 && !(1..7).contains(&k)
                || (o.state[1] - mean).abs() < 0.12,
            "step {k}: estimate {:?} vs truth x = {x:.3}, mean speed {mean:.3}",
            o.state
        );
    }
    assert!(furthest > 0.4, "the car moved: {furthest}");
    p.stop().unwrap();
    // the next episode starts at the start: the backend drove back by the ultrasonic range
    let o = p.reset(2, 1).unwrap();
    let (x, v) = truth(&pins);
    assert!(x.abs() < 0.03 && v.abs() < 0.01, "back at ({x}, {v})");
    assert!(o.state[0].abs() < 0.03, "{:?}", o.state);
    p.stop().unwrap();
    eprintln!("largest position error of the estimate: {worst:.3} m");
}

#[test]
fn the_watchdog_cuts_the_motor_pins_when_commands_stop() {
    let (addr, pins) = daemon(CarParams::default(), Config::default());
    let mut c = Client::connect(addr);
    for cmd in ["HELLO 1", "RESET 1", "STEP 0 2", "STEP 1 2"] {
        let r = c.ask(cmd);
        assert!(!r.starts_with("ERR"), "{cmd}: {r}");
    }
    assert!(c.ask("STATUS").contains("motors=running"));
    std::thread::sleep(Duration::from_millis(500));
    let st = c.ask("STATUS");
    assert!(
        st.contains("motors=stopped") && st.contains("watchdog-trips=1"),
        "{st}"
    );
    // the motors coast: the car comes to rest on its own
    std::thread::sleep(Duration::from_millis(700));
    let (x, v) = truth(&pins);
    assert!(v.abs() < 1e-3 && x > 0.0, "at ({x}, {v})");
}

#[test]
fn the_emergency_stop_brakes_short_of_the_wall_from_the_range_alone() {
    let (addr, pins) = daemon(CarParams::default(), Config::default());
    let mut p = bridge(addr, &address(addr));
    p.reset(1, 0).unwrap();
    let mut first = None;
    for k in 0..40 {
        let o = p.step(&[2.0]).unwrap();
        if o.halted && first.is_none() {
            first = Some(k);
        }
        if first.is_some() {
            assert!(o.halted, "halted stays set until the next reset (step {k})");
        }
    }
    let first = first.expect("the emergency stop came");
    let w = pins.car();
    let wall = w.car.p.start;
    assert!(
        !w.car.bumped && w.car.x < wall && w.car.v.abs() < 1e-3,
        "stopped short of the wall at rest: x = {} of {wall}, v = {} (halted from step {first})",
        w.car.x,
        w.car.v
    );
    // braking was due before the car was inside e-stop: it ends near that distance or further
    assert!(
        wall - w.car.x > 0.5 * w.car.p.e_stop,
        "stopped only {:.3} m short of the wall",
        wall - w.car.x
    );
    eprintln!(
        "stopped {:.3} m short of the wall (halted from step {first})",
        wall - w.car.x
    );
    drop(w);
    p.stop().unwrap();
    let o = p.reset(1, 1).unwrap();
    assert!(!o.halted, "{o:?}");
}

#[test]
fn the_emergency_stop_acts_between_steps_through_the_pins() {
    let (params, cfg) = short_track();
    let (addr, pins) = daemon(params, cfg);
    let st = one_step_then_status(addr);
    assert!(
        st.contains("estop=true") && st.contains("watchdog-trips=0"),
        "{st}"
    );
    std::thread::sleep(Duration::from_millis(300));
    assert!(!pins.car().car.bumped, "braked before the wall");
}

#[test]
fn a_pin_that_fails_mid_episode_cuts_the_motors_and_ends_the_episode() {
    let (addr, pins) = daemon(CarParams::default(), Config::default());
    let mut c = Client::connect(addr);
    for cmd in ["HELLO 1", "RESET 1", "STEP 0 2", "STEP 1 2"] {
        let r = c.ask(cmd);
        assert!(!r.starts_with("ERR"), "{cmd}: {r}");
    }
    pins.car().broken.push(ENA);
    let r = c.ask("STEP 2 2");
    assert!(
        r.starts_with("ERR hardware") && r.contains(&format!("GPIO {ENA}")),
        "{r}"
    );
    let st = c.ask("STATUS");
    assert!(
        st.contains("motors=stopped") && st.contains("episode=false"),
        "{st}"
    );
    assert!(c.ask("STEP 3 2").starts_with("ERR out-of-order"));
    std::thread::sleep(Duration::from_millis(600));
    let (_, v) = truth(&pins);
    assert!(v.abs() < 1e-3, "the car came to rest: v = {v}");
}

/// Drive `b` at a constant duty in periods of 50 ms, every third one late by 30 ms (a command
/// that came late, a stalled thread: the car drives on meanwhile), and return the largest
/// relative error of the estimator's speed against `truth` once the car cruises.
fn speed_error_with_late_periods(
    b: &mut dyn Backend,
    p: &CarParams,
    truth: &dyn Fn(&Reading) -> f64,
) -> f64 {
    let (dt, duty) = (0.05, 0.5);
    b.return_to_start(1).unwrap();
    let mut est = Estimator::default();
    let mut worst: f64 = 0.0;
    for k in 0..24 {
        if k % 3 == 2 {
            std::thread::sleep(Duration::from_millis(30));
        }
        let r = b.period(duty, dt).unwrap();
        est.update(&r, p, dt, duty);
        let v = truth(&r);
        if k >= 9 {
            worst = worst.max((est.v - v).abs() / v);
        }
    }
    b.stop_motors();
    worst
}

/// The estimator's clock is the backend's: a period that overran counts its ticks over the
/// time it really took (the calibration once read a top speed 9 % high, from one late period).
#[test]
fn a_period_that_overruns_does_not_read_as_a_faster_car() {
    let p = CarParams::default();
    let pins = SimPins::new(p.clone(), 7);
    let mut b = PinBackend::new(pins.clone(), p.clone()).unwrap();
    let through_pins = speed_error_with_late_periods(&mut b, &p, &|_| truth(&pins).1);
    let mut b = SimBackend::new(SimCar::new(p.clone(), 7), true);
    let simulated = speed_error_with_late_periods(&mut b, &p, &|r| r.truth.1);
    eprintln!("largest speed error: through the pins {through_pins:.3}, simulated {simulated:.3}");
    assert!(
        through_pins < 0.06 && simulated < 0.06,
        "speed off by {through_pins:.3} (pins), {simulated:.3} (sim) of the true speed"
    );
}
