//! Calibration recovers the car: three simulated cars unlike the defaults (heavier and slower,
//! lighter with a wide dead zone, strong drag and a weak brake) are measured by the procedure
//! through the daemon's own backend and estimator, and the fitted model matches each car where
//! it matters for learning — top speed, dead zone, braking, the response's time constants, and
//! the best rest-to-rest run — while the file reads back as `--params`.

use alphabot_daemon::backend::Backend;
use alphabot_daemon::calibration::{Calibration, params_from_toml};
use alphabot_daemon::car::best_run;
use alphabot_daemon::{CarParams, SimBackend, SimCar, calibrate, calibrate_fit};

fn cars() -> [CarParams; 3] {
    let d = CarParams::default();
    [
        CarParams {
            mass: 0.8,
            force_max: 7.0,
            back_emf: 8.0,
            dead_zone: 0.2,
            drag: 0.06,
            coulomb: 0.1,
            brake: 4.0,
            motor_tau: 0.04,
            ..d.clone()
        },
        CarParams {
            mass: 0.45,
            force_max: 9.0,
            back_emf: 12.0,
            dead_zone: 0.3,
            motor_tau: 0.01,
            ..d.clone()
        },
        CarParams {
            drag: 0.4,
            brake: 2.5,
            battery: 0.85,
            ultrasonic_std: 0.01,
            ..d
        },
    ]
}

fn within(what: &str, got: f64, want: f64, rel: f64) {
    assert!(
        (got - want).abs() <= rel * want.abs(),
        "{what}: fitted {got:.4}, true {want:.4} (allowed ±{:.0} %)",
        rel * 100.0
    );
}

#[test]
fn calibration_recovers_three_different_cars() {
    let handles: Vec<_> = cars()
        .into_iter()
        .enumerate()
        .map(|(i, truth)| {
            std::thread::spawn(move || {
                let mut b = SimBackend::new(SimCar::new(truth.clone(), 10 + i as u64), false);
                // the procedure knows only the track and the nominal car
                let nominal = CarParams {
                    start: truth.start,
                    target: truth.target,
                    ..CarParams::default()
                };
                b.car.p = truth.clone();
                let rec = calibrate::record(&mut Wrapped(b, nominal.clone()), &mut |_| {}).unwrap();
                let fit = calibrate_fit::fit(&nominal, &rec);
                (truth, Calibration::new(&nominal, &rec, &fit))
            })
        })
        .collect();
    for (i, h) in handles.into_iter().enumerate() {
        let (truth, cal) = h.join().unwrap();
        let q = &cal.car;
        let car = format!("car {}", i + 1);
        within(
            &format!("{car} top speed"),
            q.top_speed(),
            truth.top_speed(),
            0.05,
        );
        assert!(
            (q.dead_zone - truth.dead_zone).abs() < 0.03,
            "{car} dead zone: fitted {}, true {}",
            q.dead_zone,
            truth.dead_zone
        );
        // braking with the motors shorted from full speed: how far the car goes (the drag
        // and the brake share the deceleration, so the distance is what is determined)
        let (sq, st) = (braking_distance(q), braking_distance(&truth));
        assert!(
            (sq - st).abs() < 0.015 + 0.1 * st,
            "{car} braking distance: model {sq:.3} m, car {st:.3} m"
        );
        // the two lags in series (mechanical, motor) are nearly interchangeable in the
        // response at this sampling: their sum is determined, each alone less so
        let lags = |p: &CarParams| p.mass / (p.back_emf + p.viscous) + p.motor_tau;
        let (lq, lt) = (lags(q), lags(&truth));
        within(&format!("{car} sum of the lags"), lq, lt, 0.15);
        // the model drives like the car: 4 s of random duties at 10 Hz (held for 0.1-0.5 s)
        let (dx, dv) = divergence(q, &truth, 77 + i as u64);
        assert!(
            dx < 0.03 && dv < 0.06,
            "{car}: model and car differ by {dx:.3} m / {dv:.3} m/s under random duties"
        );
        within(
            &format!("{car} ultrasonic noise"),
            cal.measured.ultrasonic_std,
            truth.ultrasonic_std,
            0.35,
        );
        let (bq, bt) = (best_run(q), best_run(&truth));
        assert!(
            (bq - bt).abs() <= 0.15,
            "{car} best rest-to-rest run: model {bq:.2} s, car {bt:.2} s"
        );
        assert!(cal.fit.rms_x < 0.02, "{car}: {:?}", cal.fit);
        // the file reads back as a parameter set
        let text = cal.to_toml().unwrap();
        let back = params_from_toml(&text, "calibration.toml").unwrap();
        assert_eq!(&back, q);
        eprintln!(
            "{car}: top {:.3}/{:.3} m/s, dead zone {:.3}/{:.3}, lags {lq:.3}/{lt:.3} s, braking {sq:.3}/{st:.3} m, best run {bq:.1}/{bt:.1} s, random duties within {dx:.3} m / {dv:.3} m/s",
            q.top_speed(),
            truth.top_speed(),
            q.dead_zone,
            truth.dead_zone
        );
    }
}

