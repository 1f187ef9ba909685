//! Fitting the car model to a calibration recording: the simulated car (noise off) is driven
//! with the recorded duties, its motion compared with the daemon's estimates, and seven
//! parameters —
//! force-max, back-emf, dead-zone, coulomb, drag, brake, motor-tau — are chosen to minimise the
//! squared difference of the estimates (x in cm, v in units of 5 cm/s), by Nelder–Mead in
//! log/logit coordinates from the nominal parameters. Their standard deviations come from the
//! Gauss–Newton covariance s²(JᵀJ)⁻¹ at the optimum (J by central differences). The mass is
//! not observable from motion alone (only the forces per mass are) and stays at its nominal
//! value, as does the viscous friction (only its sums with back-emf and brake are observable).

use crate::calibrate::{Ending, Recording, Run};
use crate::car::{CarParams, SimCar};
use nalgebra::{DMatrix, DVector};
use std::sync::LazyLock;

/// Names of the fitted parameters, in the order of the vector θ.
pub const FITTED: [&str; 7] = [
    "force-max",
    "back-emf",
    "dead-zone",
    "coulomb",
    "drag",
    "brake",
    "motor-tau",
];

/// Units of the fitted parameters.
pub const UNITS: [&str; 7] = ["N", "N s/m", "duty", "N", "N s²/m²", "N s/m", "s"];

/// The car with θ set.
fn with(p: &CarParams, th: &[f64]) -> CarParams {
    CarParams {
        force_max: th[0],
        back_emf: th[1],
        dead_zone: th[2],
        coulomb: th[3],
        drag: th[4],
        brake: th[5],
        motor_tau: th[6],
        battery: 1.0,
        ..p.clone()
    }
}

fn theta_of(p: &CarParams) -> Vec<f64> {
    vec![
        p.force_max * p.battery,
        p.back_emf,
        p.dead_zone,
        p.coulomb,
        p.drag,
        p.brake,
        p.motor_tau,
    ]
}

/// θ from unconstrained z: exp for the positive ones (with small floors), 0.9·sigmoid for the
/// dead zone; each capped at the largest value a car's parameters allow
/// ([`CarParams::validate`]), so that a parameter the runs do not determine (e.g. the brake of
/// episodes that never brake, whose error is flat in it) cannot run off to e^30 and make the
/// fitted car unusable.
fn theta_from(z: &[f64]) -> Vec<f64> {
    static HIGHEST: LazyLock<[f64; 6]> = LazyLock::new(|| {
        [
            "force-max",
            "back-emf",
            "coulomb",
            "drag",
            "brake",
            "motor-tau",
        ]
        .map(CarParams::highest)
    });
    let hi = &*HIGHEST;
    let e = |v: f64, lo: f64, hi: f64| (lo + v.clamp(-30.0, 30.0).exp()).min(hi);
    vec![
        e(z[0], 1e-3, hi[0]),
        e(z[1], 0.0, hi[1]),
        0.9 / (1.0 + (-z[2]).exp()),
        e(z[3], 0.0, hi[2]),
        e(z[4], 0.0, hi[3]),
        e(z[5], 0.0, hi[4]),
        e(z[6], 1e-4, hi[5]),
    ]
}

fn z_from(th: &[f64]) -> Vec<f64> {
    let l = |v: f64, lo: f64| (v - lo).max(1e-6).ln();
    let dz = th[2].clamp(1e-4, 0.9 - 1e-4) / 0.9;
    vec![
        l(th[0], 1e-3),
        l(th[1], 0.0),
        (dz / (1.0 - dz)).ln(),
        l(th[3], 0.0),
        l(th[4], 0.0),
        l(th[5], 0.0),
        l(th[6], 1e-4),
    ]
}

