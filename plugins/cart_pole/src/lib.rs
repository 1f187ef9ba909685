//! pilco-matlab's cart-pole swing-up (`scenarios/cartPole`, `dynamics_cp.m`): a pole of length
//! l and mass m on a cart of mass M with friction b, hanging at θ = 0, to be swung up to θ = π and
//! balanced with the cart at x = 0, force |u| <= u-max. State (x, x', θ', θ), θ an angle:
//!
//! ```text
//! x''  = (2 m l θ'² sin θ + 3 m g sin θ cos θ + 4 u − 4 b x') / (4 (M + m) − 3 m cos² θ)
//! θ''  = (−3 m l θ'² sin θ cos θ − 6 (M + m) g sin θ − 6 (u − b x') cos θ) / (4 l (M + m) − 3 m l cos² θ)
//! ```
//!
//! integrated with RK4 (40 substeps per dt) under a zero-order hold; initial state from
//! N(initial, diag(initial-std²)) (pilco: std 0.1 each), observations with Gaussian noise (pilco:
//! std 0.01 each). The task's scales make the default saturating cost pilco's `loss_cp` without
//! its cross term: the cart position at 0.25 m, the pole's angle through sin and cos at 0.5.

use pilco_sdk::gauss::rng::Rng;
use pilco_sdk::ode::rk4;
use pilco_sdk::prelude::*;
use std::f64::consts::PI;

#[derive(Clone)]
struct CartPole {
    length: f64,
    pole_mass: f64,
    cart_mass: f64,
    friction: f64,
    gravity: f64,
    u_max: f64,
    dt: f64,
    horizon: u32,
    initial: [f64; 4],
    initial_std: [f64; 4],
    obs_std: [f64; 4],
    x: [f64; 4],
    rng: Rng,
}

impl Default for CartPole {
    fn default() -> Self {
        CartPole {
            length: 0.5,
            pole_mass: 0.5,
            cart_mass: 0.5,
            friction: 0.1,
            gravity: 9.82,
            u_max: 10.0,
            dt: 0.1,
            horizon: 40,
            initial: [0.0; 4],
            initial_std: [0.1; 4],
            obs_std: [0.01; 4],
            x: [0.0; 4],
            rng: Rng::new(0),
        }
    }
}

impl CartPole {
    fn deriv(&self, z: [f64; 4], f: f64) -> [f64; 4] {
        let (l, m, mc, b, g) = (
            self.length,
            self.pole_mass,
            self.cart_mass,
            self.friction,
            self.gravity,
        );
        let (s, c) = (z[3].sin(), z[3].cos());
        let xdd = (2.0 * m * l * z[2] * z[2] * s + 3.0 * m * g * s * c + 4.0 * f - 4.0 * b * z[1])
            / (4.0 * (mc + m) - 3.0 * m * c * c);
        let tdd = (-3.0 * m * l * z[2] * z[2] * s * c
            - 6.0 * (mc + m) * g * s
            - 6.0 * (f - b * z[1]) * c)
            / (4.0 * l * (m + mc) - 3.0 * m * l * c * c);
        [z[1], xdd, tdd, z[2]]
    }

    fn advance(&self, x: [f64; 4], u: f64) -> [f64; 4] {
        rk4(x, self.dt, 40, |z| self.deriv(z, u))
    }

    fn observe(&mut self) -> Vec<f64> {
        (0..4)
            .map(|i| self.x[i] + self.obs_std[i] * self.rng.normal())
            .collect()
    }
}

fn four(v: &SettingValue, min: f64) -> Result<[f64; 4], String> {
    let xs = v.numbers()?;
    if xs.len() != 4 || xs.iter().any(|x| *x < min) {
        return Err(format!("expected four numbers >= {min}, got {xs:?}"));
    }
    Ok([xs[0], xs[1], xs[2], xs[3]])
}

