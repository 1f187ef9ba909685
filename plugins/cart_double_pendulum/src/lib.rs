//! pilco-matlab's cart-double-pendulum (`scenarios/cartDoublePendulum`, `dynamics_cdp.m`): a
//! double pendulum of rods with masses m2, m3 and lengths l2, l3 on a cart of mass m1 with
//! friction b, pushed with a force |u| <= u-max. The angles are measured from upright: the
//! pendulum hangs at θ2 = θ3 = π and is to be swung up to 0 and balanced with the cart at x = 0.
//! State (x, x', θ2', θ3', θ2, θ3), pilco's order, both angles wrapping; with δ = θ2 − θ3,
//!
//! ```text
//! [ 2 (m1 + m2 + m3)         −(m2 + 2 m3) l2 cos θ2   −m3 l3 cos θ3 ] [x'' ]   [ 2 u − 2 b x' − (m2 + 2 m3) l2 θ2'² sin θ2 − m3 l3 θ3'² sin θ3 ]
//! [ −(3 m2 + 6 m3) cos θ2    (2 m2 + 6 m3) l2         3 m3 l3 cos δ ] [θ2''] = [ (3 m2 + 6 m3) g sin θ2 − 3 m3 l3 θ3'² sin δ                  ]
//! [ −3 cos θ3                3 l2 cos δ               2 l3          ] [θ3'']   [ 3 l2 θ2'² sin δ + 3 g sin θ3                                 ]
//! ```
//!
//! integrated with RK4 (20 substeps per dt) under a zero-order hold; initial state from
//! N(initial, diag(initial-std²)) (pilco: std 0.1 for x, x' and the angular velocities, 0.01 rad
//! for the angles), observations with Gaussian noise (pilco: std 0.01 each), every draw from
//! (seed, episode). pilco's settings: dt = 0.05 s, 100 steps (5 s), u-max = 20 N, 200 basis
//! functions of a pseudo-target RBF policy. The task's scales make the default saturating cost
//! pilco's `loss_cdp` (the outer tip's distance to the upright tip over the cart's rest point,
//! width 0.5) without its cross terms: x at 0.5 m, each angle through its sine and cosine at 0.5
//! (`loss_cdp` weighs the links with cost.p = [1, 1], not their 0.6 m);
//! `examples/cart-double-pendulum.toml` gives `loss_cdp` itself.

use pilco_sdk::gauss::rng::Rng;
use pilco_sdk::ode::{rk4, solve3};
use pilco_sdk::prelude::*;
use std::f64::consts::PI;

#[derive(Clone)]
struct CartDoublePendulum {
    cart_mass: f64,
    masses: [f64; 2],
    lengths: [f64; 2],
    friction: f64,
    gravity: f64,
    u_max: f64,
    dt: f64,
    horizon: u32,
    initial: [f64; 6],
    initial_std: [f64; 6],
    obs_std: [f64; 6],
    x: [f64; 6],
    rng: Rng,
}

impl Default for CartDoublePendulum {
    fn default() -> Self {
        CartDoublePendulum {
            cart_mass: 0.5,
            masses: [0.5, 0.5],
            lengths: [0.6, 0.6],
            friction: 0.1,
            gravity: 9.82,
            u_max: 20.0,
            dt: 0.05,
            horizon: 100,
            initial: [0.0, 0.0, 0.0, 0.0, PI, PI],
            initial_std: [0.1, 0.1, 0.1, 0.1, 0.01, 0.01],
            obs_std: [0.01; 6],
            x: [0.0; 6],
            rng: Rng::new(0),
        }
    }
}

