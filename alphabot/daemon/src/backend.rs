//! The car behind the daemon: the simulated car or the Raspberry Pi's GPIO (feature `gpio`),
//! and the state estimate both report (position from the ultrasonic range fused with wheel
//! odometry, velocity from the encoders).

use crate::car::{CarParams, Reading, SimCar};
use std::time::{Duration, Instant};

/// A car the control loop drives.
pub trait Backend: Send {
    fn name(&self) -> &'static str;
    fn params(&self) -> &CarParams;
    /// Apply `duty` in [-1, 1] for one control period of `dt` seconds and read the sensors.
    fn period(&mut self, duty: f64, dt: f64) -> Reading;
    /// Read the range (and the truth, simulated) between periods, for the emergency stop; the
    /// motors keep what they were given. Encoder ticks are left for the next period.
    fn sense(&mut self) -> Reading;
    /// Cut the motors now.
    fn stop_motors(&mut self);
    /// Stop as fast as possible (motors shorted): the emergency stop.
    fn brake(&mut self) {
        self.stop_motors();
    }
    /// Drive slowly back to the start position, wait until still; `seed` fixes the noise of the
    /// next episode (simulated backend).
    fn return_to_start(&mut self, seed: u64) -> Result<Reading, String>;
    /// Whether the noise-free state is known (simulation).
    fn has_truth(&self) -> bool;
}

/// The simulated car; `realtime` paces the control loop at the wall clock, and the car then
/// keeps moving between periods under the last duty as a real one does (else it advances only
/// in periods, as fast as the commands come, for tests).
pub struct SimBackend {
    pub car: SimCar,
    pub realtime: bool,
    /// Duty the motors were last given, and when the car was last advanced (realtime).
    duty: f64,
    last: Option<Instant>,
    /// Encoder ticks of the motion between periods, reported with the next period.
    pending: [u64; 2],
}

impl SimBackend {
    pub fn new(car: SimCar, realtime: bool) -> Self {
        SimBackend {
            car,
            realtime,
            duty: 0.0,
            last: None,
            pending: [0, 0],
        }
    }

    /// Realtime: advance the car from the last update to now under the current duty.
    fn catch_up(&mut self) {
        if !self.realtime {
            return;
        }
        let now = Instant::now();
        if let Some(last) = self.last {
            let mut left = now.duration_since(last).as_secs_f64();
            while left > 1e-6 {
                let h = left.min(0.01);
                let r = self.car.advance(self.duty, h);
                self.pending[0] += r.ticks[0];
                self.pending[1] += r.ticks[1];
                left -= h;
            }
        }
        self.last = Some(now);
    }
}

impl Backend for SimBackend {
    fn name(&self) -> &'static str {
        "sim"
    }
    fn params(&self) -> &CarParams {
        &self.car.p
    }
    fn period(&mut self, duty: f64, dt: f64) -> Reading {
        self.catch_up();
        let t0 = Instant::now();
        self.duty = duty;
        let mut r = self.car.advance(duty, dt);
        r.ticks[0] += std::mem::take(&mut self.pending[0]);
        r.ticks[1] += std::mem::take(&mut self.pending[1]);
        if self.realtime {
            let left = Duration::from_secs_f64(dt).saturating_sub(t0.elapsed());
            std::thread::sleep(left);
            self.last = Some(Instant::now());
        }
        r
    }
    fn sense(&mut self) -> Reading {
        self.catch_up();
        Reading {
            range: Some(self.car.wall()),
            ticks: [0, 0],
            edge_age: [None; 2],
            truth: (self.car.x, self.car.v),
        }
    }
    fn stop_motors(&mut self) {
        self.catch_up();
        self.duty = 0.0;
    }
    fn brake(&mut self) {
        self.catch_up();
        self.duty = 0.0;
        self.car.brake();
    }
    fn return_to_start(&mut self, seed: u64) -> Result<Reading, String> {
        // Creep back at low duty (a P controller on the distance), then settle.
        let mut sim_time: f64 = 0.0;
        while (self.car.x.abs() > 0.01 || self.car.v.abs() > 0.01) && sim_time < 60.0 {
            let duty = (-2.0 * self.car.x).clamp(-0.35, 0.35) - 0.1 * self.car.v;
            let duty = if duty.abs() < 0.14 && self.car.x.abs() > 0.01 {
                0.14 * duty.signum()
            } else {
                duty
            };
            self.car.advance(duty, 0.05);
            sim_time += 0.05;
        }
        if self.realtime {
            std::thread::sleep(Duration::from_secs_f64(sim_time.min(20.0)));
        }
        self.car.place_at_start(seed);
        self.duty = 0.0;
        self.pending = [0, 0];
        self.last = self.realtime.then(Instant::now);
        Ok(Reading {
            range: Some(self.car.wall()),
            ticks: [0, 0],
            edge_age: [None; 2],
            truth: (0.0, 0.0),
        })
    }
    fn has_truth(&self) -> bool {
        true
    }
}

