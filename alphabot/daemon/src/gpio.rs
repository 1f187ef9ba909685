//! The `gpio` backend: the car through its pins ([`Pins`]) — the L298P motor driver, the
//! HC-SR04 ultrasonic ranger and the two wheel encoders. The same code runs on the Pi (rppal)
//! and, in tests and `--backend gpio-sim`, against the simulated pin layer. It knows no truth:
//! the emergency stop works from the ultrasonic range alone, as on the car.

use crate::backend::Backend;
use crate::car::{CarParams, Reading};
use crate::pins::{DIR, ECHO, EN, ENCODERS, PWM_HZ, PinError, Pins, SOUND, TRIG};
use std::time::Duration;

/// How long the echo may take: its rise (the HC-SR04 answers within ~0.5 ms of the trigger)
/// and its end (25 ms is a 4.3 m round trip).
const ECHO_WAIT: Duration = Duration::from_millis(25);
/// Time before the end of a period at which the range is measured.
const RANGE_LEAD: Duration = Duration::from_millis(25);

pub struct PinBackend<P: Pins> {
    p: CarParams,
    pins: P,
    /// Encoder counts at the last period's end, and when they were read (the pins' clock).
    last: [u64; 2],
    last_read: Duration,
    /// Motors shorted (emergency stop) until a non-zero duty.
    braking: bool,
}

impl<P: Pins> PinBackend<P> {
    /// Take over the pins: motors off (direction inputs low, enables at 0), trigger low.
    pub fn new(mut pins: P, p: CarParams) -> Result<Self, String> {
        for pin in DIR.into_iter().chain([TRIG]) {
            pins.write(pin, false).map_err(|e| e.to_string())?;
        }
        for pin in EN {
            pins.pwm(pin, PWM_HZ, 0.0).map_err(|e| e.to_string())?;
        }
        let last = ENCODERS.map(|pin| pins.edges(pin).count);
        let last_read = pins.now();
        Ok(PinBackend {
            p,
            pins,
            last,
            last_read,
            braking: false,
        })
    }

    /// The pin layer (tests reach the simulated car through it).
    pub fn pins(&self) -> &P {
        &self.pins
    }

    /// Drive both motors at `duty` in [-1, 1]: the direction inputs by its sign, the enables'
    /// PWM by its size. Zero coasts (both direction inputs low). A pin that cannot be set
    /// leaves the motors coasting and is the error.
    fn drive(&mut self, duty: f64) -> Result<(), String> {
        if self.braking && duty == 0.0 {
            return Ok(());
        }
        self.braking = false;
        let duty = if duty.is_finite() {
            duty.clamp(-1.0, 1.0)
        } else {
            0.0
        };
        let r = (|| {
            for (i, pin) in DIR.into_iter().enumerate() {
                // even index (IN1, IN3) = forward, odd (IN2, IN4) = back
                let high = duty != 0.0 && ((i % 2 == 0) == (duty > 0.0));
                self.pins.write(pin, high)?;
            }
            for pin in EN {
                self.pins.pwm(pin, PWM_HZ, duty.abs())?;
            }
            Ok::<(), PinError>(())
        })();
        r.map_err(|e| {
            self.coast();
            format!("{} pins: {e}; the motors were cut", self.pins.name())
        })
    }

    /// Motors off whatever failed: every direction input low, enables at 0 (best effort).
    fn coast(&mut self) {
        for pin in DIR {
            let _ = self.pins.write(pin, false);
        }
        for pin in EN {
            let _ = self.pins.pwm(pin, PWM_HZ, 0.0);
        }
    }

    /// One ultrasonic measurement (m): a 15 µs trigger, then the echo's width from its edges'
    /// times; None when no complete echo comes within [`ECHO_WAIT`].
    fn range(&mut self) -> Option<f64> {
        let t0 = self.pins.now();
        self.pins.write(TRIG, true).ok()?;
        self.pins.sleep(Duration::from_micros(15));
        self.pins.write(TRIG, false).ok()?;
        loop {
            if let (Some(rise), Some(fall)) = self.pins.pulse(ECHO, t0) {
                return Some((fall - rise).as_secs_f64() * SOUND / 2.0);
            }
            if self.pins.now().saturating_sub(t0) > ECHO_WAIT {
                return None;
            }
            self.pins.sleep(Duration::from_micros(250));
        }
    }

