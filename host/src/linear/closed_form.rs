//! The time optimum of the bounded-input double integrator with viscous friction,
//! `m dv/dt = −c v + u`, `|u| <= U`, rest to rest over distance L.
//!
//! Continuous time (Pontryagin: bang-bang, one switch). With a = c/m, accelerating from rest
//! for t₁ gives `v₁ = (U/c)(1 − e^{−a t₁})` and `x₁ = (U/c)(t₁ − (1 − e^{−a t₁})/a)`; braking
//! with −U stops after `τ₂ = ln(1 + c v₁/U)/a` and covers `x₂ = v₁/a − (U/c) τ₂`. The switch time
//! solves `x₁(t₁) + x₂(t₁) = L` (monotone in t₁; solved by bisection to machine precision) and
//! `T* = t₁ + τ₂`. For c = 0: `t₁ = sqrt(L m/U)`, `T* = 2 t₁`.
//!
//! Discrete time (zero-order hold, step dt): x_{k+1} = A x_k + B u_k. The states reachable from
//! rest in N steps form the zonotope `Σ_k A^{N−1−k} B [−U, U]`; a point is inside a planar
//! zonotope iff for the normal n of every generator, `|n·p| <= Σ_j |n·g_j|` (its facets are
//! exactly those normals). The minimum N is found by testing N = 1, 2, … — an exact method, no
//! LP solver needed. A target region (a box) is handled by adding its half-widths as two more
//! generators.

use serde::{Deserialize, Serialize};

/// Plant parameters of the optimum: `m x'' = −k x − c x' + u`, |u| <= U, rest to rest over L.
/// The continuous-time optimum is for k = 0 (the double integrator with friction); the
/// discrete-time minimum for any k >= 0 (with a spring, a mass-spring-damper).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Params {
    pub m: f64,
    pub c: f64,
    pub u_max: f64,
    pub length: f64,
    pub dt: f64,
    /// Spring constant (N/m); 0 for the double integrator.
    #[serde(default)]
    pub k: f64,
}

/// Most zero-order-hold steps the discrete-time minimum is searched over (the search costs
/// O(N²)); an optimum that needs more is reported as out of range, not searched for hours.
pub const MAX_STEPS: usize = 10_000;

impl Params {
    /// Every parameter finite and within its documented range (the error names it): m in
    /// (0, 1e6] kg, c in [0, 1e6] N s/m, u-max in (0, 1e9] N, length in (0, 1e9] m, dt in
    /// [1e-6, 1e3] s.
    pub fn check(&self) -> Result<(), String> {
        for (name, v, lo, hi, closed) in [
            ("m", self.m, 0.0, 1e6, false),
            ("c", self.c, 0.0, 1e6, true),
            ("k", self.k, 0.0, 1e6, true),
            ("u-max", self.u_max, 0.0, 1e9, false),
            ("length", self.length, 0.0, 1e9, false),
            ("dt", self.dt, 1e-6, 1e3, true),
        ] {
            let above = if closed { v >= lo } else { v > lo };
            if !(v.is_finite() && above && v <= hi) {
                return Err(format!(
                    "{name} must be in {}{lo}, {}], got {v}",
                    if closed { "[" } else { "(" },
                    crate::plugin::validate::bound(hi)
                ));
            }
        }
        Ok(())
    }
}

/// The fewest steps into the box ±`tol` around the target, if the continuous optimum says it
/// takes at most [`MAX_STEPS`] (else `Err` with the estimate): `discrete_min_steps` bounded.
pub fn bounded_min_steps(p: &Params, tol: [f64; 2]) -> Result<Option<usize>, String> {
    if !(tol.iter().all(|t| t.is_finite() && *t >= 0.0)) {
        return Err(format!(
            "the target region's half-widths must be finite and >= 0, got {tol:?}"
        ));
    }
    // the continuous optimum without the spring estimates the number of steps (a spring that
    // pulls back takes longer: search up to four times as far)
    let t_star = continuous(&Params { k: 0.0, ..*p })?.t_star;
    let factor = if p.k > 0.0 { 4.0 } else { 1.0 };
    let steps = factor * t_star / p.dt;
    if !(steps <= MAX_STEPS as f64) {
        return Err(format!(
            "the optimum takes about {steps:.0} steps of dt = {} s; the discrete minimum is searched over at most {MAX_STEPS} steps (use a larger dt)",
            p.dt
        ));
    }
    // the discrete minimum is never below the continuous one; allow a generous margin above
    Ok(discrete_min_steps(p, tol, (2.0 * steps) as usize + 20))
}

