//! The car behind the daemon: the simulated car, or the car through its pins (`gpio.rs`: the
//! Raspberry Pi's GPIO with feature `gpio`, or the simulated pin layer), and the state estimate
//! both report (position from the ultrasonic range fused with wheel
//! odometry, velocity from the encoders).

use crate::car::{CarParams, Reading, SimCar};
use std::time::{Duration, Instant};

/// A car the control loop drives.
pub trait Backend: Send {
    fn name(&self) -> &'static str;
    fn params(&self) -> &CarParams;
    /// Apply `duty` in [-1, 1] for one control period of `dt` seconds and read the sensors.
    /// An error (a pin that cannot be set) leaves the motors cut.
    fn period(&mut self, duty: f64, dt: f64) -> Result<Reading, String>;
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
    /// Encoder ticks of the motion between periods, and its duration (s), reported with the
    /// next period.
    pending: [u64; 2],
    pending_t: f64,
}

impl SimBackend {
    pub fn new(car: SimCar, realtime: bool) -> Self {
        SimBackend {
            car,
            realtime,
            duty: 0.0,
            last: None,
            pending: [0, 0],
            pending_t: 0.0,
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
                self.pending_t += h;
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
    fn period(&mut self, duty: f64, dt: f64) -> Result<Reading, String> {
        self.catch_up();
        let t0 = Instant::now();
        self.duty = duty;
        let mut r = self.car.advance(duty, dt);
        r.ticks[0] += std::mem::take(&mut self.pending[0]);
        r.ticks[1] += std::mem::take(&mut self.pending[1]);
        r.elapsed = Some(dt + std::mem::take(&mut self.pending_t));
        if self.realtime {
            let left = Duration::from_secs_f64(dt).saturating_sub(t0.elapsed());
            std::thread::sleep(left);
            self.last = Some(Instant::now());
        }
        Ok(r)
    }
    fn sense(&mut self) -> Reading {
        self.catch_up();
        Reading::between_periods(Some(self.car.wall()), (self.car.x, self.car.v))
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
        self.pending_t = 0.0;
        self.last = self.realtime.then(Instant::now);
        Ok(Reading::between_periods(Some(self.car.wall()), (0.0, 0.0)))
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
    /// The estimate's clock advances by the reading's `elapsed` (the nominal `dt` without it),
    /// the clock its edge ages are on: a period that overran does not read as a faster car.
    pub fn update(&mut self, r: &Reading, p: &CarParams, dt: f64, duty: f64) {
        let predicted = p.predict_velocity(self.v, duty, dt);
        let direction = if predicted.abs() > 1e-3 {
            predicted.signum()
        } else if self.v != 0.0 {
            self.v.signum()
        } else {
            1.0
        };
        let h = r
            .elapsed
            .filter(|h| h.is_finite() && *h > 0.0)
            .unwrap_or(dt);
        self.t += h;
        let tick = p.tick();
        for w in 0..2 {
            let n = r.ticks[w] as f64;
            let edge = r.edge_age[w].map(|a| self.t - a);
            self.speed[w] = match (n > 0.0, self.edge[w], edge) {
                (true, Some(prev), Some(now)) if now - prev > 1e-4 => n * tick / (now - prev),
                (true, _, _) => n * tick / h,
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

#[cfg(test)]
mod tests {
    use super::*;

    fn reading(ticks: u64, elapsed: Option<f64>) -> Reading {
        Reading {
            range: None,
            ticks: [ticks; 2],
            edge_age: [None; 2],
            elapsed,
            truth: (f64::NAN, f64::NAN),
        }
    }

    /// Without edge times the speed is the ticks over the reading's `elapsed`; a reading
    /// without a usable `elapsed` (none, NaN, zero, negative) counts over the nominal period.
    #[test]
    fn ticks_are_counted_over_the_time_they_took() {
        let p = CarParams::default();
        let (dt, n) = (0.1, 4);
        let speed = |elapsed| {
            let mut e = Estimator::default();
            e.update(&reading(n, elapsed), &p, dt, 0.5);
            (e.v, e.t)
        };
        let nominal = n as f64 * p.tick() / dt;
        let (v, t) = speed(None);
        assert!((v - nominal).abs() < 1e-12 && t == dt, "v = {v}, t = {t}");
        for bad in [f64::NAN, 0.0, -0.1, f64::INFINITY] {
            let (v, t) = speed(Some(bad));
            assert!(
                (v - nominal).abs() < 1e-12 && t == dt,
                "elapsed {bad}: v = {v}"
            );
        }
        let (v, t) = speed(Some(2.0 * dt));
        assert!(
            (v - nominal / 2.0).abs() < 1e-12 && t == 2.0 * dt,
            "v = {v}, t = {t}"
        );
    }
}
