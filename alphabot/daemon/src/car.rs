//! The simulated AlphaBot: a car on a straight track towards a wall, with the effects that make
//! the real one hard — mass and motor lag, Coulomb and viscous friction and aerodynamic drag, a
//! velocity limit set by the battery voltage (back-EMF), a PWM dead zone, quantised wheel
//! encoders, ultrasonic noise and dropouts, and lateral drift. Parameters come from a TOML file
//! (every field optional); the defaults are calibrated so that the best possible rest-to-rest
//! run over 130 cm takes about 2 s (see the `calibration` test).

pub use crate::car_params::{CarParams, DutyMode};
use pilco_gauss::rng::Rng;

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
    /// Time (s) over which `ticks` were counted, by the clock of `edge_age`: from the previous
    /// period's reading (or the return to the start) to this one. It exceeds the nominal period
    /// when a period overran (a late command, a stalled thread); None where no ticks were
    /// counted (a reading between periods).
    pub elapsed: Option<f64>,
    /// Noise-free distance travelled and velocity.
    pub truth: (f64, f64),
}

impl Reading {
    /// A reading between periods: the range and the truth (NaN where the backend knows none),
    /// no ticks counted.
    pub fn between_periods(range: Option<f64>, truth: (f64, f64)) -> Self {
        Reading {
            range,
            ticks: [0, 0],
            edge_age: [None; 2],
            elapsed: None,
            truth,
        }
    }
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
            elapsed: Some(dt),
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
