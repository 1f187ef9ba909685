//! Triangle → trapezoid geometry (TR-IIS-22-001, Section 5 and Appendix, re-derived).
//!
//! Reference triangle for distance L under acceleration bound a: base `T = 2 sqrt(L/a)`, height
//! `h = sqrt(a L)`, side slopes ±a. A trapezoid with the same side slopes, area `r_A` times the
//! triangle's and height `r_h h` has lower base `(r_A/r_h + r_h) T/2` and upper base
//! `(r_A/r_h − r_h) T/2`; it exists iff `0 < r_h <= sqrt(r_A)`. Given the lower base `λ T`
//! instead, `r_h = λ − sqrt(λ² − r_A)` (needs `λ >= sqrt(r_A)`) and the upper base is
//! `sqrt(λ² − r_A) T`.
//!
//! T²-profile: a lower (base) trapezoid (area share r_A1, height r_h1 h) with an upper trapezoid
//! (r_A2 = 1 − r_A1, r_h2 h) standing on its top, centred. It fits iff each trapezoid exists and
//! the upper one's *lower* base is at most the lower one's *upper* base:
//! `r_A2/r_h2 + r_h2 <= r_A1/r_h1 − r_h1`.

/// Why a request cannot be met.
#[derive(Debug, Clone, PartialEq)]
pub struct Refusal {
    pub reason: String,
    pub limit: String,
    pub value: f64,
    pub bound: f64,
}

fn refuse(reason: impl Into<String>, limit: &str, value: f64, bound: f64) -> Refusal {
    Refusal {
        reason: reason.into(),
        limit: limit.into(),
        value,
        bound,
    }
}

/// The reference triangle for distance `l` (m) under acceleration bound `a` (m/s²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Triangle {
    pub l: f64,
    pub a: f64,
    /// Base (travel time), s.
    pub t: f64,
    /// Height (peak speed), m/s.
    pub h: f64,
}

impl Triangle {
    /// Closed form.
    pub fn new(l: f64, a: f64) -> Self {
        Triangle {
            l,
            a,
            t: 2.0 * (l / a).sqrt(),
            h: (a * l).sqrt(),
        }
    }
    /// The Appendix's way: Newton's iteration for T from a first guess `t0` (e.g. the learned
    /// travel time), then h = a T / 2.
    pub fn by_newton(l: f64, a: f64, t0: f64) -> Self {
        if !(t0 > 0.0 && t0.is_finite()) {
            return Triangle::new(l, a);
        }
        let (t, _) = newton_triangle_time(l, a, t0);
        Triangle {
            l,
            a,
            t,
            h: a * t / 2.0,
        }
    }
}

/// The Appendix's Newton iteration for the triangle time, `T <- (T + 4L/(aT))/2`, from `t0`.
/// Returns the iterate after convergence (|ΔT| <= 1e-15 T) and the number of iterations.
pub fn newton_triangle_time(l: f64, a: f64, t0: f64) -> (f64, usize) {
    let mut t = t0;
    for k in 1..=200 {
        let next = 0.5 * (t + 4.0 * l / (a * t));
        if (next - t).abs() <= 1e-15 * next {
            return (next, k);
        }
        t = next;
    }
    (t, 200)
}

/// Height ratio of a trapezoid with area share `r_a` and lower base `lambda` T.
pub fn height_from_base(lambda: f64, r_a: f64) -> Result<f64, Refusal> {
    if lambda < r_a.sqrt() {
        return Err(refuse(
            format!(
                "a trapezoid of area share {r_a} needs a lower base of at least sqrt(r-a) = {} triangle bases",
                r_a.sqrt()
            ),
            "lambda >= sqrt(r-a)",
            lambda,
            r_a.sqrt(),
        ));
    }
    Ok(lambda - (lambda * lambda - r_a).sqrt())
}

/// Lower and upper base ratios (multiples of T) of a trapezoid (r_a, r_h).
/// Smallest height ratio a request may ask for: the cruise then lasts ~1/(2 r-h) triangle
/// durations, and below this the short ramps vanish in the long cruise's rounding.
pub const MIN_RATIO: f64 = 1e-6;

pub fn bases(r_a: f64, r_h: f64) -> Result<(f64, f64), Refusal> {
    if !(r_h > 0.0) {
        return Err(refuse(
            "the height ratio must be positive",
            "r-h > 0",
            r_h,
            0.0,
        ));
    }
    if r_h < MIN_RATIO {
        return Err(refuse(
            format!(
                "a height ratio below {MIN_RATIO:e} would stretch the profile over more than {:e} triangle durations, past what the breakpoints' precision holds",
                0.5 / MIN_RATIO
            ),
            "r-h >= 1e-6",
            r_h,
            MIN_RATIO,
        ));
    }
    if r_h > r_a.sqrt() * (1.0 + 1e-12) {
        return Err(refuse(
            format!(
                "a trapezoid with area share {r_a} and the triangle's slopes is at most sqrt(r-a) = {} times as high",
                r_a.sqrt()
            ),
            "r-h <= sqrt(r-a)",
            r_h,
            r_a.sqrt(),
        ));
    }
    let r_h = r_h.min(r_a.sqrt());
    Ok(((r_a / r_h + r_h) / 2.0, ((r_a / r_h - r_h) / 2.0).max(0.0)))
}

