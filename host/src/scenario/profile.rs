//! Velocity profiles on the host side of `pilco-host profile`: extracting the learned triangle
//! from an executed trajectory, sampling setpoints, and checking whether the plant can follow a
//! profile within u_max (the friction-aware optimum under a speed limit is
//! [`crate::linear::speed_limit`]).

use serde::Serialize;

pub use crate::linear::speed_limit::Points;

/// A triangle fitted to a sampled velocity trace.
#[derive(Clone, Debug, Serialize)]
pub struct TriangleFit {
    /// Time of the peak (the switch), s.
    pub t_switch: f64,
    /// Travel time (the base), s.
    pub t_travel: f64,
    /// Peak speed, m/s.
    pub peak: f64,
    /// Root-mean-square residual of the fit over the samples up to `t_travel` (m/s).
    pub rms: f64,
    /// Share of the trace's variance the triangle explains (R²) over the motion.
    pub r2: f64,
    /// Area of the triangle (m) and the distance the trace covered (m).
    pub area: f64,
    pub distance: f64,
    /// Slopes of the two sides (m/s²).
    pub accel: f64,
    pub decel: f64,
}

fn tri(t: f64, ts: f64, tt: f64, h: f64) -> f64 {
    if t <= 0.0 || t >= tt {
        0.0
    } else if t <= ts {
        h * t / ts
    } else {
        h * (tt - t) / (tt - ts)
    }
}

/// Least-squares triangle starting at (0, 0) for samples (t_k, v_k): a pattern search over
/// (switch, end); the height is the linear least-squares optimum, or `2 area / end` when the
/// triangle must cover a given distance `area`.
pub fn fit_triangle(times: &[f64], v: &[f64], area: Option<f64>) -> Option<TriangleFit> {
    let n = times.len();
    if n < 4 {
        return None;
    }
    let (kpk, &peak) = v.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1))?;
    if !(peak > 0.0) {
        return None;
    }
    let tmax = times[n - 1];
    let sse = |ts: f64, tt: f64| -> (f64, f64) {
        let (mut num, mut den) = (0.0, 0.0);
        for k in 0..n {
            let b = tri(times[k], ts, tt, 1.0);
            num += b * v[k];
            den += b * b;
        }
        let h = match area {
            Some(a) => 2.0 * a / tt,
            None if den > 0.0 => num / den,
            None => 0.0,
        };
        let e: f64 = (0..n)
            .map(|k| (v[k] - h * tri(times[k], ts, tt, 1.0)).powi(2))
            .sum();
        (e, h)
    };
    // The trace ends where it first falls back to 5 % of the peak after it.
    let kend = (kpk..n).find(|&k| v[k] <= 0.05 * peak).unwrap_or(n - 1);
    let (mut ts, mut tt) = (times[kpk].max(1e-6), times[kend].max(times[kpk] + 1e-6));
    let mut step = (tt / 4.0).max(1e-3);
    let mut best = sse(ts, tt).0;
    for _ in 0..60 {
        let mut improved = false;
        for (dts, dtt) in [
            (step, 0.0),
            (-step, 0.0),
            (0.0, step),
            (0.0, -step),
            (step, step),
            (-step, -step),
        ] {
            let (a, b) = (ts + dts, tt + dtt);
            if a <= 0.0 || b <= a || b > tmax {
                continue;
            }
            let e = sse(a, b).0;
            if e < best {
                best = e;
                ts = a;
                tt = b;
                improved = true;
            }
        }
        if !improved {
            step /= 2.0;
            if step < 1e-7 {
                break;
            }
        }
    }
    let (_, h) = sse(ts, tt);
    let motion: Vec<usize> = (0..n).filter(|&k| times[k] <= tt).collect();
    let mean = motion.iter().map(|&k| v[k]).sum::<f64>() / motion.len() as f64;
    let ss_tot: f64 = motion.iter().map(|&k| (v[k] - mean).powi(2)).sum();
    let ss_res: f64 = motion
        .iter()
        .map(|&k| (v[k] - tri(times[k], ts, tt, h)).powi(2))
        .sum();
    let distance = (1..n)
        .map(|k| (times[k] - times[k - 1]) * (v[k] + v[k - 1]) / 2.0)
        .sum();
    Some(TriangleFit {
        t_switch: ts,
        t_travel: tt,
        peak: h,
        rms: (ss_res / motion.len() as f64).sqrt(),
        r2: if ss_tot > 0.0 {
            1.0 - ss_res / ss_tot
        } else {
            0.0
        },
        area: h * tt / 2.0,
        distance,
        accel: h / ts,
        decel: h / (tt - ts),
    })
}

