//! The study's plant: a point mass on a straight track with viscous friction,
//! `dx/dt = v`, `m dv/dt = −c v + u`, `|u| <= u_max`, the control held over each step of dt
//! (zero-order hold) and the linear ODE integrated exactly over the step.
//!
//! Per episode the mass and friction can be perturbed (uniformly within ±spread, relative),
//! process noise is added to the true state after each step and observation noise to what is
//! returned; every draw comes from (seed, episode), so an episode is reproducible.

use pilco_sdk::gauss::rng::Rng;
use pilco_sdk::prelude::*;

#[derive(Clone)]
struct DoubleIntegrator {
    mass: f64,
    friction: f64,
    u_max: f64,
    length: f64,
    dt: f64,
    horizon: u32,
    initial: [f64; 2],
    initial_std: [f64; 2],
    /// The task's scales and target-region tolerance; empty: from the length.
    scales: Vec<f64>,
    tolerance: Vec<f64>,
    mass_spread: f64,
    friction_spread: f64,
    process_std: [f64; 2],
    obs_std: [f64; 2],
    /// The speed limit |v| <= v_max the learner keeps (0: none).
    v_max: f64,
    // episode state
    x: [f64; 2],
    m_ep: f64,
    c_ep: f64,
    rng: Rng,
}

impl Default for DoubleIntegrator {
    fn default() -> Self {
        DoubleIntegrator {
            mass: 0.5,
            friction: 0.1,
            u_max: 4.0,
            v_max: 0.0,
            length: 5.0,
            dt: 0.1,
            horizon: 40,
            initial: [0.0, 0.0],
            initial_std: [0.01, 0.01],
            scales: Vec::new(),
            tolerance: Vec::new(),
            mass_spread: 0.04,
            friction_spread: 0.04,
            process_std: [0.0, 0.0],
            obs_std: [0.002, 0.002],
            x: [0.0, 0.0],
            m_ep: 0.5,
            c_ep: 0.1,
            rng: Rng::new(0),
        }
    }
}

/// Exact zero-order-hold step of `m dv/dt = −c v + u` over `dt` (closed form; c = 0 allowed).
pub fn zoh_step(x: [f64; 2], u: f64, m: f64, c: f64, dt: f64) -> [f64; 2] {
    let a = c / m;
    let (phi1, phi2, decay) = if a * dt < 1e-6 {
        // series in a·dt: φ1 = dt − a dt²/2, φ2 = dt²/2 − a dt³/6
        (
            dt - a * dt * dt / 2.0,
            dt * dt / 2.0 - a * dt * dt * dt / 6.0,
            1.0 - a * dt,
        )
    } else {
        let phi1 = -(-a * dt).exp_m1() / a;
        (phi1, (dt - phi1) / a, (-a * dt).exp())
    };
    [
        x[0] + x[1] * phi1 + u / m * phi2,
        x[1] * decay + u / m * phi1,
    ]
}

/// Two numbers > 0, or none (the default).
fn positive_pair(v: &SettingValue) -> Result<Vec<f64>, String> {
    let xs = v.numbers()?;
    if xs.is_empty() {
        return Ok(xs);
    }
    if xs.len() != 2 || xs.iter().any(|x| !(*x > 0.0)) {
        return Err(format!("expected two numbers > 0, got {xs:?}"));
    }
    Ok(xs)
}

fn pair(v: &SettingValue, non_negative: bool) -> Result<[f64; 2], String> {
    let xs = v.numbers()?;
    if xs.len() != 2 {
        return Err(format!(
            "expected [position, velocity], got {} entries",
            xs.len()
        ));
    }
    if non_negative && xs.iter().any(|x| *x < 0.0) {
        return Err(format!("entries must be >= 0, got {xs:?}"));
    }
    Ok([xs[0], xs[1]])
}

