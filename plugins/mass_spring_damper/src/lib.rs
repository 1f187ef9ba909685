//! A mass on a spring with a damper, `m x'' = u − k x − c x'`, |u| <= u-max, rest to rest from 0
//! to the distance L (target [L, 0]; holding it takes u = k L, so k L must be below u-max). The
//! control is held over each step of dt and the linear ODE is integrated exactly (the matrix
//! exponential of the augmented system [[A, B], [0, 0]] dt by scaling and squaring). The task
//! scales with L as the double integrator's: scales L/10, a target region of ±L/50 and ±3L/50.

use pilco_sdk::gauss::rng::Rng;
use pilco_sdk::prelude::*;

#[derive(Clone)]
struct Msd {
    mass: f64,
    stiffness: f64,
    damping: f64,
    u_max: f64,
    length: f64,
    dt: f64,
    horizon: u32,
    initial_std: [f64; 2],
    obs_std: [f64; 2],
    /// The speed limit |v| <= v_max the learner keeps (0: none).
    v_max: f64,
    x: [f64; 2],
    rng: Rng,
}

impl Default for Msd {
    fn default() -> Self {
        Msd {
            v_max: 0.0,
            mass: 1.0,
            stiffness: 1.0,
            damping: 0.5,
            u_max: 5.0,
            length: 1.0,
            dt: 0.1,
            horizon: 40,
            initial_std: [0.002, 0.002],
            obs_std: [0.001, 0.001],
            x: [0.0, 0.0],
            rng: Rng::new(0),
        }
    }
}

type M3 = [[f64; 3]; 3];

fn mul(a: &M3, b: &M3) -> M3 {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

/// exp(a) by scaling and squaring with a 20-term Taylor series.
fn expm(a: &M3) -> M3 {
    let norm = a.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs())) * 3.0;
    let s = if norm > 0.5 {
        (norm / 0.5).log2().ceil() as i32
    } else {
        0
    };
    let scale = 0.5f64.powi(s);
    let b: M3 = a.map(|r| r.map(|x| x * scale));
    let mut term: M3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let mut sum = term;
    for n in 1..=20 {
        term = mul(&term, &b).map(|r| r.map(|x| x / n as f64));
        for i in 0..3 {
            for j in 0..3 {
                sum[i][j] += term[i][j];
            }
        }
    }
    for _ in 0..s {
        sum = mul(&sum, &sum);
    }
    sum
}

impl Msd {
    /// The exact zero-order-hold step: [x', v'] = Φ [x, v] + Γ u.
    fn zoh(&self) -> M3 {
        let (m, k, c, dt) = (self.mass, self.stiffness, self.damping, self.dt);
        let a: M3 = [
            [0.0, dt, 0.0],
            [-k / m * dt, -c / m * dt, dt / m],
            [0.0, 0.0, 0.0],
        ];
        expm(&a)
    }

    fn observe(&mut self) -> Vec<f64> {
        (0..2)
            .map(|i| self.x[i] + self.obs_std[i] * self.rng.normal())
            .collect()
    }
}

fn pair(v: &SettingValue) -> Result<[f64; 2], String> {
    let xs = v.numbers()?;
    if xs.len() != 2 || xs.iter().any(|x| *x < 0.0) {
        return Err(format!("expected two numbers >= 0, got {xs:?}"));
    }
    Ok([xs[0], xs[1]])
}