/// Distance from the moment the motors are shorted at full speed to rest (noise off).
fn braking_distance(p: &CarParams) -> f64 {
    let mut c = SimCar::new(
        CarParams {
            drift: 0.0,
            start: 100.0,
            ..p.clone()
        },
        1,
    );
    for _ in 0..30 {
        c.advance(1.0, 0.1);
    }
    let x0 = c.x;
    c.brake();
    for _ in 0..30 {
        c.advance(0.0, 0.1);
    }
    c.x - x0
}

/// Largest difference in position and speed between the model `q` and the car `truth` under
/// the same random duty sequence (noise off, a track long enough for no wall).
fn divergence(q: &CarParams, truth: &CarParams, seed: u64) -> (f64, f64) {
    let quiet = |p: &CarParams| CarParams {
        drift: 0.0,
        start: 100.0,
        ..p.clone()
    };
    let (mut a, mut b) = (SimCar::new(quiet(q), 1), SimCar::new(quiet(truth), 1));
    let mut rng = pilco_gauss::rng::Rng::new(seed);
    let (mut dx, mut dv, mut duty, mut hold) = (0.0_f64, 0.0_f64, 0.0, 0);
    for _ in 0..40 {
        if hold == 0 {
            // forward mostly, now and then braking with reverse duty
            duty = if rng.uniform() < 0.2 {
                -0.6 * rng.uniform()
            } else {
                rng.uniform()
            };
            hold = 1 + (rng.uniform() * 5.0) as usize;
        }
        hold -= 1;
        a.advance(duty, 0.1);
        b.advance(duty, 0.1);
        dx = dx.max((a.x - b.x).abs());
        dv = dv.max((a.v - b.v).abs());
    }
    (dx, dv)
}

/// The simulated car's backend, reporting the nominal parameters (what the procedure would
/// know of a real car) while the car itself runs on the true ones.
struct Wrapped(SimBackend, CarParams);

impl Backend for Wrapped {
    fn name(&self) -> &'static str {
        "sim"
    }
    fn params(&self) -> &CarParams {
        &self.1
    }
    fn period(&mut self, duty: f64, dt: f64) -> Result<alphabot_daemon::car::Reading, String> {
        self.0.period(duty, dt)
    }
    fn sense(&mut self) -> alphabot_daemon::car::Reading {
        self.0.sense()
    }
    fn stop_motors(&mut self) {
        self.0.stop_motors()
    }
    fn brake(&mut self) {
        self.0.brake()
    }
    fn return_to_start(&mut self, seed: u64) -> Result<alphabot_daemon::car::Reading, String> {
        self.0.return_to_start(seed)
    }
    fn has_truth(&self) -> bool {
        false
    }
}