/// Position and velocity estimate from the readings.
#[derive(Clone, Debug, Default)]
pub struct Estimator {
    pub x: f64,
    pub v: f64,
    /// Time since the reset (s).
    t: f64,
    /// Per wheel: time of its last encoder edge, and its speed estimate (m/s, unsigned).
    edge: [Option<f64>; 2],
    speed: [f64; 2],
}

impl Estimator {
    /// Start of an episode: at the start position, at rest.
    pub fn reset(&mut self) {
        *self = Estimator::default();
    }

    /// Update with one period's reading under `duty`. Speed per wheel from the edge timing: n
    /// ticks between the previous period's last edge and this period's last edge; without an
    /// edge this period, the speed can be at most one tick over the time since the last edge.
    /// Encoders count without direction: the sign comes from the motor model's prediction.
    pub fn update(&mut self, r: &Reading, p: &CarParams, dt: f64, duty: f64) {
        let predicted = p.predict_velocity(self.v, duty, dt);
        let direction = if predicted.abs() > 1e-3 {
            predicted.signum()
        } else if self.v != 0.0 {
            self.v.signum()
        } else {
            1.0
        };
        self.t += dt;
        let tick = p.tick();
        for w in 0..2 {
            let n = r.ticks[w] as f64;
            let edge = r.edge_age[w].map(|a| self.t - a);
            self.speed[w] = match (n > 0.0, self.edge[w], edge) {
                (true, Some(prev), Some(now)) if now - prev > 1e-4 => n * tick / (now - prev),
                (true, _, _) => n * tick / dt,
                (false, Some(prev), _) => self.speed[w].min(tick / (self.t - prev)),
                (false, None, _) => 0.0,
            };
            if n > 0.0 {
                self.edge[w] = edge.or(Some(self.t));
            }
        }
        let ds = (r.ticks[0] + r.ticks[1]) as f64 / 2.0 * tick * direction;
        self.v = (self.speed[0] + self.speed[1]) / 2.0 * direction;
        let odo = self.x + ds;
        self.x = match r.range {
            // complementary filter: odometry for the short term, the range for the long term
            Some(range) => 0.7 * odo + 0.3 * (p.start - range),
            None => odo,
        };
    }
}

#[cfg(feature = "gpio")]
pub mod gpio {
    //! The Raspberry Pi backend (rppal). AlphaBot pin map (BCM numbering), from Waveshare's
    //! AlphaBot demo code (`AlphaBot.py`: `in1=12, in2=13, ena=6, in3=20, in4=21, enb=26`;
    //! `Ultrasonic_Ranging.py`: `TRIG = 22, ECHO = 27`) and AlphaBot encoder scripts
    //! (`cntl = 7, cntr = 8`, the LM393 photo-interrupter speed sensors):
    //!
    //! | signal | BCM | use |
    //! |---|---|---|
    //! | IN1, IN2 | 12, 13 | left motor direction (L298P) |
    //! | ENA | 6 | left motor enable / PWM |
    //! | IN3, IN4 | 20, 21 | right motor direction |
    //! | ENB | 26 | right motor enable / PWM |
    //! | TRIG, ECHO | 22, 27 | HC-SR04 ultrasonic ranger (facing the wall) |
    //! | CNTL, CNTR | 7, 8 | left / right wheel encoders |