/// What the simulated car `q` (noise off) does under a run's duties, as the estimator sees it:
/// per period the position and the period's mean speed (the encoders time the edges over the
/// period). Comparing the true motion rather than a simulated estimate keeps the objective
/// smooth in the parameters (simulated encoder edges would make it piecewise constant).
pub fn simulate(q: &CarParams, run: &Run) -> Vec<(f64, f64)> {
    let quiet = CarParams {
        drift: 0.0,
        ultrasonic_std: 0.0,
        ultrasonic_dropout: 0.0,
        start: 1e3,
        ..q.clone()
    };
    let mut car = SimCar::new(quiet, 1);
    let mut out = Vec::with_capacity(run.periods.len());
    for (k, &(d, _, _)) in run.periods.iter().enumerate() {
        if run.ending == Ending::Brake && k == run.drive_len {
            car.brake();
        }
        let x0 = car.x;
        car.advance(d, run.dt);
        out.push((car.x, (car.x - x0) / run.dt));
    }
    out
}

/// Weighted residuals of every period of every run.
fn residuals(p: &CarParams, th: &[f64], runs: &[Run]) -> Vec<f64> {
    let q = with(p, th);
    let mut r = Vec::new();
    for run in runs {
        for (s, m) in simulate(&q, run).iter().zip(&run.periods) {
            r.push((s.0 - m.1) / 0.01);
            r.push((s.1 - m.2) / 0.05);
        }
    }
    r
}

fn sse(p: &CarParams, th: &[f64], runs: &[Run]) -> f64 {
    let s: f64 = residuals(p, th, runs).iter().map(|e| e * e).sum();
    if s.is_finite() { s } else { f64::INFINITY }
}

/// Nelder–Mead minimisation of `f` from `x0` (initial steps `step`), `iters` iterations.
pub fn nelder_mead(f: &dyn Fn(&[f64]) -> f64, x0: &[f64], step: f64, iters: usize) -> Vec<f64> {
    let n = x0.len();
    let mut s: Vec<(Vec<f64>, f64)> = (0..=n)
        .map(|i| {
            let mut x = x0.to_vec();
            if i > 0 {
                x[i - 1] += step;
            }
            let fx = f(&x);
            (x, fx)
        })
        .collect();
    for _ in 0..iters {
        s.sort_by(|a, b| a.1.total_cmp(&b.1));
        let c: Vec<f64> = (0..n)
            .map(|j| s[..n].iter().map(|v| v.0[j]).sum::<f64>() / n as f64)
            .collect();
        let at = |t: f64| -> Vec<f64> { (0..n).map(|j| c[j] + t * (s[n].0[j] - c[j])).collect() };
        let xr = at(-1.0);
        let fr = f(&xr);
        if fr < s[0].1 {
            let xe = at(-2.0);
            let fe = f(&xe);
            s[n] = if fe < fr { (xe, fe) } else { (xr, fr) };
        } else if fr < s[n - 1].1 {
            s[n] = (xr, fr);
        } else {
            let xc = at(if fr < s[n].1 { -0.5 } else { 0.5 });
            let fc = f(&xc);
            if fc < s[n].1.min(fr) {
                s[n] = (xc, fc);
            } else {
                let best = s[0].0.clone();
                for v in s.iter_mut().skip(1) {
                    v.0 = (0..n).map(|j| best[j] + 0.5 * (v.0[j] - best[j])).collect();
                    v.1 = f(&v.0);
                }
            }
        }
    }
    s.sort_by(|a, b| a.1.total_cmp(&b.1));
    s.swap_remove(0).0
}

/// Rms position (m) and speed (m/s) error of the car `q` on one run: how far the simulation
/// is from what was recorded.
pub fn run_error(q: &CarParams, run: &Run) -> (f64, f64) {
    let s = simulate(q, run);
    let n = s.len().max(1) as f64;
    let ex = s
        .iter()
        .zip(&run.periods)
        .map(|(a, m)| (a.0 - m.1).powi(2))
        .sum::<f64>()
        / n;
    let ev = s
        .iter()
        .zip(&run.periods)
        .map(|(a, m)| (a.1 - m.2).powi(2))
        .sum::<f64>()
        / n;
    (ex.sqrt(), ev.sqrt())
}

