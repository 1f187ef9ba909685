//! The simulated AlphaBot: a car on a straight track towards a wall, with the effects that make
//! the real one hard — mass and motor lag, Coulomb and viscous friction and aerodynamic drag, a
//! velocity limit set by the battery voltage (back-EMF), a PWM dead zone, quantised wheel
//! encoders, ultrasonic noise and dropouts, and lateral drift. Parameters come from a TOML file
//! (every field optional); the defaults are calibrated so that the best possible rest-to-rest
//! run over 130 cm takes about 2 s (see the `calibration` test).

use pilco_gauss::rng::Rng;
use serde::{Deserialize, Serialize};

/// How the daemon turns the learning control u into the PWM duty cycle.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum DutyMode {
    /// duty = hold(v) + duty-per-u · u: a change from the duty that holds the measured speed v
    /// (from the motor model). u acts like an acceleration and the state (position, velocity)
    /// says everything the next step depends on: what the learning needs.
    HoldSpeed,
    /// duty ← duty + duty-per-u · u: the duty integrates the controls, a state the learning
    /// does not see.
    Integrate,
}

/// Car, sensor and track parameters.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, rename_all = "kebab-case", default)]
pub struct CarParams {
    /// Effective mass including the wheels' inertia (kg).
    pub mass: f64,
    /// Drive force at full duty and nominal battery voltage, at standstill (N).
    pub force_max: f64,
    /// Battery voltage relative to nominal; scales the drive force and so the top speed.
    pub battery: f64,
    /// Back-EMF with the driver's slow-decay PWM: the drive force drops by this much per m/s at
    /// any duty (N s/m). With `force-max` it sets the top speed (force-max / back-emf at full
    /// duty, proportional to the duty) and the time constant mass / back-emf.
    pub back_emf: f64,
    /// Time constant of the motors' response to the duty cycle (s).
    pub motor_tau: f64,
    /// |duty| below this produces no torque.
    pub dead_zone: f64,
    /// Coulomb friction (N).
    pub coulomb: f64,
    /// Viscous friction (N s/m).
    pub viscous: f64,
    /// Aerodynamic drag (N s²/m²).
    pub drag: f64,
    /// Braking with the motors shorted (the L298's fast stop, used by the emergency stop):
    /// force per velocity (N s/m).
    pub brake: f64,
    /// Change of the duty cycle per unit of control per control period.
    pub duty_per_u: f64,
    /// What the duty changes from (`hold-speed` or `integrate`).
    pub duty_mode: DutyMode,
    /// Encoder slots per wheel revolution.
    pub encoder_slots: f64,
    /// Wheel diameter (m).
    pub wheel_diameter: f64,
    /// Ultrasonic noise std (m) and probability of a dropout per reading.
    pub ultrasonic_std: f64,
    pub ultrasonic_dropout: f64,
    /// Heading random walk (rad per sqrt(s)): the lateral drift.
    pub drift: f64,
    /// Distance from the wall at the start and at the target (m).
    pub start: f64,
    pub target: f64,
    /// Emergency stop when braking at the next control period would end closer to the wall
    /// than this (m); see `control::near_wall`.
    pub e_stop: f64,
    /// Emergency stop when braking would end this far behind the start (m).
    pub back_limit: f64,
}

impl Default for CarParams {
    fn default() -> Self {
        CarParams {
            mass: 0.6,
            force_max: 8.3,
            battery: 1.0,
            back_emf: 10.0,
            motor_tau: 0.02,
            dead_zone: 0.12,
            coulomb: 0.06,
            viscous: 0.05,
            drag: 0.02,
            brake: 6.0,
            duty_per_u: 0.35,
            duty_mode: DutyMode::HoldSpeed,
            encoder_slots: 20.0,
            wheel_diameter: 0.065,
            ultrasonic_std: 0.004,
            ultrasonic_dropout: 0.03,
            drift: 0.01,
            start: 1.80,
            target: 0.50,
            e_stop: 0.15,
            back_limit: 0.3,
        }
    }
}

impl CarParams {
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, String> {
        let p: CarParams = toml::from_str(text).map_err(|e| format!("{origin}: {e}"))?;
        p.validate().map_err(|e| format!("{origin}: {e}"))?;
        Ok(p)
    }