impl Plant for DoubleIntegrator {
    fn info(&self) -> PlantInfo {
        let s = &self;
        // The task scales with the distance: the study's 5 m gives scales 0.5 m, 0.5 m/s and a
        // target region of ±0.1 m, ±0.3 m/s. Under a speed limit the scales are halved: the
        // limited motion arrives at the target from a long cruise, and a cost as wide as the
        // free study's is so flat within the region's width that the prediction parked 3-4 cm
        // inside its edge, where the plant's ±4 % mass lost a step (BENCHMARKS.md, "Limits").
        let l = s.length.abs().max(1e-3);
        let scales = if s.scales.is_empty() {
            vec![if s.v_max > 0.0 { l / 20.0 } else { l / 10.0 }; 2]
        } else {
            s.scales.clone()
        };
        let tolerance = if s.tolerance.is_empty() {
            vec![l / 50.0, 3.0 * l / 50.0]
        } else {
            s.tolerance.clone()
        };
        PlantInfo {
            name: "double-integrator".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            description: "Point mass on a track with viscous friction, m dv/dt = -c v + u, exact zero-order-hold steps, \
                          optional per-episode mass/friction perturbation and process/observation noise."
                .into(),
            state: vec![state("position", "m", scales[0]), state("velocity", "m/s", scales[1])],
            control: vec![var("force", "N")],
            dt: s.dt,
            control_min: vec![-s.u_max],
            control_max: vec![s.u_max],
            initial_state: diag_gaussian(&s.initial, &[s.initial_std[0].powi(2), s.initial_std[1].powi(2)]),
            task: Task {
                // |v| <= v-max, kept by the learner (a soft limit: nothing stops the mass)
                limits: if s.v_max > 0.0 {
                    vec![limit(1, Some(-s.v_max), Some(s.v_max), false)]
                } else {
                    Vec::new()
                },
                // the nominal model: dx/dt = v, m dv/dt = -c v + u
                linear: Some(linear(
                    true,
                    &[&[0.0, 1.0], &[0.0, -s.friction / s.mass]],
                    &[&[0.0], &[1.0 / s.mass]],
                )),
                ..task(&[s.length, 0.0], &tolerance)
            },
            horizon: s.horizon,
            reset_limit_ms: 0,
            settings: vec![
                settings::number("mass", 0.5, "kg", "nominal mass m, > 0"),
                settings::number("friction", 0.1, "N s/m", "nominal viscous friction c, >= 0"),
                settings::number("u-max", 4.0, "N", "control bound |u| <= u-max, > 0"),
                settings::number("length", 5.0, "m", "target position L (target state [L, 0])"),
                settings::number("dt", 0.1, "s", "sampling interval (zero-order hold), > 0"),
                settings::integer("horizon", 40, "episode length in steps, >= 1"),
                settings::numbers("initial", &[0.0, 0.0], "m, m/s", "mean initial state [position, velocity]"),
                settings::numbers("scales", &[], "m, m/s", "the task's characteristic scales [position, velocity], each > 0 (default: L/10 each; L/20 under a v-max)"),
                settings::numbers("tolerance", &[], "m, m/s", "the target region's half-widths, each > 0 (default: L/50, 3L/50)"),
                settings::numbers("initial-std", &[0.01, 0.01], "m, m/s", "std of the initial state, >= 0"),
                settings::number("mass-spread", 0.04, "", "per-episode relative perturbation of m, uniform in ±spread, in [0, 0.5]"),
                settings::number("friction-spread", 0.04, "", "per-episode relative perturbation of c, uniform in ±spread, in [0, 0.5]"),
                settings::numbers("process-std", &[0.0, 0.0], "m, m/s", "std of the noise added to the true state each step"),
                settings::numbers("obs-std", &[0.002, 0.002], "m, m/s", "std of the observation noise"),
                settings::number("v-max", 0.0, "m/s", "speed limit |v| <= v-max the learner keeps, >= 0 (0: none)"),
            ],
        }
    }

    fn set(&mut self, key: &str, v: &SettingValue) -> Result<(), String> {
        let spread = |v: &SettingValue| -> Result<f64, String> {
            let x = v.non_negative()?;
            if x <= 0.5 {
                Ok(x)
            } else {
                Err(format!("must be in [0, 0.5], got {x}"))
            }
        };
        match key {
            "mass" => self.mass = v.positive()?,
            "friction" => self.friction = v.non_negative()?,
            "u-max" => self.u_max = v.positive()?,
            "length" => self.length = v.number()?,
            "dt" => self.dt = v.positive()?,
            "horizon" => {
                self.horizon = v.count()?;
                if self.horizon == 0 {
                    return Err("must be >= 1".into());
                }
            }
            "initial" => self.initial = pair(v, false)?,
            "initial-std" => self.initial_std = pair(v, true)?,
            "scales" => self.scales = positive_pair(v)?,
            "tolerance" => self.tolerance = positive_pair(v)?,
            "mass-spread" => self.mass_spread = spread(v)?,
            "friction-spread" => self.friction_spread = spread(v)?,
            "process-std" => self.process_std = pair(v, true)?,
            "obs-std" => self.obs_std = pair(v, true)?,
            "v-max" => self.v_max = v.non_negative()?,
            _ => return Err("not a setting of this plant".into()),
        }
        Ok(())
    }

    fn reset(&mut self, seed: u64, episode: u32) -> Result<Vec<f64>, PluginError> {
        self.rng = Rng::with_stream(seed, episode as u64);
        self.m_ep = self.mass * (1.0 + self.mass_spread * self.rng.range(-1.0, 1.0));
        self.c_ep = self.friction * (1.0 + self.friction_spread * self.rng.range(-1.0, 1.0));
        for k in 0..2 {
            self.x[k] = self.initial[k] + self.initial_std[k] * self.rng.normal();
        }
        Ok(self.observe())
    }

    fn step(&mut self, u: &[f64]) -> Result<Vec<f64>, PluginError> {
        self.x = zoh_step(self.x, u[0], self.m_ep, self.c_ep, self.dt);
        for k in 0..2 {
            self.x[k] += self.process_std[k] * self.rng.normal();
        }
        Ok(self.observe())
    }

    fn truth(&self) -> Option<Vec<f64>> {
        Some(self.x.to_vec())
    }
}

impl DoubleIntegrator {
    fn observe(&mut self) -> Vec<f64> {
        (0..2)
            .map(|k| self.x[k] + self.obs_std[k] * self.rng.normal())
            .collect()
    }
}

pilco_sdk::export_plant!(DoubleIntegrator);