/// The fit: the car, θ with its standard deviations (NaN: not identified), and the rms
/// residuals of x (m) and v (m/s).
#[derive(Clone, Debug)]
pub struct Fit {
    pub car: CarParams,
    pub theta: Vec<f64>,
    pub sd: Vec<f64>,
    pub rms_x: f64,
    pub rms_v: f64,
    pub periods: usize,
}

/// Fit the calibration's runs, from the nominal parameters `p`.
pub fn fit(p: &CarParams, rec: &Recording) -> Fit {
    fit_runs(p, &rec.runs)
}

/// Fit any recorded runs (e.g. a learning run's episodes), from `p`.
pub fn fit_runs(p: &CarParams, rec: &[Run]) -> Fit {
    let f = |z: &[f64]| sse(p, &theta_from(z), rec);
    let mut z = z_from(&theta_of(p));
    for step in [1.0, 0.5, 0.2, 0.1] {
        z = nelder_mead(&f, &z, step, 600);
    }
    let th = theta_from(&z);
    let r0 = residuals(p, &th, rec);
    let (n, k) = (r0.len(), th.len());
    let mut jac = DMatrix::zeros(n, k);
    for j in 0..k {
        let h = 1e-3 * th[j].abs().max(1e-3);
        let (mut a, mut b) = (th.clone(), th.clone());
        a[j] += h;
        b[j] = (b[j] - h).max(0.0);
        let (ra, rb) = (residuals(p, &a, rec), residuals(p, &b, rec));
        for i in 0..n {
            jac[(i, j)] = (ra[i] - rb[i]) / (a[j] - b[j]);
        }
    }
    let s2 = r0.iter().map(|e| e * e).sum::<f64>() / (n.saturating_sub(k).max(1)) as f64;
    let sd = match (jac.transpose() * &jac).try_inverse() {
        Some(cov) => (0..k).map(|j| (s2 * cov[(j, j)]).max(0.0).sqrt()).collect(),
        None => vec![f64::NAN; k],
    };
    let rv = DVector::from_vec(r0);
    let m = n / 2;
    let rms = |off: usize, w: f64| {
        (rv.iter()
            .skip(off)
            .step_by(2)
            .map(|e| (e * w).powi(2))
            .sum::<f64>()
            / m.max(1) as f64)
            .sqrt()
    };
    Fit {
        car: with(p, &th),
        rms_x: rms(0, 0.01),
        rms_v: rms(1, 0.05),
        theta: th,
        sd,
        periods: m,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs that only drive forwards and coast leave the brake undetermined (the error is flat
    /// in it); whatever the fit does with it, the fitted car stays a valid one.
    #[test]
    fn a_parameter_the_runs_do_not_determine_stays_within_its_range() {
        let truth = CarParams::default();
        let mut runs = Vec::new();
        for duty in [0.5, 0.8] {
            let mut run = Run {
                duty,
                dt: 0.1,
                ending: Ending::Coast,
                periods: (0..30)
                    .map(|k| (if k < 15 { duty } else { 0.0 }, 0.0, 0.0))
                    .collect(),
                drive_len: 15,
                cut_short: false,
            };
            let motion = simulate(&truth, &run);
            for (p, (x, v)) in run.periods.iter_mut().zip(motion) {
                (p.1, p.2) = (x, v);
            }
            runs.push(run);
        }
        // starting from a car whose brake is already near its limit
        let start = CarParams {
            brake: 900.0,
            ..truth.clone()
        };
        let fit = fit_runs(&start, &runs);
        fit.car
            .validate()
            .unwrap_or_else(|e| panic!("{e}: {:?}", fit.theta));
        assert!(fit.rms_x < 0.01, "the runs are fitted: {}", fit.rms_x);
    }
}
