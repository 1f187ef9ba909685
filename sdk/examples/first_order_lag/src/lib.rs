//! A first-order lag `tau dx/dt = -x + gain*u`, stepped exactly: a complete plant plugin.
use pilco_sdk::prelude::*;

#[derive(Clone)]
struct Lag {
    tau: f64,
    gain: f64,
    x: f64,
}

impl Default for Lag {
    fn default() -> Self {
        Lag {
            tau: 1.0,
            gain: 2.0,
            x: 0.0,
        }
    }
}

impl Plant for Lag {
    fn info(&self) -> PlantInfo {
        PlantInfo {
            name: "first-order-lag".into(),
            version: "0.1.0".into(),
            description: "tau dx/dt = -x + gain u, zero-order hold".into(),
            state: vec![state("x", "", 0.2)],
            control: vec![var("u", "")],
            dt: 0.1,
            control_min: vec![-1.0],
            control_max: vec![1.0],
            initial_state: diag_gaussian(&[0.0], &[0.01]),
            task: Task {
                // declared, so the host computes its references (the fewest steps to the
                // target) from it: dx/dt = -x/tau + (gain/tau) u
                linear: Some(linear(
                    true,
                    &[&[-1.0 / self.tau]],
                    &[&[self.gain / self.tau]],
                )),
                ..task(&[1.0], &[0.05])
            },
            horizon: 30,
            reset_limit_ms: 0,
            settings: vec![
                settings::number("tau", 1.0, "s", "time constant, > 0"),
                settings::number("gain", 2.0, "", "static gain"),
            ],
        }
    }
    fn set(&mut self, key: &str, v: &SettingValue) -> Result<(), String> {
        match key {
            "tau" => self.tau = v.positive()?,
            "gain" => self.gain = v.number()?,
            // the SDK refuses undeclared keys before `set` runs; a declared one without an arm
            // here is this plugin's bug, and says so
            other => return Err(format!("setting `{other}` is declared but not handled")),
        }
        Ok(())
    }
    fn reset(&mut self, seed: u64, episode: u32) -> Result<Vec<f64>, PluginError> {
        // every random draw from (seed, episode): a repeated episode repeats exactly
        let mut rng = Rng::with_stream(seed, episode as u64);
        self.x = 0.01 * rng.normal();
        Ok(vec![self.x])
    }
    fn step(&mut self, u: &[f64]) -> Result<Vec<f64>, PluginError> {
        let a = (-0.1 / self.tau).exp();
        self.x = a * self.x + (1.0 - a) * self.gain * u[0];
        Ok(vec![self.x])
    }
}

pilco_sdk::export_plant!(Lag);