impl Plant for Msd {
    fn info(&self) -> PlantInfo {
        let l = self.length.abs().max(1e-3);
        PlantInfo {
            name: "mass-spring-damper".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            description: "m x'' = u - k x - c x', rest to rest over L; exact zero-order-hold steps, noisy observations."
                .into(),
            state: vec![state("position", "m", l / 10.0), state("velocity", "m/s", l / 10.0)],
            control: vec![var("force", "N")],
            dt: self.dt,
            control_min: vec![-self.u_max],
            control_max: vec![self.u_max],
            initial_state: diag_gaussian(&[0.0, 0.0], &self.initial_std.map(|s| s * s)),
            task: Task {
                limits: if self.v_max > 0.0 {
                    vec![limit(1, Some(-self.v_max), Some(self.v_max), false)]
                } else {
                    Vec::new()
                },
                // m x'' = u - k x - c x'
                linear: Some(linear(
                    true,
                    &[&[0.0, 1.0], &[-self.stiffness / self.mass, -self.damping / self.mass]],
                    &[&[0.0], &[1.0 / self.mass]],
                )),
                ..task(&[self.length, 0.0], &[l / 50.0, 3.0 * l / 50.0])
            },
            horizon: self.horizon,
            reset_limit_ms: 0,
            settings: vec![
                settings::number("mass", 1.0, "kg", "mass m, > 0"),
                settings::number("stiffness", 1.0, "N/m", "spring constant k, >= 0"),
                settings::number("damping", 0.5, "N s/m", "damper c, >= 0"),
                settings::number("u-max", 5.0, "N", "force bound |u| <= u-max, > k L"),
                settings::number("length", 1.0, "m", "distance L (target [L, 0])"),
                settings::number("dt", 0.1, "s", "sampling interval (zero-order hold), in (0, 1]"),
                settings::integer("horizon", 40, "episode length in steps, 1 to 10000"),
                settings::numbers("initial-std", &[0.002, 0.002], "m, m/s", "std of the initial state around rest at 0, >= 0"),
                settings::numbers("obs-std", &[0.001, 0.001], "m, m/s", "std of the observation noise, >= 0"),
                settings::number("v-max", 0.0, "m/s", "speed limit |v| <= v-max the learner keeps, >= 0 (0: none)"),
            ],
        }
    }

    fn set(&mut self, key: &str, v: &SettingValue) -> Result<(), String> {
        match key {
            "mass" => self.mass = v.positive()?,
            "stiffness" => self.stiffness = v.non_negative()?,
            "damping" => self.damping = v.non_negative()?,
            "u-max" => self.u_max = v.positive()?,
            "length" => self.length = v.number()?,
            "dt" => self.dt = v.sample_interval()?,
            "horizon" => self.horizon = v.horizon()?,
            "initial-std" => self.initial_std = pair(v)?,
            "obs-std" => self.obs_std = pair(v)?,
            "v-max" => self.v_max = v.non_negative()?,
            _ => return Err("not a setting of this plant".into()),
        }
        Ok(())
    }

    fn validate(&self) -> Result<(), String> {
        if self.stiffness * self.length.abs() >= self.u_max {
            return Err(format!(
                "holding the target takes u = k L = {}, not below u-max = {}",
                self.stiffness * self.length.abs(),
                self.u_max
            ));
        }
        Ok(())
    }

    fn reset(&mut self, seed: u64, episode: u32) -> Result<Vec<f64>, PluginError> {
        self.rng = Rng::with_stream(seed, episode as u64);
        for i in 0..2 {
            self.x[i] = self.initial_std[i] * self.rng.normal();
        }
        Ok(self.observe())
    }

    fn step(&mut self, u: &[f64]) -> Result<Vec<f64>, PluginError> {
        let e = self.zoh();
        let (x, v) = (self.x[0], self.x[1]);
        self.x = [
            e[0][0] * x + e[0][1] * v + e[0][2] * u[0],
            e[1][0] * x + e[1][1] * v + e[1][2] * u[0],
        ];
        Ok(self.observe())
    }

    fn truth(&self) -> Option<Vec<f64>> {
        Some(self.x.to_vec())
    }
}

pilco_sdk::export_plant!(Msd);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_exact_step_matches_a_fine_integration() {
        let p = Msd::default();
        let e = p.zoh();
        let (mut x, mut v, u) = (0.3, -0.2, 1.7);
        let n = 100_000;
        let h = p.dt / n as f64;
        for _ in 0..n {
            // semi-implicit Euler is enough at this step
            v += h * (u - p.stiffness * x - p.damping * v) / p.mass;
            x += h * v;
        }
        let exact = [
            e[0][0] * 0.3 + e[0][1] * -0.2 + e[0][2] * u,
            e[1][0] * 0.3 + e[1][1] * -0.2 + e[1][2] * u,
        ];
        assert!(
            (exact[0] - x).abs() < 1e-5 && (exact[1] - v).abs() < 1e-5,
            "{exact:?} vs {x} {v}"
        );
    }
}
