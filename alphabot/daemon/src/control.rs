//! The control loop beside the connection: every 10 ms the watchdog (motors off two control
//! periods after the last STEP — only motion commands feed it), and every control period during
//! an episode the emergency stop (brake when the wall is near or the car is too far behind the
//! start), reading the sensors itself when no STEP did in that period.

use crate::car::{CarParams, Reading};
use crate::daemon::{Daemon, Status};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How old a range can be when it is acted on: measured this long before the period's end,
/// plus the handler's latency (s).
pub const RANGE_AGE: f64 = 0.035;

/// The emergency stop is due: braking at the next check, `dt` from now, would leave the car
/// closer to the wall than `e-stop` or more than `back-limit` behind the start. The car's
/// distance comes from the true position when the backend knows it, else from the ultrasonic
/// range (from the estimate `est` = (x, v) on a dropout); it is projected along the velocity
/// over the time to the next check and the stopping distance with the motors shorted. Checking
/// the distance alone lets a car at top speed cover a period and its braking distance past the
/// limit (8 + 8 cm at 0.83 m/s and 10 Hz: into the wall from 0.15 m).
pub fn near_wall(r: &Reading, p: &CarParams, truth_known: bool, est: (f64, f64), dt: f64) -> bool {
    let (x, v) = if truth_known { r.truth } else { est };
    let wall = match (truth_known, r.range) {
        (false, Some(range)) => range,
        _ => p.start - x,
    };
    let coast = |s: f64| s.max(0.0) * (dt + RANGE_AGE) + p.stopping_distance(s.max(0.0));
    // distance from the wall, and behind the start, where braking would end
    let ahead = wall - coast(v);
    let behind = (p.start - wall) - coast(-v);
    ahead < p.e_stop || behind < -p.back_limit
}

impl Daemon {
    /// Brake now and ignore controls until the next RESET.
    pub fn emergency_stop(&self, st: &mut Status) {
        if st.estop {
            return;
        }
        st.estop = true;
        self.lock_backend().brake();
        st.duty = 0.0;
        st.motors_running = false;
    }

    /// Start the control loop in its own thread (a panic in it stops the motors and ends the
    /// process, see [`Daemon::guarded`]).
    pub fn spawn_control_loop(self: &Arc<Self>) {
        let d = self.clone();
        std::thread::Builder::new()
            .name("control".into())
            .spawn(move || {
                let d2 = d.clone();
                d.guarded("control loop", move || d2.control_loop());
            })
            .expect("control loop thread");
    }

    fn control_loop(&self) -> ! {
        let watchdog = Duration::from_secs_f64(2.0 * self.cfg.dt);
        let period = Duration::from_secs_f64(self.cfg.dt);
        loop {
            std::thread::sleep(Duration::from_millis(10));
            let due = {
                let mut st = self.lock_status();
                if st.motors_running && st.last_motion.elapsed() > watchdog {
                    self.stop_motors(&mut st);
                    st.watchdog_trips += 1;
                }
                (st.motors_running || st.episode) && !st.estop && st.last_sensed.elapsed() >= period
            };
            if !due {
                continue;
            }
            let (reading, p, truth) = {
                let mut b = self.lock_backend();
                (b.sense(), b.params().clone(), b.has_truth())
            };
            let (x, v) = {
                let e = self.estimator.lock().unwrap_or_else(|e| e.into_inner());
                (e.x, e.v)
            };
            let mut st = self.lock_status();
            st.last_sensed = Instant::now();
            // between STEPs the estimate is not updated: take the motor model's speed under the
            // duty since the last STEP when it is faster (the car may still be speeding up)
            let since = st.last_motion.elapsed().as_secs_f64();
            let vp = p.predict_velocity(v, st.duty, since);
            let v = if vp.abs() > v.abs() { vp } else { v };
            if st.episode && near_wall(&reading, &p, truth, (x, v), self.cfg.dt) {
                self.emergency_stop(&mut st);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reading(range: Option<f64>) -> Reading {
        Reading::between_periods(range, (f64::NAN, f64::NAN))
    }

    #[test]
    fn the_emergency_stop_looks_ahead_by_the_next_period_and_the_braking_distance() {
        let p = CarParams::default(); // e-stop 0.15 m, back-limit 0.3 m, braking 0.1 s·v
        let due =
            |range: Option<f64>, x: f64, v: f64| near_wall(&reading(range), &p, false, (x, v), 0.1);
        // at rest only the distance counts
        assert!(!due(Some(0.16), 1.64, 0.0));
        assert!(due(Some(0.14), 1.66, 0.0));
        // at top speed 0.3 m from the wall: 0.11 m in the next period, 0.08 m braking
        assert!(due(Some(0.30), 1.5, 0.82));
        assert!(!due(Some(0.40), 1.4, 0.82));
        // a dropout: the estimate's position
        assert!(due(None, 1.5, 0.82));
        assert!(!due(None, 1.0, 0.82));
        // reversing fast near the back limit
        assert!(due(Some(p.start + 0.2), -0.2, -0.8));
        assert!(!due(Some(p.start + 0.2), -0.2, 0.0));
        // with the truth known, the truth decides
        let mut r = reading(Some(1.0));
        r.truth = (1.5, 0.82);
        assert!(near_wall(&r, &p, true, (0.0, 0.0), 0.1));
    }
}
