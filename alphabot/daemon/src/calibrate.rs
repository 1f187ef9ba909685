//! `alphabot-daemon calibrate`: a short, safe procedure on the track that measures the car —
//! pings at rest (ultrasonic noise and dropouts), then from the start one run per duty step
//! (drive at that duty, then coast with the motors off; the last run brakes with the motors
//! shorted instead), each ending well before the wall and followed by the slow return to the
//! start. It records what the daemon itself would see (the estimator's position and speed),
//! and `calibrate_fit.rs` fits the car model to it.

use crate::backend::{Backend, Estimator};
use crate::car::CarParams;
use crate::control::RANGE_AGE;

/// Sampling period of the procedure (s): twice the control rate, for the fast transients.
pub const DT: f64 = 0.05;
/// The duties driven, in order; a last run at the highest one brakes instead of coasting.
pub const DUTIES: [f64; 7] = [0.1, 0.2, 0.3, 0.45, 0.6, 0.8, 1.0];
/// Longest drive phase (s), longest coast or brake phase (s).
const DRIVE: f64 = 1.5;
const COAST: f64 = 2.0;

/// How a run ends after its drive phase.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ending {
    Coast,
    Brake,
}

/// One run from the start: the duty applied in each period (0 while coasting or braking) and
/// the estimate after it.
#[derive(Clone, Debug)]
pub struct Run {
    pub duty: f64,
    /// Period (s).
    pub dt: f64,
    pub ending: Ending,
    /// Per period: (duty applied, x, v) — the estimator's position (m) and speed (m/s).
    pub periods: Vec<(f64, f64, f64)>,
    /// Periods of the drive phase.
    pub drive_len: usize,
    /// The drive was cut short to stay clear of the wall.
    pub cut_short: bool,
}

/// Everything the procedure recorded.
#[derive(Clone, Debug)]
pub struct Recording {
    /// Ranges at rest at the start (None: dropout).
    pub pings: Vec<Option<f64>>,
    pub runs: Vec<Run>,
}

/// Whether to end the drive now: coasting (or braking) from here, `dt` from now at the
/// latest, must end `margin` short of the emergency-stop distance. The coasting distance is
/// taken from the nominal parameters, doubled: the car is not yet known.
fn too_close(p: &CarParams, x: f64, v: f64, margin: f64) -> bool {
    let v = v.max(0.0);
    let coast = 2.0 * p.mass * v / (p.back_emf + p.viscous).max(1e-9);
    let travel = v * (DT + RANGE_AGE) + coast.max(p.stopping_distance(v));
    p.start - x - travel < p.e_stop + margin
}

/// Run the procedure on `b` (its parameters give the track and the nominal car); `say`
/// reports progress. Errors: the backend's, or a car that does not return to the start.
pub fn record(b: &mut dyn Backend, say: &mut dyn FnMut(&str)) -> Result<Recording, String> {
    let p = b.params().clone();
    b.return_to_start(1)?;
    // a period at rest pings as a control period does (sense() may read the simulated car's
    // range without its noise)
    let mut pings = Vec::new();
    for _ in 0..60 {
        pings.push(b.period(0.0, DT)?.range);
    }
    b.stop_motors();
    say(&format!(
        "{} pings at rest: {} answered",
        pings.len(),
        pings.iter().flatten().count()
    ));
    let mut plan: Vec<(f64, Ending)> = DUTIES.iter().map(|&d| (d, Ending::Coast)).collect();
    plan.push((DUTIES[DUTIES.len() - 1], Ending::Brake));
    let mut runs = Vec::new();
    for (i, &(duty, ending)) in plan.iter().enumerate() {
        b.return_to_start(2 + i as u64)?;
        let mut est = Estimator::default();
        let mut run = Run {
            duty,
            dt: DT,
            ending,
            periods: Vec::new(),
            drive_len: 0,
            cut_short: false,
        };
        let step = |b: &mut dyn Backend, est: &mut Estimator, d: f64, run: &mut Run| {
            let r = b.period(d, DT)?;
            est.update(&r, &p, DT, d);
            run.periods.push((d, est.x, est.v));
            Ok::<(), String>(())
        };
        let mut t = 0.0;
        while t < DRIVE {
            if too_close(&p, est.x, est.v, 0.1) {
                run.cut_short = true;
                break;
            }
            step(b, &mut est, duty, &mut run)?;
            t += DT;
        }
        run.drive_len = run.periods.len();
        if ending == Ending::Brake {
            b.brake();
        } else {
            b.stop_motors();
        }
        let (mut t, mut still) = (0.0, 0);
        while t < COAST && still < 3 {
            step(b, &mut est, 0.0, &mut run)?;
            still = if est.v.abs() < 1e-3 { still + 1 } else { 0 };
            t += DT;
        }
        b.stop_motors();
        say(&format!(
            "run {}: duty {duty:.2} then {}: {:.2} m, top {:.2} m/s{}",
            i + 1,
            if ending == Ending::Brake {
                "brake"
            } else {
                "coast"
            },
            est.x,
            run.periods.iter().map(|q| q.2).fold(0.0, f64::max),
            if run.cut_short {
                " (drive cut short before the wall)"
            } else {
                ""
            }
        ));
        runs.push(run);
    }
    b.return_to_start(99)?;
    Ok(Recording { pings, runs })
}