    use super::Backend;
    use crate::car::{CarParams, Reading};
    use rppal::gpio::{Gpio, InputPin, OutputPin, Trigger};
    use std::sync::Arc;
    use std::sync::atomic::{AtomicU64, Ordering};
    use std::time::{Duration, Instant};

    pub const IN1: u8 = 12;
    pub const IN2: u8 = 13;
    pub const ENA: u8 = 6;
    pub const IN3: u8 = 20;
    pub const IN4: u8 = 21;
    pub const ENB: u8 = 26;
    pub const TRIG: u8 = 22;
    pub const ECHO: u8 = 27;
    pub const CNTL: u8 = 7;
    pub const CNTR: u8 = 8;
    const PWM_HZ: f64 = 500.0;

    pub struct GpioBackend {
        p: CarParams,
        dir: [OutputPin; 4],
        en: [OutputPin; 2],
        trig: OutputPin,
        echo: InputPin,
        _enc: [InputPin; 2],
        counts: [Arc<AtomicU64>; 2],
        edges: [Arc<AtomicU64>; 2],
        base: Instant,
        last: [u64; 2],
        duty: f64,
        /// Motors shorted (emergency stop) until a non-zero duty.
        braking: bool,
    }

    impl GpioBackend {
        pub fn open(p: CarParams) -> Result<Self, String> {
            let g = Gpio::new().map_err(|e| format!("cannot open the GPIO: {e}"))?;
            let out = |n: u8| {
                g.get(n)
                    .map(|p| p.into_output_low())
                    .map_err(|e| format!("GPIO {n}: {e}"))
            };
            let counts = [Arc::new(AtomicU64::new(0)), Arc::new(AtomicU64::new(0))];
            // time of each wheel's last edge, ns after `base` (0: none yet)
            let edges = [Arc::new(AtomicU64::new(0)), Arc::new(AtomicU64::new(0))];
            let base = Instant::now();
            let mut enc = Vec::new();
            for (i, n) in [CNTL, CNTR].into_iter().enumerate() {
                let mut pin = g
                    .get(n)
                    .map_err(|e| format!("GPIO {n}: {e}"))?
                    .into_input_pullup();
                let (c, e) = (counts[i].clone(), edges[i].clone());
                pin.set_async_interrupt(Trigger::RisingEdge, None, move |_| {
                    c.fetch_add(1, Ordering::Relaxed);
                    e.store(base.elapsed().as_nanos() as u64, Ordering::Relaxed);
                })
                .map_err(|e| format!("encoder interrupt on GPIO {n}: {e}"))?;
                enc.push(pin);
            }
            let enc: [InputPin; 2] = enc.try_into().map_err(|_| "two encoders".to_string())?;
            Ok(GpioBackend {
                p,
                dir: [out(IN1)?, out(IN2)?, out(IN3)?, out(IN4)?],
                en: [out(ENA)?, out(ENB)?],
                trig: out(TRIG)?,
                echo: g
                    .get(ECHO)
                    .map_err(|e| format!("GPIO {ECHO}: {e}"))?
                    .into_input(),
                _enc: enc,
                counts,
                edges,
                base,
                last: [0, 0],
                duty: 0.0,
                braking: false,
            })
        }

        fn drive(&mut self, duty: f64) {
            if self.braking && duty == 0.0 {
                return;
            }
            self.braking = false;
            self.duty = duty.clamp(-1.0, 1.0);
            let fwd = self.duty >= 0.0;
            for (i, pin) in self.dir.iter_mut().enumerate() {
                // IN1/IN3 high = forward, IN2/IN4 high = backward
                if (i % 2 == 0) == fwd {
                    pin.set_high()
                } else {
                    pin.set_low()
                }
            }
            for en in self.en.iter_mut() {
                let _ = en.set_pwm_frequency(PWM_HZ, self.duty.abs());
            }
        }

