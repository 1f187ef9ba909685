//! The control loop beside the connection: every 10 ms the watchdog (motors off two control
//! periods after the last STEP — only motion commands feed it), and every control period during
//! an episode the emergency stop (brake when the wall is near or the car is too far behind the
//! start), reading the sensors itself when no STEP did in that period.

use crate::car::{CarParams, Reading};
use crate::server::{Daemon, Status};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The wall ahead is closer than `e-stop`, or the car is more than `back-limit` behind the
/// start: from the true position when the backend knows it, else from the ultrasonic range.
pub fn near_wall(r: &Reading, p: &CarParams, truth_known: bool) -> bool {
    match (truth_known, r.range) {
        (true, _) => p.start - r.truth.0 < p.e_stop || r.truth.0 < -p.back_limit,
        (false, Some(range)) => range < p.e_stop || range > p.start + p.back_limit,
        (false, None) => false,
    }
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
            let mut st = self.lock_status();
            st.last_sensed = Instant::now();
            if st.episode && near_wall(&reading, &p, truth) {
                self.emergency_stop(&mut st);
            }
        }
    }
}