    /// Every parameter finite and within its range (the error names it, its value and the
    /// range), and the track's distances in order.
    pub fn validate(&self) -> Result<(), String> {
        // (name, value, lowest, highest, lowest allowed itself)
        let ranges: [(&str, f64, f64, f64, bool); 20] = [
            ("mass", self.mass, 0.0, 100.0, false),
            ("force-max", self.force_max, 0.0, 1000.0, false),
            ("battery", self.battery, 0.0, 2.0, false),
            ("back-emf", self.back_emf, 0.0, 1000.0, true),
            ("motor-tau", self.motor_tau, 0.0, 10.0, true),
            ("dead-zone", self.dead_zone, 0.0, 0.99, true),
            ("coulomb", self.coulomb, 0.0, 100.0, true),
            ("viscous", self.viscous, 0.0, 100.0, true),
            ("drag", self.drag, 0.0, 100.0, true),
            ("brake", self.brake, 0.0, 1000.0, true),
            ("duty-per-u", self.duty_per_u, 0.0, 1.0, false),
            ("encoder-slots", self.encoder_slots, 1.0, 10_000.0, true),
            ("wheel-diameter", self.wheel_diameter, 0.0, 1.0, false),
            ("ultrasonic-std", self.ultrasonic_std, 0.0, 1.0, true),
            (
                "ultrasonic-dropout",
                self.ultrasonic_dropout,
                0.0,
                0.99,
                true,
            ),
            ("drift", self.drift, 0.0, 10.0, true),
            ("start", self.start, 0.0, 100.0, false),
            ("target", self.target, 0.0, 100.0, false),
            ("e-stop", self.e_stop, 0.0, 100.0, true),
            ("back-limit", self.back_limit, 0.0, 100.0, true),
        ];
        for (name, v, lo, hi, closed) in ranges {
            let above = if closed { v >= lo } else { v > lo };
            if !(v.is_finite() && above && v <= hi) {
                return Err(format!(
                    "{name} must be in {}{lo}, {hi}], got {v}",
                    if closed { "[" } else { "(" }
                ));
            }
        }
        if self.back_emf + self.viscous <= 0.0 {
            return Err(
                "back-emf + viscous must be > 0 (together they bound the top speed)".into(),
            );
        }
        if !(self.start > self.target && self.target > self.e_stop) {
            return Err(format!(
                "need start > target > e-stop (distances to the wall), got {} > {} > {}",
                self.start, self.target, self.e_stop
            ));
        }
        Ok(())
    }

    /// The motor drive a PWM duty in [-1, 1] gives, after the dead zone, in [-1, 1].
    pub fn drive_of(&self, duty: f64) -> f64 {
        let duty = duty.clamp(-1.0, 1.0);
        if duty.abs() <= self.dead_zone {
            0.0
        } else {
            duty.signum() * (duty.abs() - self.dead_zone) / (1.0 - self.dead_zone)
        }
    }

    /// Top speed at full duty by the motor model (m/s).
    pub fn top_speed(&self) -> f64 {
        self.force_max * self.battery / (self.back_emf + self.viscous)
    }

    /// The duty that holds speed `v` by the motor model (the inverse of the dead zone and the
    /// linear speed-per-duty), in [-1, 1].
    pub fn hold_duty(&self, v: f64) -> f64 {
        let drive = (v / self.top_speed()).clamp(-1.0, 1.0);
        if drive.abs() < 1e-3 {
            0.0
        } else {
            drive.signum() * (self.dead_zone + (1.0 - self.dead_zone) * drive.abs())
        }
    }

    /// Velocity after `dt` from `v` with `duty` held, by the motor model alone (linear: no
    /// Coulomb friction, drag or motor lag). The estimator takes the direction of motion from it.
    pub fn predict_velocity(&self, v: f64, duty: f64, dt: f64) -> f64 {
        let k = self.back_emf + self.viscous;
        let v_ss = self.force_max * self.battery * self.drive_of(duty) / k;
        v_ss + (v - v_ss) * (-dt * k / self.mass).exp()
    }

    /// Distance a car at speed `v` (m/s, ≥ 0) covers with the motors shorted, by the braking
    /// and viscous forces alone (friction and drag only shorten it): m v / (brake + viscous).
    pub fn stopping_distance(&self, v: f64) -> f64 {
        self.mass * v / (self.brake + self.viscous).max(1e-9)
    }

    /// Distance travelled per encoder tick (m).
    pub fn tick(&self) -> f64 {
        std::f64::consts::PI * self.wheel_diameter / self.encoder_slots
    }
}