        /// One ultrasonic measurement (m), None on a timeout.
        fn range(&mut self) -> Option<f64> {
            self.trig.set_high();
            std::thread::sleep(Duration::from_micros(15));
            self.trig.set_low();
            let t0 = Instant::now();
            while self.echo.is_low() {
                if t0.elapsed() > Duration::from_millis(30) {
                    return None;
                }
            }
            let t1 = Instant::now();
            while self.echo.is_high() {
                if t1.elapsed() > Duration::from_millis(30) {
                    return None;
                }
            }
            Some(t1.elapsed().as_secs_f64() * 343.0 / 2.0)
        }

        fn ticks(&mut self) -> [u64; 2] {
            let now = [
                self.counts[0].load(Ordering::Relaxed),
                self.counts[1].load(Ordering::Relaxed),
            ];
            let d = [now[0] - self.last[0], now[1] - self.last[1]];
            self.last = now;
            d
        }

        /// Time since each wheel's last edge (None: no edge since the daemon started).
        fn edge_age(&self) -> [Option<f64>; 2] {
            let now = self.base.elapsed().as_nanos() as u64;
            [0, 1].map(|w| match self.edges[w].load(Ordering::Relaxed) {
                0 => None,
                t => Some(now.saturating_sub(t) as f64 * 1e-9),
            })
        }
    }

    impl Backend for GpioBackend {
        fn name(&self) -> &'static str {
            "gpio"
        }
        fn params(&self) -> &CarParams {
            &self.p
        }
        fn period(&mut self, duty: f64, dt: f64) -> Reading {
            let t0 = Instant::now();
            self.drive(duty);
            std::thread::sleep(
                Duration::from_secs_f64(dt)
                    .saturating_sub(t0.elapsed() + Duration::from_millis(25)),
            );
            let range = self.range();
            let left = Duration::from_secs_f64(dt).saturating_sub(t0.elapsed());
            std::thread::sleep(left);
            Reading {
                range,
                ticks: self.ticks(),
                edge_age: self.edge_age(),
                truth: (f64::NAN, f64::NAN),
            }
        }
        fn sense(&mut self) -> Reading {
            Reading {
                range: self.range(),
                ticks: [0, 0],
                edge_age: [None; 2],
                truth: (f64::NAN, f64::NAN),
            }
        }
        fn stop_motors(&mut self) {
            self.drive(0.0);
        }
        fn brake(&mut self) {
            // L298: both inputs high with the enable on shorts the motor (fast motor stop)
            self.duty = 0.0;
            self.braking = true;
            for pin in self.dir.iter_mut() {
                pin.set_high();
            }
            for en in self.en.iter_mut() {
                let _ = en.set_pwm_frequency(PWM_HZ, 1.0);
            }
        }
        fn return_to_start(&mut self, _seed: u64) -> Result<Reading, String> {
            let t0 = Instant::now();
            loop {
                let r = self
                    .range()
                    .ok_or("the ultrasonic ranger does not answer")?;
                let err = self.p.start - r;
                if err.abs() < 0.01 {
                    break;
                }
                if t0.elapsed() > Duration::from_secs(30) {
                    self.drive(0.0);
                    return Err(format!(
                        "could not return to the start within 30 s (range {r:.3} m)"
                    ));
                }
                // slowly, backwards when too close to the wall
                self.drive(if err > 0.0 { -0.3 } else { 0.3 });
                std::thread::sleep(Duration::from_millis(50));
            }
            self.drive(0.0);
            // wait until still: no encoder ticks for 0.5 s
            let mut still = Instant::now();
            let t1 = Instant::now();
            while still.elapsed() < Duration::from_millis(500)
                && t1.elapsed() < Duration::from_secs(5)
            {
                std::thread::sleep(Duration::from_millis(50));
                if self.ticks() != [0, 0] {
                    still = Instant::now();
                }
            }
            Ok(Reading {
                range: self.range(),
                ticks: [0, 0],
                edge_age: [None; 2],
                truth: (f64::NAN, f64::NAN),
            })
        }
        fn has_truth(&self) -> bool {
            false
        }
    }
}
