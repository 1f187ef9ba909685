//! pilco-matlab's double pendulum with two actuators (`scenarios/doublePendulum`,
//! `dynamics_dp.m`): two rods of masses m1, m2 and lengths l1, l2 (inertia m l²/12 about their
//! midpoints), joint friction b1, b2, a torque at each joint, |u_i| <= u-max. The angles are
//! measured from upright: the pendulum hangs at θ1 = θ2 = π and is to be swung up to 0 and
//! balanced. State (θ1', θ2', θ1, θ2), pilco's order, both angles wrapping; with
//! δ = θ1 − θ2,
//!
//! ```text
//! [ l1² (m1/4 + m2) + I1      m2 l1 l2 cos δ / 2 ] [θ1'']   [ g l1 sin θ1 (m1/2 + m2) − m2 l1 l2 θ2'² sin δ / 2 + u1 − b1 θ1' ]
//! [ m2 l1 l2 cos δ / 2        l2² m2 / 4 + I2    ] [θ2''] = [ m2 l2 (l1 θ1'² sin δ + g sin θ2) / 2 + u2 − b2 θ2'           ]
//! ```
//!
//! integrated with RK4 (40 substeps per dt) under a zero-order hold; initial state from
//! N(initial, diag(initial-std²)) (pilco: std 0.1 rad/s and 0.01 rad), observations with Gaussian
//! noise (pilco: std 0.01 each), every draw from (seed, episode). pilco's settings: dt = 0.1 s,
//! 30 steps (3 s), u-max = 2 N m, 100 basis functions of a pseudo-target RBF policy. The task's
//! scales make the default saturating cost pilco's `loss_dp` (the outer tip's distance to the
//! upright tip, width 0.5 m) without its cross term l1 l2 cos δ: each angle through its sine and
//! cosine at scale width / l = 1; `examples/double-pendulum.toml` gives `loss_dp` itself.

use pilco_sdk::gauss::rng::Rng;
use pilco_sdk::ode::{rk4, solve2};
use pilco_sdk::prelude::*;
use std::f64::consts::PI;

#[derive(Clone)]
struct DoublePendulum {
    m: [f64; 2],
    l: [f64; 2],
    b: [f64; 2],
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

impl Default for DoublePendulum {
    fn default() -> Self {
        DoublePendulum {
            m: [0.5, 0.5],
            l: [0.5, 0.5],
            b: [0.0, 0.0],
            gravity: 9.82,
            u_max: 2.0,
            dt: 0.1,
            horizon: 30,
            initial: [0.0, 0.0, PI, PI],
            initial_std: [0.1, 0.1, 0.01, 0.01],
            obs_std: [0.01; 4],
            x: [0.0; 4],
            rng: Rng::new(0),
        }
    }
}

impl DoublePendulum {
    fn deriv(&self, z: [f64; 4], u: [f64; 2]) -> [f64; 4] {
        let ([m1, m2], [l1, l2], [b1, b2], g) = (self.m, self.l, self.b, self.gravity);
        let (i1, i2) = (m1 * l1 * l1 / 12.0, m2 * l2 * l2 / 12.0);
        let (sd, cd) = (z[2] - z[3]).sin_cos();
        let a = [
            [l1 * l1 * (0.25 * m1 + m2) + i1, 0.5 * m2 * l1 * l2 * cd],
            [0.5 * m2 * l1 * l2 * cd, l2 * l2 * 0.25 * m2 + i2],
        ];
        let rhs = [
            g * l1 * z[2].sin() * (0.5 * m1 + m2) - 0.5 * m2 * l1 * l2 * z[1] * z[1] * sd + u[0]
                - b1 * z[0],
            0.5 * m2 * l2 * (l1 * z[0] * z[0] * sd + g * z[3].sin()) + u[1] - b2 * z[1],
        ];
        let [a1, a2] = solve2(a, rhs);
        [a1, a2, z[0], z[1]]
    }

    fn advance(&self, x: [f64; 4], u: [f64; 2]) -> [f64; 4] {
        rk4(x, self.dt, 40, |z| self.deriv(z, u))
    }