/// What the sensors report over one control period.
#[derive(Clone, Debug, PartialEq)]
pub struct Reading {
    /// Ultrasonic range to the wall (m), None on a dropout.
    pub range: Option<f64>,
    /// Encoder ticks of the two wheels during the period.
    pub ticks: [u64; 2],
    /// Per wheel, the time from its last encoder edge to the end of the period (s); None
    /// before the wheel's first edge of the episode. Timing the edges gives a far finer speed
    /// than counting them (20 slots: one tick per period is 0.1 m/s).
    pub edge_age: [Option<f64>; 2],
    /// Noise-free distance travelled and velocity.
    pub truth: (f64, f64),
}

/// The simulated car's state.
#[derive(Clone, Debug)]
pub struct SimCar {
    pub p: CarParams,
    /// Distance travelled from the start along the track (m) and velocity (m/s).
    pub x: f64,
    pub v: f64,
    /// Drive actually applied (after the motor lag), in [-1, 1].
    drive: f64,
    /// Motors shorted (emergency stop) until the next non-zero duty or the next episode.
    braking: bool,
    /// The car ran into the wall this episode.
    pub bumped: bool,
    heading: f64,
    wheel: [f64; 2],
    /// Time since each wheel's last encoder edge (None: none yet this episode).
    since_edge: [Option<f64>; 2],
    rng: Rng,
}

impl SimCar {
    pub fn new(p: CarParams, seed: u64) -> Self {
        SimCar {
            p,
            x: 0.0,
            v: 0.0,
            drive: 0.0,
            braking: false,
            bumped: false,
            heading: 0.0,
            wheel: [0.0; 2],
            since_edge: [None; 2],
            rng: Rng::new(seed),
        }
    }

    /// Distance to the wall.
    pub fn wall(&self) -> f64 {
        self.p.start - self.x
    }

    /// Reseed the noise (per episode) and put the car at the start, at rest.
    pub fn place_at_start(&mut self, seed: u64) {
        self.rng = Rng::new(seed);
        self.x = 0.0;
        self.v = 0.0;
        self.drive = 0.0;
        self.braking = false;
        self.bumped = false;
        self.heading = 0.0;
        self.wheel = [0.0; 2];
        self.since_edge = [None; 2];
    }

    /// Short the motors: a strong braking force until a non-zero duty is applied.
    pub fn brake(&mut self) {
        self.braking = true;
        self.drive = 0.0;
    }

    /// The motors no longer shorted (they coast).
    pub fn release_brake(&mut self) {
        self.braking = false;
    }

    fn force(&self, drive: f64, v: f64) -> f64 {
        let p = &self.p;
        let motor = if self.braking {
            -p.brake * v
        } else {
            p.force_max * p.battery * drive - p.back_emf * v
        };
        let friction = if v.abs() > 1e-4 {
            p.coulomb * v.signum()
        } else {
            0.0
        };
        motor - friction - p.viscous * v - p.drag * v * v.abs()
    }

    /// Integrate over `dt` with the PWM duty `duty` (1 ms substeps); return the sensor reading.
    pub fn advance(&mut self, duty: f64, dt: f64) -> Reading {
        let p = self.p.clone();
        let duty = duty.clamp(-1.0, 1.0);
        if duty != 0.0 {
            self.braking = false;
        }
        let target = p.drive_of(duty);
        let n = (dt / 1e-3).round().max(1.0) as usize;
        let h = dt / n as f64;
        let start_wheel = self.wheel;
        for _ in 0..n {
            self.drive += (target - self.drive) * (h / p.motor_tau.max(h)).min(1.0);
            let f = self.force(self.drive, self.v);
            let mut v = self.v + f / p.mass * h;
            // Coulomb friction holds a car that is (nearly) at rest and not pushed hard enough.
            if self.v.abs() < 1e-3 && (p.force_max * p.battery * self.drive).abs() <= p.coulomb {
                v = 0.0;
            }
            if self.v != 0.0
                && v.signum() != self.v.signum()
                && (p.force_max * p.battery * self.drive).abs() <= p.coulomb
            {
                v = 0.0;
            }
            self.heading += p.drift * h.sqrt() * self.rng.normal();
            let ds = v * h;
            self.x += ds * self.heading.cos();
            if self.x >= p.start {
                // the wall: the car stops against it
                self.x = p.start;
                v = 0.0;
                self.bumped = true;
            }
            for w in 0..2 {
                let before = (self.wheel[w] / p.tick()).floor();
                self.wheel[w] += ds.abs() * (1.0 + 0.002 * self.rng.normal());
                self.since_edge[w] = if (self.wheel[w] / p.tick()).floor() > before {
                    Some(0.0)
                } else {
                    self.since_edge[w].map(|a| a + h)
                };
            }
            self.v = v;
        }
        let tick = p.tick();
        let ticks = [0, 1].map(|w| {
            ((self.wheel[w] / tick).floor() - (start_wheel[w] / tick).floor()).max(0.0) as u64
        });
        let range = if self.rng.uniform() < p.ultrasonic_dropout {
            None
        } else {
            Some(
                (self.wall() / self.heading.cos().max(0.5) + p.ultrasonic_std * self.rng.normal())
                    .max(0.02),
            )
        };
        Reading {
            range,
            ticks,
            edge_age: self.since_edge,
            truth: (self.x, self.v),
        }
    }
}

