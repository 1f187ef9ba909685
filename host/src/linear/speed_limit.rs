//! The friction-aware time optimum of the double-integrator form under a speed limit |v| <= V:
//! accelerate with +U, cruise at V holding u = c V, brake with −U (the closed form the
//! references of a plant declaring that form use, and `pilco-host profile`).

/// A piecewise-linear velocity profile as (t, v) breakpoints.
pub type Points = Vec<(f64, f64)>;

/// The friction-aware time optimum under a velocity limit: accelerate with +U, cruise at v_max
/// holding u = c v_max, brake with −U (if the limit is reached at all; otherwise the
/// unconstrained bang-bang optimum). Returns (duration, breakpoints sampled densely enough to
/// plot, peak speed).
pub fn friction_optimum(
    m: f64,
    c: f64,
    u: f64,
    length: f64,
    v_max: Option<f64>,
) -> Result<(f64, Points, f64), String> {
    let p = super::closed_form::Params {
        k: 0.0,
        m,
        c,
        u_max: u,
        length,
        dt: 0.1,
    };
    let free = super::closed_form::continuous(&p)?;
    let sample = |tend: f64, f: &dyn Fn(f64) -> f64| -> Points {
        (0..=200)
            .map(|k| k as f64 * tend / 200.0)
            .map(|t| (t, f(t)))
            .collect()
    };
    let limit = match v_max {
        Some(v) if v < free.peak_speed => v,
        _ => {
            let pts = sample(free.t_star, &|t| {
                super::closed_form::optimal_state(t, &free, &p).1
            });
            return Ok((free.t_star, pts, free.peak_speed));
        }
    };
    if c > 0.0 && limit >= u / c {
        return Err(format!(
            "v-max = {limit} m/s is not below the top speed U/c = {} m/s",
            u / c
        ));
    }
    // time and distance to reach the limit from rest with +U
    let (t1, x1) = if c == 0.0 {
        let t1 = limit * m / u;
        (t1, u / m * t1 * t1 / 2.0)
    } else {
        let a = c / m;
        let t1 = -(1.0 - limit * c / u).ln() / a;
        (t1, (u / c) * (t1 + (-a * t1).exp_m1() / a))
    };
    // braking from the limit with −U
    let (t3, x3) = if c == 0.0 {
        let t3 = limit * m / u;
        (t3, limit * t3 / 2.0)
    } else {
        let a = c / m;
        let t3 = (c * limit / u).ln_1p() / a;
        (t3, limit / a - (u / c) * t3)
    };
    let cruise = (length - x1 - x3) / limit;
    if cruise < 0.0 {
        return Err(
            "inconsistent: the limit is reached but accelerating and braking overshoot".into(),
        );
    }
    let total = t1 + cruise + t3;
    let vel = |t: f64| -> f64 {
        if t <= t1 {
            if c == 0.0 {
                u / m * t
            } else {
                (u / c) * -(-(c / m) * t).exp_m1()
            }
        } else if t <= t1 + cruise {
            limit
        } else {
            let tau = (t - t1 - cruise).min(t3);
            if c == 0.0 {
                limit - u / m * tau
            } else {
                -u / c + (limit + u / c) * (-(c / m) * tau).exp()
            }
        }
    };
    Ok((total, sample(total, &vel), limit))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn friction_optimum_under_a_velocity_limit() {
        // Without a limit: the bang-bang optimum.
        let (t, _, peak) = friction_optimum(0.5, 0.1, 4.0, 5.0, None).unwrap();
        assert!((t - 1.584435).abs() < 1e-5 && (peak - 6.285232).abs() < 1e-5);
        // With a limit: slower, and the distance is covered exactly.
        let (t, pts, peak) = friction_optimum(0.5, 0.1, 4.0, 5.0, Some(4.0)).unwrap();
        assert!(t > 1.6 && peak == 4.0);
        let d: f64 = pts
            .windows(2)
            .map(|w| (w[1].0 - w[0].0) * (w[0].1 + w[1].1) / 2.0)
            .sum();
        assert!((d - 5.0).abs() < 2e-3, "distance {d}");
        // Frictionless: accelerate 0.5 s, cruise, brake 0.5 s at 8 m/s²: 4 m/s · T − 2 m = 5 m.
        let (t, _, _) = friction_optimum(0.5, 0.0, 4.0, 5.0, Some(4.0)).unwrap();
        assert!((t - 1.75).abs() < 1e-12, "{t}");
    }
}