/// Distance, duration and peak of a profile.
pub fn stats(p: &[(f64, f64)]) -> (f64, f64, f64) {
    let dist = p
        .windows(2)
        .map(|w| (w[1].0 - w[0].0) * (w[0].1 + w[1].1) / 2.0)
        .sum();
    let dur = p.last().map(|l| l.0).unwrap_or(0.0) - p.first().map(|f| f.0).unwrap_or(0.0);
    let peak = p.iter().fold(0.0f64, |m, q| m.max(q.1.abs()));
    (dist, dur, peak)
}

/// The force the plant needs to follow the profile exactly, m a + c v: its largest magnitude
/// (at a breakpoint, since a is piecewise constant and v linear in between).
pub fn max_force(p: &[(f64, f64)], m: f64, c: f64) -> f64 {
    let mut f = 0.0f64;
    for w in p.windows(2) {
        let a = (w[1].1 - w[0].1) / (w[1].0 - w[0].0);
        for v in [w[0].1, w[1].1] {
            f = f.max((m * a + c * v).abs());
        }
    }
    f
}

/// Setpoints (t, x, v, a) every `dt` along the profile, starting at position 0.
/// Most setpoints `profile` writes per profile.
pub const MAX_SETPOINTS: usize = 100_000;

/// The number of setpoints of `p` at interval `dt`, refused above [`MAX_SETPOINTS`].
pub fn setpoint_count(p: &[(f64, f64)], dt: f64) -> Result<usize, String> {
    let t_end = p.last().map(|l| l.0).unwrap_or(0.0);
    let n = (t_end / dt).ceil();
    if !(dt > 0.0 && n.is_finite() && n < MAX_SETPOINTS as f64) {
        return Err(format!(
            "a profile of {t_end:.6} s at setpoints every {dt} s needs {n} setpoints; at most {MAX_SETPOINTS} are written (use a larger --dt)"
        ));
    }
    Ok(n as usize)
}

/// Position, velocity and acceleration every `dt` along `p` (see [`setpoint_count`] for the
/// bound on their number; call it first).
pub fn setpoints(p: &[(f64, f64)], dt: f64) -> Vec<[f64; 4]> {
    let t_end = p.last().map(|l| l.0).unwrap_or(0.0);
    let n = setpoint_count(p, dt).unwrap_or(0);
    let mut out = Vec::with_capacity(n + 1);
    for k in 0..=n {
        let t = (k as f64 * dt).min(t_end);
        let (mut x, mut v, mut a) = (0.0, 0.0, 0.0);
        for w in p.windows(2) {
            let (t0, v0, t1, v1) = (w[0].0, w[0].1, w[1].0, w[1].1);
            let slope = (v1 - v0) / (t1 - t0);
            if t >= t1 {
                x += (t1 - t0) * (v0 + v1) / 2.0;
                continue;
            }
            if t > t0 {
                let tau = t - t0;
                x += v0 * tau + slope * tau * tau / 2.0;
                v = v0 + slope * tau;
                a = slope;
            } else if t == t0 {
                v = v0;
                a = slope;
            }
            break;
        }
        if t >= t_end {
            v = p.last().map(|l| l.1).unwrap_or(0.0);
            a = 0.0;
        }
        out.push([t, x, v, a]);
        if t >= t_end {
            break;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fits_a_sampled_triangle() {
        let (ts, tt, h) = (0.8, 1.6, 6.4);
        let times: Vec<f64> = (0..=40).map(|k| k as f64 * 0.1).collect();
        let v: Vec<f64> = times.iter().map(|t| tri(*t, ts, tt, h)).collect();
        let f = fit_triangle(&times, &v, None).unwrap();
        let g = fit_triangle(&times, &v, Some(ts * 0.0 + h * tt / 2.0)).unwrap();
        assert!(
            (g.area - h * tt / 2.0).abs() < 1e-12 && (g.t_travel - tt).abs() < 1e-3,
            "{g:?}"
        );
        assert!(
            (f.t_switch - ts).abs() < 1e-4
                && (f.t_travel - tt).abs() < 1e-4
                && (f.peak - h).abs() < 1e-3,
            "{f:?}"
        );
        assert!(f.r2 > 0.9999 && f.rms < 1e-3);
    }

    #[test]
    fn setpoints_and_forces() {
        let p = vec![(0.0, 0.0), (0.5, 4.0), (1.5, 4.0), (2.0, 0.0)];
        let s = setpoints(&p, 0.1);
        let last = s.last().unwrap();
        assert!(
            (last[0] - 2.0).abs() < 1e-12 && (last[1] - 6.0).abs() < 1e-9 && last[2].abs() < 1e-12
        );
        assert!((s[5][2] - 4.0).abs() < 1e-12 && (s[3][3] - 8.0).abs() < 1e-12);
        assert!((max_force(&p, 0.5, 0.1) - 4.4).abs() < 1e-12);
        assert_eq!(stats(&p), (6.0, 2.0, 4.0));
    }
}
