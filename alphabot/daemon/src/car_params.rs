//! The car's, sensors' and track's parameters (`--params`, every field optional), with their
//! ranges and what the daemon derives from them: the drive after the dead zone, the top speed,
//! the duty that holds a speed, the motor model's speed prediction, the braking distance.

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

    /// (name, value, lowest, highest, lowest allowed itself) of every parameter.
    fn ranges(&self) -> [(&'static str, f64, f64, f64, bool); 20] {
        [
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
        ]
    }

    /// The largest value parameter `name` may take (its range in [`CarParams::validate`]).
    pub fn highest(name: &str) -> f64 {
        CarParams::default()
            .ranges()
            .iter()
            .find(|r| r.0 == name)
            .map(|r| r.3)
            .unwrap_or_else(|| panic!("no car parameter {name}"))
    }

    /// Every parameter finite and within its range (the error names it, its value and the
    /// range), and the track's distances in order.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v, lo, hi, closed) in self.ranges() {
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