/// Best rest-to-rest time over start − target: full forward duty, then from the switch step
/// a constant braking duty (both searched), the duty changing by at most 2 duty-per-u per
/// 0.1 s step; a run counts if it stops within 3 cm of the target.
pub fn best_run(p: &CarParams) -> f64 {
    let dist = p.start - p.target;
    let mut best = f64::INFINITY;
    for sw in 3..40 {
        for b in 1..=10 {
            let brake = -(b as f64) / 10.0;
            let mut car = SimCar::new(
                CarParams {
                    drift: 0.0,
                    ..p.clone()
                },
                1,
            );
            let mut duty: f64 = 0.0;
            for k in 0..100 {
                let want = if k < sw { 1.0 } else { brake };
                let step = 2.0 * p.duty_per_u;
                duty = (duty + (want - duty).clamp(-step, step)).clamp(-1.0, 1.0);
                car.advance(duty, 0.1);
                if k >= sw && car.v <= 0.02 {
                    if (car.x - dist).abs() < 0.03 && car.v.abs() < 0.05 {
                        best = best.min((k + 1) as f64 * 0.1);
                    }
                    break;
                }
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn calibration_best_run_takes_about_two_seconds() {
        let p = CarParams::default();
        let t = best_run(&p);
        println!(
            "best rest-to-rest run over {:.2} m: {t:.1} s",
            p.start - p.target
        );
        assert!((1.6..=2.4).contains(&t), "best 130 cm run takes {t} s");
        // top speed is set by the battery
        let mut car = SimCar::new(
            CarParams {
                drift: 0.0,
                start: 100.0, // a long track: no wall in the way
                ..p.clone()
            },
            1,
        );
        for _ in 0..50 {
            car.advance(1.0, 0.1);
        }
        let low = CarParams {
            battery: 0.8,
            drift: 0.0,
            start: 100.0,
            ..p.clone()
        };
        let mut weak = SimCar::new(low, 1);
        for _ in 0..50 {
            weak.advance(1.0, 0.1);
        }
        assert!(
            car.v > 0.6 && car.v < 1.4 && weak.v < 0.85 * car.v,
            "top speeds {} and {}",
            car.v,
            weak.v
        );
    }

    #[test]
    fn dead_zone_and_friction_hold_the_car() {
        let mut car = SimCar::new(CarParams::default(), 1);
        for _ in 0..10 {
            car.advance(0.1, 0.1);
        }
        assert_eq!(car.v, 0.0);
        assert_eq!(car.x, 0.0);
    }

    #[test]
    fn sensors_are_quantised_and_drop_out() {
        let p = CarParams {
            ultrasonic_dropout: 0.5,
            ..CarParams::default()
        };
        let mut car = SimCar::new(p.clone(), 3);
        let (mut drops, mut n) = (0, 0);
        for _ in 0..200 {
            let r = car.advance(0.6, 0.1);
            n += 1;
            drops += r.range.is_none() as usize;
        }
        assert!(drops > 60 && drops < 140, "{drops} dropouts in {n}");
        let r = SimCar::new(p, 3).advance(1.0, 0.1);
        let tick = CarParams::default().tick();
        assert!((r.ticks[0] as f64 * tick - r.truth.0).abs() <= tick * 1.01);
    }
}