impl Plant for CartPole {
    fn info(&self) -> PlantInfo {
        PlantInfo {
            name: "cart-pole".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            description: "pilco's cart-pole swing-up and balance: a pole hanging from a cart at theta = 0, to be swung up \
                          to theta = pi and balanced with the cart at x = 0; RK4 under a zero-order hold, noisy observations."
                .into(),
            state: vec![
                state("position", "m", 0.25),
                state("velocity", "m/s", 10.0),
                state("angular-velocity", "rad/s", 20.0),
                angle("angle", 0.5),
            ],
            control: vec![var("force", "N")],
            dt: self.dt,
            control_min: vec![-self.u_max],
            control_max: vec![self.u_max],
            initial_state: diag_gaussian(
                &self.initial,
                &self.initial_std.map(|s| s * s),
            ),
            task: Task {
                // an RBF policy with pseudo-targets, as pilco's settings_cp.m (which has 10
                // basis functions): on the tuning seeds 11-15, 30 of them first swung up by
                // learning episode 4-6 in 5 of 5, 10 in 3 of 4 and the host's default 100
                // weights in 1 of 5 (BENCHMARKS.md)
                suggested: vec![
                    suggest_policy("basis", SettingValue::Integer(30)),
                    suggest_policy("parametrization", SettingValue::Text("pseudo-targets".into())),
                ],
                ..task(&[0.0, 0.0, 0.0, PI], &[0.1, 1.0, 2.0, 0.2])
            },
            horizon: self.horizon,
            reset_limit_ms: 0,
            settings: vec![
                settings::number("length", 0.5, "m", "pole length l, > 0"),
                settings::number("pole-mass", 0.5, "kg", "pole mass m, > 0"),
                settings::number("cart-mass", 0.5, "kg", "cart mass M, > 0"),
                settings::number("friction", 0.1, "N s/m", "friction b between cart and ground, >= 0"),
                settings::number("gravity", 9.82, "m/s^2", "g, > 0"),
                settings::number("u-max", 10.0, "N", "force bound |u| <= u-max, > 0"),
                settings::number("dt", 0.1, "s", "sampling interval (zero-order hold), in (0, 1]"),
                settings::integer("horizon", 40, "episode length in steps, 1 to 10000"),
                settings::numbers("initial", &[0.0; 4], "m, m/s, rad/s, rad", "mean initial state"),
                settings::numbers("initial-std", &[0.1; 4], "m, m/s, rad/s, rad", "std of the initial state, >= 0"),
                settings::numbers("obs-std", &[0.01; 4], "m, m/s, rad/s, rad", "std of the observation noise, >= 0"),
            ],
        }
    }

    fn set(&mut self, key: &str, v: &SettingValue) -> Result<(), String> {
        match key {
            "length" => self.length = v.positive()?,
            "pole-mass" => self.pole_mass = v.positive()?,
            "cart-mass" => self.cart_mass = v.positive()?,
            "friction" => self.friction = v.non_negative()?,
            "gravity" => self.gravity = v.positive()?,
            "u-max" => self.u_max = v.positive()?,
            "dt" => self.dt = v.sample_interval()?,
            "horizon" => self.horizon = v.horizon()?,
            "initial" => self.initial = four(v, f64::NEG_INFINITY)?,
            "initial-std" => self.initial_std = four(v, 0.0)?,
            "obs-std" => self.obs_std = four(v, 0.0)?,
            _ => return Err("not a setting of this plant".into()),
        }
        Ok(())
    }

    fn reset(&mut self, seed: u64, episode: u32) -> Result<Vec<f64>, PluginError> {
        self.rng = Rng::with_stream(seed, episode as u64);
        for i in 0..4 {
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

pilco_sdk::export_plant!(CartPole);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn energy_is_kept_without_friction_and_force() {
        // dynamics_cp.m's energy: (M+m) x'²/2 + m l² θ'²/6 + m l (x' θ' − g) cos θ / 2
        let p = CartPole {
            friction: 0.0,
            ..CartPole::default()
        };
        let e = |z: [f64; 4]| {
            1.0 * z[1] * z[1] / 2.0
                + 0.5 * 0.25 * z[2] * z[2] / 6.0
                + 0.5 * 0.5 * (z[1] * z[2] - 9.82) * z[3].cos() / 2.0
        };
        let mut z = [0.0, 0.3, 1.0, 2.5];
        let e0 = e(z);
        for _ in 0..50 {
            z = p.advance(z, 0.0);
        }
        assert!(
            (e(z) - e0).abs() < 1e-7 * e0.abs().max(1.0),
            "{} vs {e0}",
            e(z)
        );
    }
}
