//! {{name}}: a policy. Here u = u_max · squash(W x + b), a linear controller squashed into the
//! control bounds by pilco's sine squash, with exact moments and all Jacobians from the SDK's
//! Gaussian blocks. Parameters, in pilco's conlin order: p = [b (U); vec(W) (U x D)].

use pilco_sdk::gauss::{concat::concat_squash, linear::linear, squash::sat};
use pilco_sdk::prelude::*;

#[derive(Clone, Default)]
struct Model {
    d: usize,
    u_max: Vec<f64>,
    init_std: f64,
}

impl Model {
    fn split(&self, p: &[f64]) -> (DVector<f64>, DMatrix<f64>) {
        let e = self.u_max.len();
        (
            DVector::from_column_slice(&p[..e]),
            DMatrix::from_column_slice(e, self.d, &p[e..]),
        )
    }
}

impl Policy for Model {
    fn info(&self) -> PolicyInfo {
        let (d, e) = (self.d as u32, self.u_max.len() as u32);
        PolicyInfo {
            name: "{{name}}".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            description: "u = u_max squash(W x + b), a squashed linear controller".into(),
            state_dim: d,
            control_dim: e,
            param_count: e + e * d,
            params: vec![
                Block { name: "b".into(), offset: 0, rows: e, cols: 1, doc: "offset (control units before squashing)".into() },
                Block { name: "W".into(), offset: e, rows: e, cols: d, doc: "gain per input".into() },
            ],
            settings: vec![settings::number("init-std", 0.1, "", "std of the initial gains, >= 0")],
        }
    }

    fn set(&mut self, key: &str, v: &SettingValue) -> Result<(), String> {
        match key {
            "init-std" => self.init_std = v.non_negative()?,
            other => return Err(format!("setting `{other}` is declared but not handled")),
        }
        Ok(())
    }

    fn bind(&mut self, ctx: &PolicyContext) -> Result<(), PluginError> {
        self.d = ctx.state_dim as usize;
        // symmetric bounds ±u_max (the squash's range)
        self.u_max = ctx.control_max.iter().zip(&ctx.control_min).map(|(hi, lo)| hi.min(-lo)).collect();
        Ok(())
    }

    fn init_params(&self, seed: u64) -> Result<Vec<f64>, PluginError> {
        let e = self.u_max.len();
        let mut rng = Rng::new(seed);
        Ok((0..e + e * self.d).map(|i| if i < e { 0.0 } else { self.init_std * rng.normal() }).collect())
    }

    fn act(&self, p: &[f64], x: &[f64]) -> Result<Vec<f64>, PluginError> {
        let (b, w) = self.split(p);
        let v = &w * DVector::from_column_slice(x) + b;
        Ok(v.iter().zip(&self.u_max).map(|(v, u)| sat(*v, *u)).collect())
    }

    fn moments(&self, p: &[f64], m: &DVector<f64>, s: &DMatrix<f64>, want: bool) -> Result<Moments, PluginError> {
        let (b, w) = self.split(p);
        let lin = linear(&w, &b, m, s, want);
        Ok(concat_squash(&lin, m, s, &self.u_max, want))
    }
}

pilco_sdk::export_policy!(Model);

#[cfg(test)]
mod tests {
    use super::*;
    use pilco_sdk::testing;

    #[test]
    fn jacobians_and_moments_check() {
        let mut p = Model::default();
        p.init_std = 0.1;
        p.bind(&testing::policy_context(&[0.0, 0.0], &[1.0, 0.0], &[2.0])).unwrap();
        let params = vec![0.1, 0.4, -0.3];
        // narrow: the squash's moments treat the unsquashed control as Gaussian
        let (m, s) = testing::gaussian(&[0.3, -0.2], &[0.01, 0.02]);
        testing::check_policy(&p, &params, &m, &s).unwrap();
    }
}
