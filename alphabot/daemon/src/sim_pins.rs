//! A simulated pin layer: the car model ([`SimCar`]) driven by the motor pins as an L298P
//! drives the motors, producing the encoder edges and the ultrasonic echo pulses the `gpio`
//! backend reads — in real time (the physics catches up to the wall clock on every access, in
//! 0.5 ms steps), with the model's sensor noise and dropouts. The backend's code thus runs
//! against it unchanged; tests see the car's true state through [`SimPins::car`].

use crate::car::{CarParams, SimCar};
use crate::pins::{DIR, ECHO, EN, ENCODERS, Edges, OUTPUTS, PinError, Pins, SOUND, TRIG, pulse_in};
use pilco_gauss::rng::Rng;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// Physics step (s).
const H: f64 = 5e-4;
/// Delay from the trigger's fall to the echo's rise (HC-SR04: about 0.45 ms).
const ECHO_DELAY: Duration = Duration::from_micros(450);

/// The simulated world behind the pins.
pub struct World {
    pub car: SimCar,
    epoch: Instant,
    /// Time up to which the physics has run.
    at: Duration,
    levels: [bool; 32],
    duty: [f64; 32],
    edges: [Edges; 2],
    /// Echo edges `(time, rising)`, future ones included (read only up to now).
    echo: Vec<(Duration, bool)>,
    trig_high: bool,
    rng: Rng,
    /// Pins the tests make fail (every write or PWM on them errors).
    pub broken: Vec<u8>,
}

impl World {
    /// The L298P: per motor, drive `+duty`/`-duty` with one direction input high, coast with
    /// both low, short (brake) with both high and the enable on. Returns the mean drive of the
    /// two motors and whether both brake.
    fn motor_duty(&self) -> (f64, bool) {
        let mut sum = 0.0;
        let mut braking = 0;
        for m in 0..2 {
            let (fwd, back) = (
                self.levels[DIR[2 * m] as usize],
                self.levels[DIR[2 * m + 1] as usize],
            );
            let en = self.duty[EN[m] as usize];
            match (fwd, back) {
                (true, false) => sum += en,
                (false, true) => sum -= en,
                (true, true) if en > 0.0 => braking += 1,
                _ => {}
            }
        }
        (sum / 2.0, braking == 2)
    }

    /// Run the physics up to now under the pins' state.
    fn catch_up(&mut self) -> Duration {
        let now = self.epoch.elapsed();
        let (duty, braking) = self.motor_duty();
        while self.at + Duration::from_secs_f64(H) <= now {
            if braking {
                self.car.brake();
            } else {
                self.car.release_brake();
            }
            let r = self.car.advance(if braking { 0.0 } else { duty }, H);
            self.at += Duration::from_secs_f64(H);
            for w in 0..2 {
                if r.ticks[w] > 0 {
                    self.edges[w].count += r.ticks[w];
                    self.edges[w].last = Some(self.at);
                }
            }
        }
        now
    }

    /// The trigger fell at `t`: schedule the echo for the wall's distance now (with the model's
    /// noise; nothing on a dropout).
    fn ping(&mut self, t: Duration) {
        let p = &self.car.p;
        if self.rng.uniform() < p.ultrasonic_dropout {
            return;
        }
        let d = (self.car.wall() + p.ultrasonic_std * self.rng.normal()).max(0.02);
        let rise = t + ECHO_DELAY;
        self.echo
            .retain(|(e, _)| *e + Duration::from_millis(100) > t);
        self.echo.push((rise, true));
        self.echo
            .push((rise + Duration::from_secs_f64(2.0 * d / SOUND), false));
    }

    fn check(&self, pin: u8) -> Result<(), PinError> {
        if !OUTPUTS.contains(&pin) {
            return Err(PinError {
                pin,
                message: "not an output of the AlphaBot pin map".into(),
            });
        }
        if self.broken.contains(&pin) {
            return Err(PinError {
                pin,
                message: "simulated pin failure".into(),
            });
        }
        Ok(())
    }
}

/// The simulated pin layer; clones share the world.
#[derive(Clone)]
pub struct SimPins {
    world: Arc<Mutex<World>>,
}

impl SimPins {
    pub fn new(p: CarParams, seed: u64) -> Self {
        SimPins {
            world: Arc::new(Mutex::new(World {
                car: SimCar::new(p, seed),
                epoch: Instant::now(),
                at: Duration::ZERO,
                levels: [false; 32],
                duty: [0.0; 32],
                edges: [Edges::default(); 2],
                echo: Vec::new(),
                trig_high: false,
                rng: Rng::new(seed ^ 0x5eed_ec40),
                broken: Vec::new(),
            })),
        }
    }

    /// The world, caught up to now (tests read the true state and break pins through it).
    pub fn car(&self) -> MutexGuard<'_, World> {
        let mut w = self.lock();
        w.catch_up();
        w
    }

    fn lock(&self) -> MutexGuard<'_, World> {
        self.world.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl Pins for SimPins {
    fn name(&self) -> &'static str {
        "sim"
    }
    fn write(&mut self, pin: u8, high: bool) -> Result<(), PinError> {
        let mut w = self.lock();
        let now = w.catch_up();
        w.check(pin)?;
        if pin == TRIG {
            if w.trig_high && !high {
                w.ping(now);
            }
            w.trig_high = high;
        }
        w.levels[pin as usize] = high;
        Ok(())
    }
    fn pwm(&mut self, pin: u8, hz: f64, duty: f64) -> Result<(), PinError> {
        let mut w = self.lock();
        w.catch_up();
        w.check(pin)?;
        if !(hz.is_finite() && hz > 0.0 && duty.is_finite()) {
            return Err(PinError {
                pin,
                message: format!("PWM {hz} Hz at duty {duty}"),
            });
        }
        w.duty[pin as usize] = duty.clamp(0.0, 1.0);
        Ok(())
    }
    fn now(&mut self) -> Duration {
        self.lock().catch_up()
    }
    fn edges(&mut self, pin: u8) -> Edges {
        let mut w = self.lock();
        w.catch_up();
        match ENCODERS.iter().position(|&e| e == pin) {
            Some(i) => w.edges[i],
            None => Edges::default(),
        }
    }
    fn pulse(&mut self, pin: u8, after: Duration) -> (Option<Duration>, Option<Duration>) {
        let mut w = self.lock();
        let now = w.catch_up();
        if pin != ECHO {
            return (None, None);
        }
        let seen: Vec<(Duration, bool)> = w.echo.iter().copied().filter(|e| e.0 <= now).collect();
        pulse_in(&seen, after)
    }
}