/// A T-profile with height ratio `r_h`: breakpoints (t, v).
pub fn t_profile(tri: &Triangle, r_h: f64) -> Result<Vec<(f64, f64)>, Refusal> {
    let (lo, _) = bases(1.0, r_h)?;
    let v = r_h * tri.h;
    let te = lo * tri.t;
    let ramp = v / tri.a;
    Ok(dedupe(vec![
        (0.0, 0.0),
        (ramp, v),
        (te - ramp, v),
        (te, 0.0),
    ]))
}

/// A T²-profile: lower trapezoid (r_a1, r_h1), upper trapezoid (1 − r_a1, r_h2), centred.
pub fn t2_profile(
    tri: &Triangle,
    r_a1: f64,
    r_h1: f64,
    r_h2: f64,
) -> Result<Vec<(f64, f64)>, Refusal> {
    if !(r_a1 > 0.0 && r_a1 < 1.0) {
        return Err(refuse(
            "the area share of the lower trapezoid must be in (0, 1)",
            "0 < r-a1 < 1",
            r_a1,
            1.0,
        ));
    }
    let r_a2 = 1.0 - r_a1;
    let (lo1, up1) = bases(r_a1, r_h1).map_err(|r| Refusal {
        limit: r.limit.replace("r-h", "r-h1").replace("r-a", "r-a1"),
        ..r
    })?;
    let (lo2, _) = bases(r_a2, r_h2).map_err(|r| Refusal {
        limit: r.limit.replace("r-h", "r-h2").replace("r-a", "r-a2"),
        ..r
    })?;
    if lo2 > up1 * (1.0 + 1e-12) {
        return Err(refuse(
            format!(
                "the upper trapezoid's lower base ({:.6} T) is wider than the lower trapezoid's upper base ({:.6} T) it stands on",
                lo2, up1
            ),
            "r-a2/r-h2 + r-h2 <= r-a1/r-h1 - r-h1",
            lo2,
            up1,
        ));
    }
    let (t, a) = (tri.t, tri.a);
    let (v1, v2) = (r_h1 * tri.h, r_h2 * tri.h);
    let te = lo1 * t;
    let xs = (te - lo2 * t) / 2.0;
    let xe = xs + lo2 * t;
    Ok(dedupe(vec![
        (0.0, 0.0),
        (v1 / a, v1),
        (xs, v1),
        (xs + v2 / a, v1 + v2),
        (xe - v2 / a, v1 + v2),
        (xe, v1),
        (te - v1 / a, v1),
        (te, 0.0),
    ]))
}

/// Drop breakpoints that repeat the previous time (zero-length segments).
fn dedupe(points: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(points.len());
    for p in points {
        match out.last() {
            Some(q) if (p.0 - q.0).abs() <= 1e-12 * (1.0 + p.0.abs()) => {}
            _ => out.push(p),
        }
    }
    out
}

/// Area under a piecewise-linear profile (m).
pub fn area(points: &[(f64, f64)]) -> f64 {
    points
        .windows(2)
        .map(|w| (w[1].0 - w[0].0) * (w[0].1 + w[1].1) / 2.0)
        .sum()
}

/// Height ratio of a T-profile that takes `lambda` times the triangle's time.
pub fn r_h_for_duration(lambda: f64) -> Result<f64, Refusal> {
    if lambda < 1.0 {
        return Err(refuse(
            "no profile within the acceleration bound is faster than the triangle",
            "t-ex >= T (triangle time)",
            lambda,
            1.0,
        ));
    }
    height_from_base(lambda, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn newton_converges_to_the_closed_form() {
        for (l, a, t0) in [
            (5.0, 8.0, 3.0),
            (1.3, 2.0, 0.1),
            (100.0, 0.5, 50.0),
            (5.0, 8.0, 1.58),
        ] {
            let exact = Triangle::new(l, a);
            let (t, iters) = newton_triangle_time(l, a, t0);
            assert!(
                (t - exact.t).abs() <= 1e-14 * exact.t,
                "L={l} a={a}: {t} vs {}",
                exact.t
            );
            assert!(iters < 60, "{iters} iterations");
            let tri = Triangle::by_newton(l, a, t0);
            assert!((tri.h - exact.h).abs() <= 1e-13 * exact.h);
        }
    }
}