/// The continuous-time optimum.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Continuous {
    pub t_switch: f64,
    pub t_star: f64,
    pub peak_speed: f64,
}

fn accel_phase(t1: f64, p: &Params) -> (f64, f64) {
    let (u, m, c) = (p.u_max, p.m, p.c);
    if c == 0.0 {
        return (u / m * t1 * t1 / 2.0, u / m * t1);
    }
    let a = c / m;
    let v1 = (u / c) * -(-a * t1).exp_m1();
    let x1 = (u / c) * (t1 + (-a * t1).exp_m1() / a);
    (x1, v1)
}

fn brake_phase(v1: f64, p: &Params) -> (f64, f64) {
    let (u, m, c) = (p.u_max, p.m, p.c);
    if c == 0.0 {
        let tau = v1 * m / u;
        return (v1 * tau / 2.0, tau);
    }
    let a = c / m;
    let tau = (c * v1 / u).ln_1p() / a;
    (v1 / a - (u / c) * tau, tau)
}

/// The continuous-time optimum (errors name the invalid parameter); without a spring only.
pub fn continuous(p: &Params) -> Result<Continuous, String> {
    p.check()?;
    if p.k != 0.0 {
        return Err("the closed-form time optimum is for k = 0 (no spring)".into());
    }
    let dist = |t1: f64| {
        let (x1, v1) = accel_phase(t1, p);
        x1 + brake_phase(v1, p).0
    };
    let (mut lo, mut hi) = (0.0, (p.length * p.m / p.u_max).sqrt().max(1e-9));
    while dist(hi) < p.length {
        hi *= 2.0;
        if hi > 1e12 {
            return Err("no switch time found (distance unreachable)".into());
        }
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if dist(mid) < p.length {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-15 * hi {
            break;
        }
    }
    let t1 = 0.5 * (lo + hi);
    let (_, v1) = accel_phase(t1, p);
    let (_, tau) = brake_phase(v1, p);
    Ok(Continuous {
        t_switch: t1,
        t_star: t1 + tau,
        peak_speed: v1,
    })
}

/// The control of the continuous optimum at time t (+U, then −U, then 0).
pub fn optimal_control(t: f64, opt: &Continuous, u_max: f64) -> f64 {
    if t < opt.t_switch {
        u_max
    } else if t < opt.t_star {
        -u_max
    } else {
        0.0
    }
}

/// Position and velocity of the continuous optimum at time t.
pub fn optimal_state(t: f64, opt: &Continuous, p: &Params) -> (f64, f64) {
    if t <= opt.t_switch {
        return accel_phase(t, p);
    }
    let (x1, v1) = accel_phase(opt.t_switch, p);
    let tau = (t - opt.t_switch).min(opt.t_star - opt.t_switch);
    if p.c == 0.0 {
        let acc = p.u_max / p.m;
        return (x1 + v1 * tau - acc * tau * tau / 2.0, v1 - acc * tau);
    }
    let a = p.c / p.m;
    let uc = p.u_max / p.c;
    let v = -uc + (v1 + uc) * (-a * tau).exp();
    let x = x1 - uc * tau + (v1 + uc) * -(-a * tau).exp_m1() / a;
    (x, v)
}

/// The exact zero-order-hold matrices (A, B) of one step: closed form without a spring, the
/// matrix exponential of the augmented system [[A, B], [0, 0]] dt with one.
pub fn zoh_matrices(p: &Params) -> ([[f64; 2]; 2], [f64; 2]) {
    if p.k != 0.0 {
        let (m, c, k, dt) = (p.m, p.c, p.k, p.dt);
        let a = nalgebra::Matrix3::new(
            0.0,
            dt,
            0.0, //
            -k / m * dt,
            -c / m * dt,
            dt / m, //
            0.0,
            0.0,
            0.0,
        );
        let e = a.exp();
        return (
            [[e[(0, 0)], e[(0, 1)]], [e[(1, 0)], e[(1, 1)]]],
            [e[(0, 2)], e[(1, 2)]],
        );
    }
    let (m, c, dt) = (p.m, p.c, p.dt);
    let a = c / m;
    let (phi1, phi2, decay) = if a * dt < 1e-9 {
        (dt, dt * dt / 2.0, 1.0)
    } else {
        let phi1 = -(-a * dt).exp_m1() / a;
        (phi1, (dt - phi1) / a, (-a * dt).exp())
    };
    ([[1.0, phi1], [0.0, decay]], [phi2 / m, phi1 / m])
}

fn in_zonotope(p: [f64; 2], gens: &[[f64; 2]]) -> bool {
    gens.iter().filter(|g| g[0] != 0.0 || g[1] != 0.0).all(|g| {
        let n = [-g[1], g[0]];
        let lhs = (n[0] * p[0] + n[1] * p[1]).abs();
        let rhs: f64 = gens.iter().map(|h| (n[0] * h[0] + n[1] * h[1]).abs()).sum();
        lhs <= rhs * (1.0 + 1e-12) + 1e-15
    })
}

/// Smallest number of steps N that can bring the plant from rest at 0 into the box
/// `[L ± tol[0]] x [0 ± tol[1]]` (tol = [0, 0]: exactly onto [L, 0]), with |u_k| <= U.
pub fn discrete_min_steps(p: &Params, tol: [f64; 2], max_steps: usize) -> Option<usize> {
    let (a, b) = zoh_matrices(p);
    let target = [p.length, 0.0];
    // generators g_k = A^{N-1-k} B U, built newest first: A^0 B, A^1 B, ...
    let mut gens: Vec<[f64; 2]> = vec![[tol[0], 0.0], [0.0, tol[1]]];
    let mut g = [b[0] * p.u_max, b[1] * p.u_max];
    for n in 1..=max_steps {
        gens.push(g);
        if in_zonotope(target, &gens) {
            return Some(n);
        }
        g = [
            a[0][0] * g[0] + a[0][1] * g[1],
            a[1][0] * g[0] + a[1][1] * g[1],
        ];
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn study(c: f64) -> Params {
        Params {
            k: 0.0,
            m: 0.5,
            c,
            u_max: 4.0,
            length: 5.0,
            dt: 0.1,
        }
    }

    #[test]
    fn matches_the_study_check_values() {
        let o = continuous(&study(0.0)).unwrap();
        assert!(
            (o.t_switch - 0.79057).abs() < 1e-5 && (o.t_star - 1.58114).abs() < 1e-5,
            "{o:?}"
        );
        let o = continuous(&study(0.1)).unwrap();
        assert!(
            (o.t_switch - 0.854717).abs() < 1e-6 && (o.t_star - 1.58443).abs() < 1e-5,
            "{o:?}"
        );
        // The trajectory ends at rest at L.
        let (x, v) = optimal_state(o.t_star, &o, &study(0.1));
        assert!((x - 5.0).abs() < 1e-9 && v.abs() < 1e-9, "({x}, {v})");
    }

    #[test]
    fn discrete_minimum_is_consistent_with_the_continuous_one() {
        for c in [0.0, 0.1] {
            let p = study(c);
            let n = discrete_min_steps(&p, [0.0, 0.0], 1000).unwrap();
            let t = continuous(&p).unwrap().t_star;
            // No control held for whole steps can beat the continuous optimum.
            assert!(n as f64 * p.dt >= t - 1e-9, "c={c}: {n} steps vs T* = {t}");
            assert!((n as f64 * p.dt) < t + 0.3, "c={c}: {n} steps vs T* = {t}");
            let region = discrete_min_steps(&p, [0.1, 0.3], 1000).unwrap();
            assert!(region <= n);
        }
    }

    #[test]
    fn zonotope_membership_agrees_with_a_brute_force_search() {
        // For N = 3 with u in {-U, ..., U} on a fine grid, every reachable point is inside.
        let p = study(0.1);
        let (a, b) = zoh_matrices(&p);
        let step = |x: [f64; 2], u: f64| {
            [
                a[0][0] * x[0] + a[0][1] * x[1] + b[0] * u,
                a[1][1] * x[1] + b[1] * u,
            ]
        };
        let gens: Vec<[f64; 2]> = (0..3)
            .map(|k| {
                let mut g = [b[0] * p.u_max, b[1] * p.u_max];
                for _ in 0..k {
                    g = [a[0][0] * g[0] + a[0][1] * g[1], a[1][1] * g[1]];
                }
                g
            })
            .collect();
        for i in 0..=10 {
            for j in 0..=10 {
                for k in 0..=10 {
                    let u = |q: i32| p.u_max * (q as f64 / 5.0 - 1.0);
                    let x = step(step(step([0.0, 0.0], u(i)), u(j)), u(k));
                    assert!(in_zonotope(x, &gens));
                }
            }
        }
        assert!(!in_zonotope([10.0, 0.0], &gens));
    }
}