impl CartDoublePendulum {
    fn deriv(&self, z: [f64; 6], f: f64) -> [f64; 6] {
        let (m1, [m2, m3], [l2, l3], b, g) = (
            self.cart_mass,
            self.masses,
            self.lengths,
            self.friction,
            self.gravity,
        );
        let (s2, c2) = z[4].sin_cos();
        let (s3, c3) = z[5].sin_cos();
        let (sd, cd) = (z[4] - z[5]).sin_cos();
        let a = [
            [
                2.0 * (m1 + m2 + m3),
                -(m2 + 2.0 * m3) * l2 * c2,
                -m3 * l3 * c3,
            ],
            [
                -(3.0 * m2 + 6.0 * m3) * c2,
                (2.0 * m2 + 6.0 * m3) * l2,
                3.0 * m3 * l3 * cd,
            ],
            [-3.0 * c3, 3.0 * l2 * cd, 2.0 * l3],
        ];
        let rhs = [
            2.0 * f
                - 2.0 * b * z[1]
                - (m2 + 2.0 * m3) * l2 * z[2] * z[2] * s2
                - m3 * l3 * z[3] * z[3] * s3,
            (3.0 * m2 + 6.0 * m3) * g * s2 - 3.0 * m3 * l3 * z[3] * z[3] * sd,
            3.0 * l2 * z[2] * z[2] * sd + 3.0 * g * s3,
        ];
        let [xdd, t2dd, t3dd] = solve3(a, rhs);
        [z[1], xdd, t2dd, t3dd, z[2], z[3]]
    }

    fn advance(&self, x: [f64; 6], u: f64) -> [f64; 6] {
        rk4(x, self.dt, 20, |z| self.deriv(z, u))
    }

    /// dynamics_cdp.m's total mechanical energy (for the tests).
    #[cfg(test)]
    fn energy(&self, z: [f64; 6]) -> f64 {
        let (m1, [m2, m3], [l2, l3], g) = (self.cart_mass, self.masses, self.lengths, self.gravity);
        (m1 + m2 + m3) * z[1] * z[1] / 2.0
            + (m2 / 6.0 + m3 / 2.0) * l2 * l2 * z[2] * z[2]
            + m3 * l3 * l3 * z[3] * z[3] / 6.0
            - (m2 / 2.0 + m3) * l2 * z[1] * z[2] * z[4].cos()
            - m3 * l3 * z[1] * z[3] * z[5].cos() / 2.0
            + m3 * l2 * l3 * z[2] * z[3] * (z[4] - z[5]).cos() / 2.0
            + (m2 / 2.0 + m3) * l2 * g * z[4].cos()
            + m3 * l3 * g * z[5].cos() / 2.0
    }

    fn observe(&mut self) -> Vec<f64> {
        (0..6)
            .map(|i| self.x[i] + self.obs_std[i] * self.rng.normal())
            .collect()
    }
}

fn six(v: &SettingValue, min: f64) -> Result<[f64; 6], String> {
    let xs = v.numbers()?;
    if xs.len() != 6 || xs.iter().any(|x| *x < min || !x.is_finite()) {
        return Err(format!("expected six finite numbers >= {min}, got {xs:?}"));
    }
    Ok(std::array::from_fn(|i| xs[i]))
}

fn positive_pair(v: &SettingValue) -> Result<[f64; 2], String> {
    let xs = v.numbers()?;
    if xs.len() != 2 || xs.iter().any(|x| !(*x > 0.0) || !x.is_finite()) {
        return Err(format!("expected two finite numbers > 0, got {xs:?}"));
    }
    Ok([xs[0], xs[1]])
}