    /// dynamics_dp.m's total mechanical energy (for the tests).
    #[cfg(test)]
    fn energy(&self, z: [f64; 4]) -> f64 {
        let ([m1, m2], [l1, l2], g) = (self.m, self.l, self.gravity);
        let (i1, i2) = (m1 * l1 * l1 / 12.0, m2 * l2 * l2 / 12.0);
        m1 * l1 * l1 * z[0] * z[0] / 8.0
            + i1 * z[0] * z[0] / 2.0
            + m2 / 2.0
                * (l1 * l1 * z[0] * z[0]
                    + l2 * l2 * z[1] * z[1] / 4.0
                    + l1 * l2 * z[0] * z[1] * (z[2] - z[3]).cos())
            + i2 * z[1] * z[1] / 2.0
            + m1 * g * l1 * z[2].cos() / 2.0
            + m2 * g * (l1 * z[2].cos() + l2 * z[3].cos() / 2.0)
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

impl Plant for DoublePendulum {
    fn info(&self) -> PlantInfo {
        PlantInfo {
            name: "double-pendulum".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            description: "pilco's double pendulum with a torque at each joint: hanging at theta1 = theta2 = pi, to be \
                          swung up to 0 (upright) and balanced; RK4 under a zero-order hold, noisy observations."
                .into(),
            state: vec![
                state("angular-velocity-1", "rad/s", 20.0),
                state("angular-velocity-2", "rad/s", 20.0),
                angle("angle-1", 1.0),
                angle("angle-2", 1.0),
            ],
            control: vec![var("torque-1", "N m"), var("torque-2", "N m")],
            dt: self.dt,
            control_min: vec![-self.u_max; 2],
            control_max: vec![self.u_max; 2],
            initial_state: diag_gaussian(&self.initial, &self.initial_std.map(|s| s * s)),
            task: Task {
                // pilco's settings_dp.m: nc = 100 basis functions of congp
                suggested: vec![
                    suggest_policy("basis", SettingValue::Integer(100)),
                    suggest_policy("parametrization", SettingValue::Text("pseudo-targets".into())),
                ],
                ..task(&[0.0; 4], &[2.0, 2.0, 0.2, 0.2])
            },
            horizon: self.horizon,
            reset_limit_ms: 0,
            settings: vec![
                settings::numbers("masses", &[0.5, 0.5], "kg", "masses m1, m2 of the inner and outer rod, > 0"),
                settings::numbers("lengths", &[0.5, 0.5], "m", "lengths l1, l2 of the inner and outer rod, > 0"),
                settings::numbers("friction", &[0.0, 0.0], "N m s/rad", "joint friction b1, b2, >= 0"),
                settings::number("gravity", 9.82, "m/s^2", "g, > 0"),
                settings::number("u-max", 2.0, "N m", "torque bound |u1|, |u2| <= u-max, > 0"),
                settings::number("dt", 0.1, "s", "sampling interval (zero-order hold), in (0, 1]"),
                settings::integer("horizon", 30, "episode length in steps, 1 to 10000"),
                settings::numbers("initial", &[0.0, 0.0, PI, PI], "rad/s, rad/s, rad, rad", "mean initial state"),
                settings::numbers("initial-std", &[0.1, 0.1, 0.01, 0.01], "rad/s, rad/s, rad, rad", "std of the initial state, >= 0"),
                settings::numbers("obs-std", &[0.01; 4], "rad/s, rad/s, rad, rad", "std of the observation noise, >= 0"),
            ],
        }
    }

    fn set(&mut self, key: &str, v: &SettingValue) -> Result<(), String> {
        let pair = |v: &SettingValue, positive: bool| -> Result<[f64; 2], String> {
            let xs = v.numbers()?;
            let bad = |x: f64| if positive { x <= 0.0 } else { x < 0.0 };
            if xs.len() != 2 || xs.iter().any(|x| bad(*x) || !x.is_finite()) {
                let what = if positive { "> 0" } else { ">= 0" };
                return Err(format!("expected two finite numbers {what}, got {xs:?}"));
            }
            Ok([xs[0], xs[1]])
        };
        match key {
            "masses" => self.m = pair(v, true)?,
            "lengths" => self.l = pair(v, true)?,
            "friction" => self.b = pair(v, false)?,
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
        self.x = self.advance(self.x, [u[0], u[1]]);
        Ok(self.observe())
    }

    fn truth(&self) -> Option<Vec<f64>> {
        Some(self.x.to_vec())
    }
}

pilco_sdk::export_plant!(DoublePendulum);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn energy_is_kept_without_friction_and_torque() {
        let p = DoublePendulum::default();
        let mut z = [0.5, -1.0, 2.5, 3.5];
        let e0 = p.energy(z);
        for _ in 0..30 {
            z = p.advance(z, [0.0, 0.0]);
        }
        assert!(
            (p.energy(z) - e0).abs() < 1e-7 * e0.abs().max(1.0),
            "{} vs {e0}",
            p.energy(z)
        );
    }

    #[test]
    fn upright_is_an_equilibrium_and_hanging_a_stable_one() {
        let p = DoublePendulum::default();
        assert_eq!(p.advance([0.0; 4], [0.0, 0.0]), [0.0; 4]);
        // a small push away from upright grows; from hanging it stays small
        let up = p.advance([0.0, 0.0, 0.01, 0.0], [0.0, 0.0]);
        assert!(up[2].abs() > 0.01, "{up:?}");
        let mut down = [0.0, 0.0, PI + 0.01, PI];
        for _ in 0..30 {
            down = p.advance(down, [0.0, 0.0]);
        }
        assert!(
            (down[2] - PI).abs() < 0.05 && (down[3] - PI).abs() < 0.05,
            "{down:?}"
        );
    }

    #[test]
    fn a_torque_at_the_inner_joint_turns_the_inner_rod_its_way() {
        let p = DoublePendulum::default();
        let z = p.advance([0.0, 0.0, PI, PI], [1.0, 0.0]);
        assert!(z[0] > 0.0, "{z:?}");
        let z = p.advance([0.0, 0.0, PI, PI], [-1.0, 0.0]);
        assert!(z[0] < 0.0, "{z:?}");
    }
}
