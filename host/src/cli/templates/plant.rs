//! {{name}}: a plant. Here a first-order system `tau dx/dt = -x + gain u` driven from rest at 0 to
//! rest at `target`, integrated exactly over each step of dt (zero-order hold), with a noisy
//! initial state. Replace the model, keep the contract: every random draw comes from the seed
//! and the episode that `reset` gets, so an episode can be repeated.

use pilco_sdk::prelude::*;

#[derive(Clone)]
struct Model {
    tau: f64,
    gain: f64,
    target: f64,
    x: f64,
}

impl Default for Model {
    fn default() -> Self {
        Model {
            tau: 1.0,
            gain: 2.0,
            target: 1.0,
            x: 0.0,
        }
    }
}

impl Plant for Model {
    fn info(&self) -> PlantInfo {
        PlantInfo {
            name: "{{name}}".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            description: "tau dx/dt = -x + gain u, exact zero-order-hold steps".into(),
            // the task's characteristic scale of x: how far from the target still matters
            state: vec![state("x", "", 0.2)],
            control: vec![var("u", "")],
            dt: 0.1,
            control_min: vec![-1.0],
            control_max: vec![1.0],
            initial_state: diag_gaussian(&[0.0], &[0.01 * 0.01]),
            task: task(&[self.target], &[0.05]),
            horizon: 30,
            reset_limit_ms: 0,
            settings: vec![
                settings::number("tau", 1.0, "s", "time constant, > 0"),
                settings::number("gain", 2.0, "", "static gain"),
                settings::number("target", 1.0, "", "the state to reach"),
            ],
        }
    }

    fn set(&mut self, key: &str, v: &SettingValue) -> Result<(), String> {
        match key {
            "tau" => self.tau = v.positive()?,
            "gain" => self.gain = v.number()?,
            "target" => self.target = v.number()?,
            // the SDK refuses undeclared keys before this runs
            other => return Err(format!("setting `{other}` is declared but not handled")),
        }
        Ok(())
    }

    fn reset(&mut self, seed: u64, episode: u32) -> Result<Vec<f64>, PluginError> {
        // one random stream per (seed, episode): the same episode again gives the same draws
        let mut rng = Rng::with_stream(seed, episode as u64);
        self.x = 0.01 * rng.normal();
        Ok(vec![self.x])
    }

    fn step(&mut self, u: &[f64]) -> Result<Vec<f64>, PluginError> {
        let a = (-0.1 / self.tau).exp();
        self.x = a * self.x + (1.0 - a) * self.gain * u[0];
        Ok(vec![self.x])
    }

    fn truth(&self) -> Option<Vec<f64>> {
        Some(vec![self.x])
    }
}

pilco_sdk::export_plant!(Model);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_episode_repeats_for_its_seed() {
        let mut p = Model::default();
        let a = p.reset(7, 0).unwrap();
        let ra: Vec<Vec<f64>> = (0..5).map(|_| p.step(&[0.5]).unwrap()).collect();
        let b = p.reset(7, 0).unwrap();
        let rb: Vec<Vec<f64>> = (0..5).map(|_| p.step(&[0.5]).unwrap()).collect();
        assert_eq!((a, ra), (b, rb));
        assert_ne!(p.reset(7, 1).unwrap(), p.reset(8, 1).unwrap());
    }
}