    /// Encoder ticks since the last call, each wheel's time since its last edge, and the time
    /// since the last call (s).
    fn ticks(&mut self) -> ([u64; 2], [Option<f64>; 2], f64) {
        let now = self.pins.now();
        let e = ENCODERS.map(|pin| self.pins.edges(pin));
        let ticks = [0, 1].map(|w| e[w].count.saturating_sub(self.last[w]));
        self.last = [e[0].count, e[1].count];
        let elapsed = now.saturating_sub(self.last_read).as_secs_f64();
        self.last_read = now;
        let age = e.map(|e| e.last.map(|t| now.saturating_sub(t).as_secs_f64()));
        (ticks, age, elapsed)
    }

    fn reading(&mut self, range: Option<f64>) -> Reading {
        let (ticks, edge_age, elapsed) = self.ticks();
        Reading {
            range,
            ticks,
            edge_age,
            elapsed: Some(elapsed),
            truth: (f64::NAN, f64::NAN),
        }
    }

    /// Wait until no encoder edge for 0.5 s (at most 5 s).
    fn wait_still(&mut self) {
        let t1 = self.pins.now();
        let mut still = t1;
        let mut seen = self.last;
        while self.pins.now() - still < Duration::from_millis(500)
            && self.pins.now() - t1 < Duration::from_secs(5)
        {
            self.pins.sleep(Duration::from_millis(50));
            let now = ENCODERS.map(|pin| self.pins.edges(pin).count);
            if now != seen {
                seen = now;
                still = self.pins.now();
            }
        }
    }
}

impl<P: Pins> Backend for PinBackend<P> {
    fn name(&self) -> &'static str {
        "gpio"
    }
    fn params(&self) -> &CarParams {
        &self.p
    }
    fn period(&mut self, duty: f64, dt: f64) -> Result<Reading, String> {
        let t0 = self.pins.now();
        let dt = Duration::from_secs_f64(dt);
        self.drive(duty)?;
        let sleep = dt.saturating_sub(self.pins.now() - t0 + RANGE_LEAD);
        self.pins.sleep(sleep);
        let range = self.range();
        let left = dt.saturating_sub(self.pins.now() - t0);
        self.pins.sleep(left);
        Ok(self.reading(range))
    }
    fn sense(&mut self) -> Reading {
        let range = self.range();
        Reading::between_periods(range, (f64::NAN, f64::NAN))
    }
    fn stop_motors(&mut self) {
        self.braking = false;
        self.coast();
    }
    fn brake(&mut self) {
        // both direction inputs high with the enable on: the motor shorted
        self.braking = true;
        let r = (|| {
            for pin in DIR {
                self.pins.write(pin, true)?;
            }
            for pin in EN {
                self.pins.pwm(pin, PWM_HZ, 1.0)?;
            }
            Ok::<(), PinError>(())
        })();
        if r.is_err() {
            self.braking = false;
            self.coast();
        }
    }
    /// Drive back to the start by the ultrasonic range (speed by the motor model, slower near
    /// it), stop within 1 cm, wait until still. Errors: no range, or not there within 30 s.
    fn return_to_start(&mut self, _seed: u64) -> Result<Reading, String> {
        let t0 = self.pins.now();
        let mut misses = 0;
        loop {
            let Some(r) = self.range() else {
                misses += 1;
                if misses >= 10 {
                    self.coast();
                    return Err("the ultrasonic ranger does not answer (10 pings)".into());
                }
                self.drive(0.0)?;
                continue;
            };
            misses = 0;
            let err = self.p.start - r; // > 0: ahead of the start, so back up
            if err.abs() < 0.01 {
                break;
            }
            if self.pins.now() - t0 > Duration::from_secs(30) {
                self.coast();
                return Err(format!(
                    "could not return to the start within 30 s (range {r:.3} m, start {:.3} m)",
                    self.p.start
                ));
            }
            let speed = (0.8 * err.abs()).clamp(0.05, 0.3);
            let duty = (self.p.hold_duty(speed) + 0.05).min(0.6);
            self.drive(-err.signum() * duty)?;
            self.pins.sleep(Duration::from_millis(40));
        }
        self.drive(0.0)?;
        self.wait_still();
        let range = self.range();
        let _ = self.ticks();
        Ok(Reading::between_periods(range, (f64::NAN, f64::NAN)))
    }
    fn has_truth(&self) -> bool {
        false
    }
}
