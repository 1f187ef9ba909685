//! pilco-matlab's pendulum swing-up (`scenarios/pendulum`): a pendulum of length l and mass m
//! (a rod, inertia m l²/3) with friction b, hanging at θ = 0, to be swung up to θ = π with a
//! torque |u| <= u-max; state (θ', θ), θ an angle,
//! `θ'' = (u − b θ' − m g l sin θ / 2) / (m l² / 3)`, integrated with RK4 (40 substeps per dt)
//! under a zero-order hold. The initial state is drawn from N(initial, diag(initial-std²)), and
//! observations carry Gaussian noise (pilco: std 0.1 rad/s and 0.01 rad); every draw comes from
//! (seed, episode).

use pilco_sdk::gauss::rng::Rng;
use pilco_sdk::ode::rk4;
use pilco_sdk::prelude::*;
use std::f64::consts::PI;

#[derive(Clone)]
struct Pendulum {
    length: f64,
    mass: f64,
    friction: f64,
    gravity: f64,
    u_max: f64,
    dt: f64,
    horizon: u32,
    initial: [f64; 2],
    initial_std: [f64; 2],
    obs_std: [f64; 2],
    x: [f64; 2],
    rng: Rng,
}

impl Default for Pendulum {
    fn default() -> Self {
        Pendulum {
            length: 1.0,
            mass: 1.0,
            friction: 0.01,
            gravity: 9.82,
            u_max: 2.5,
            dt: 0.1,
            horizon: 40,
            initial: [0.0, 0.0],
            initial_std: [0.1, 0.1],
            obs_std: [0.1, 0.01],
            x: [0.0, 0.0],
            rng: Rng::new(0),
        }
    }
}

impl Pendulum {
    fn deriv(&self, x: [f64; 2], u: f64) -> [f64; 2] {
        let (l, m) = (self.length, self.mass);
        let acc = (u - self.friction * x[0] - m * self.gravity * l * x[1].sin() / 2.0)
            / (m * l * l / 3.0);
        [acc, x[0]]
    }

    /// RK4 over one step of dt with the control held.
    fn advance(&self, x: [f64; 2], u: f64) -> [f64; 2] {
        rk4(x, self.dt, 40, |z| self.deriv(z, u))
    }

    fn observe(&mut self) -> Vec<f64> {
        (0..2)
            .map(|i| self.x[i] + self.obs_std[i] * self.rng.normal())
            .collect()
    }
}

fn pair(v: &SettingValue, min: f64) -> Result<[f64; 2], String> {
    let xs = v.numbers()?;
    if xs.len() != 2 || xs.iter().any(|x| *x < min) {
        return Err(format!("expected two numbers >= {min}, got {xs:?}"));
    }
    Ok([xs[0], xs[1]])
}

impl Plant for Pendulum {
    fn info(&self) -> PlantInfo {
        PlantInfo {
            name: "pendulum".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            description: "pilco's pendulum swing-up: a rod pendulum hanging at theta = 0, to be swung up to theta = pi \
                          with a bounded torque; RK4 under a zero-order hold, noisy observations."
                .into(),
            // pilco's loss_pendulum: the tip's distance to the upright tip, width 0.5 on
            // (sin, cos) (with l = 1), the angular velocity not costed (a large scale)
            state: vec![state("angular-velocity", "rad/s", 20.0), angle("angle", 0.5)],
            control: vec![var("torque", "N m")],
            dt: self.dt,
            control_min: vec![-self.u_max],
            control_max: vec![self.u_max],
            initial_state: diag_gaussian(&self.initial, &[self.initial_std[0].powi(2), self.initial_std[1].powi(2)]),
            task: Task {
                // pilco's pendulum policy (settings_pendulum.m): 20 basis functions with
                // pseudo-targets; with the default 100 weights, 3 of 5 seeds (11-13) fixed
                // the policy's length-scales at e^9-e^25 (a constant torque) in the first
                // search and never swung up (BENCHMARKS.md)
                suggested: vec![
                    suggest_policy("basis", SettingValue::Integer(20)),
                    suggest_policy("parametrization", SettingValue::Text("pseudo-targets".into())),
                ],
                ..task(&[0.0, PI], &[1.5, 0.1 * PI])
            },
            horizon: self.horizon,
            reset_limit_ms: 0,
            settings: vec![
                settings::number("length", 1.0, "m", "pendulum length l, > 0"),
                settings::number("mass", 1.0, "kg", "pendulum mass m, > 0"),
                settings::number("friction", 0.01, "N m s/rad", "friction b, >= 0"),
                settings::number("gravity", 9.82, "m/s^2", "g, > 0"),
                settings::number("u-max", 2.5, "N m", "torque bound |u| <= u-max, > 0"),
                settings::number("dt", 0.1, "s", "sampling interval (zero-order hold), in (0, 1]"),
                settings::integer("horizon", 40, "episode length in steps, 1 to 10000"),
                settings::numbers("initial", &[0.0, 0.0], "rad/s, rad", "mean initial state [angular velocity, angle]"),
                settings::numbers("initial-std", &[0.1, 0.1], "rad/s, rad", "std of the initial state, >= 0 (pilco: covariance 0.01 I)"),
                settings::numbers("obs-std", &[0.1, 0.01], "rad/s, rad", "std of the observation noise, >= 0 (pilco's plant.noise)"),
            ],
        }
    }

    fn set(&mut self, key: &str, v: &SettingValue) -> Result<(), String> {
        match key {
            "length" => self.length = v.positive()?,
            "mass" => self.mass = v.positive()?,
            "friction" => self.friction = v.non_negative()?,
            "gravity" => self.gravity = v.positive()?,
            "u-max" => self.u_max = v.positive()?,
            "dt" => self.dt = v.sample_interval()?,
            "horizon" => self.horizon = v.horizon()?,
            "initial" => self.initial = pair(v, f64::NEG_INFINITY)?,
            "initial-std" => self.initial_std = pair(v, 0.0)?,
            "obs-std" => self.obs_std = pair(v, 0.0)?,
            _ => return Err("not a setting of this plant".into()),
        }
        Ok(())
    }

    fn reset(&mut self, seed: u64, episode: u32) -> Result<Vec<f64>, PluginError> {
        self.rng = Rng::with_stream(seed, episode as u64);
        for i in 0..2 {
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

pilco_sdk::export_plant!(Pendulum);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn energy_is_kept_without_friction_and_control() {
        let p = Pendulum {
            friction: 0.0,
            ..Pendulum::default()
        };
        // E = m l² θ'² / 6 − m g l cos θ / 2
        let e = |x: [f64; 2]| x[0] * x[0] / 6.0 - 9.82 * x[1].cos() / 2.0;
        let mut x = [0.0, 2.0];
        let e0 = e(x);
        for _ in 0..100 {
            x = p.advance(x, 0.0);
        }
        assert!((e(x) - e0).abs() < 1e-8 * e0.abs(), "{} vs {e0}", e(x));
    }
}