impl Plant for CartDoublePendulum {
    fn info(&self) -> PlantInfo {
        PlantInfo {
            name: "cart-double-pendulum".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            description: "pilco's cart-double-pendulum: a double pendulum hanging from a cart at theta2 = theta3 = pi, to \
                          be swung up to 0 (upright) and balanced with the cart at x = 0; RK4 under a zero-order hold, \
                          noisy observations."
                .into(),
            state: vec![
                state("position", "m", 0.5),
                state("velocity", "m/s", 20.0),
                state("angular-velocity-1", "rad/s", 20.0),
                state("angular-velocity-2", "rad/s", 20.0),
                angle("angle-1", 0.5),
                angle("angle-2", 0.5),
            ],
            control: vec![var("force", "N")],
            dt: self.dt,
            control_min: vec![-self.u_max],
            control_max: vec![self.u_max],
            initial_state: diag_gaussian(&self.initial, &self.initial_std.map(|s| s * s)),
            task: Task {
                // pilco's settings_cdp.m: nc = 200 basis functions of congp
                suggested: vec![
                    suggest_policy("basis", SettingValue::Integer(200)),
                    suggest_policy("parametrization", SettingValue::Text("pseudo-targets".into())),
                ],
                ..task(&[0.0; 6], &[0.1, 1.0, 2.0, 2.0, 0.2, 0.2])
            },
            horizon: self.horizon,
            reset_limit_ms: 0,
            settings: vec![
                settings::number("cart-mass", 0.5, "kg", "cart mass m1, > 0"),
                settings::numbers("masses", &[0.5, 0.5], "kg", "masses m2, m3 of the inner and outer rod, > 0"),
                settings::numbers("lengths", &[0.6, 0.6], "m", "lengths l2, l3 of the inner and outer rod, > 0"),
                settings::number("friction", 0.1, "N s/m", "friction b between cart and ground, >= 0"),
                settings::number("gravity", 9.82, "m/s^2", "g, > 0"),
                settings::number("u-max", 20.0, "N", "force bound |u| <= u-max, > 0"),
                settings::number("dt", 0.05, "s", "sampling interval (zero-order hold), in (0, 1]"),
                settings::integer("horizon", 100, "episode length in steps, 1 to 10000"),
                settings::numbers("initial", &[0.0, 0.0, 0.0, 0.0, PI, PI], "m, m/s, rad/s, rad/s, rad, rad", "mean initial state"),
                settings::numbers("initial-std", &[0.1, 0.1, 0.1, 0.1, 0.01, 0.01], "m, m/s, rad/s, rad/s, rad, rad", "std of the initial state, >= 0"),
                settings::numbers("obs-std", &[0.01; 6], "m, m/s, rad/s, rad/s, rad, rad", "std of the observation noise, >= 0"),
            ],
        }
    }

    fn set(&mut self, key: &str, v: &SettingValue) -> Result<(), String> {
        match key {
            "cart-mass" => self.cart_mass = v.positive()?,
            "masses" => self.masses = positive_pair(v)?,
            "lengths" => self.lengths = positive_pair(v)?,
            "friction" => self.friction = v.non_negative()?,
            "gravity" => self.gravity = v.positive()?,
            "u-max" => self.u_max = v.positive()?,
            "dt" => self.dt = v.sample_interval()?,
            "horizon" => self.horizon = v.horizon()?,
            "initial" => self.initial = six(v, f64::NEG_INFINITY)?,
            "initial-std" => self.initial_std = six(v, 0.0)?,
            "obs-std" => self.obs_std = six(v, 0.0)?,
            _ => return Err("not a setting of this plant".into()),
        }
        Ok(())
    }

    fn reset(&mut self, seed: u64, episode: u32) -> Result<Vec<f64>, PluginError> {
        self.rng = Rng::with_stream(seed, episode as u64);
        for i in 0..6 {
            self.x[i] = self.initial[i] + self.initial_std[i] * self.rng.normal();
        }
        Ok(self.observe())
    }

    fn step(&mut self, u: &[f64]) -> Result<Vec<f64>, PluginError> {
        self.x = self.advance(self.x, u[0]);
        Ok(self.observe())
    }

    fn truth(&self) -> Option<Vec<f64>> {
        Some(self.x.to_vec())
    }
}

pilco_sdk::export_plant!(CartDoublePendulum);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn energy_is_kept_without_friction_and_force() {
        let p = CartDoublePendulum {
            friction: 0.0,
            ..CartDoublePendulum::default()
        };
        let mut z = [0.1, 0.3, 0.5, -1.0, 2.5, 3.5];
        let e0 = p.energy(z);
        for _ in 0..40 {
            z = p.advance(z, 0.0);
        }
        assert!(
            (p.energy(z) - e0).abs() < 1e-7 * e0.abs().max(1.0),
            "{} vs {e0}",
            p.energy(z)
        );
    }

    #[test]
    fn a_push_moves_the_cart_its_way_and_hanging_is_stable() {
        let p = CartDoublePendulum::default();
        let z = p.advance([0.0, 0.0, 0.0, 0.0, PI, PI], 10.0);
        assert!(z[1] > 0.0 && z[0] > 0.0, "{z:?}");
        let mut down = [0.0, 0.0, 0.0, 0.0, PI + 0.01, PI];
        for _ in 0..40 {
            down = p.advance(down, 0.0);
        }
        assert!(
            (down[4] - PI).abs() < 0.05 && (down[5] - PI).abs() < 0.05,
            "{down:?}"
        );
        // upright is an equilibrium
        assert_eq!(p.advance([0.0; 6], 0.0), [0.0; 6]);
    }
}
