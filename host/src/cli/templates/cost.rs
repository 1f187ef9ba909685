//! {{name}}: a cost. Here the saturating cost c(x) = 1 − exp(−Σ_d ((x_d − t_d)/scale_d)² / 2)
//! with the task's target t and scales from the context, and its exact moments under a
//! Gaussian state (pilco's lossSat) from the SDK's blocks. A cost's moments are a one-output
//! block: m[0] = E[c], s[0] = Var[c], and the Jacobians dm_dm, dm_ds, ds_dm, ds_ds (the
//! others may stay zero).

use pilco_sdk::gauss::loss_sat::{cost_sat, loss_sat};
use pilco_sdk::prelude::*;

#[derive(Clone)]
struct Model {
    width: f64,
    z: DVector<f64>,
    w: DMatrix<f64>,
}

impl Default for Model {
    fn default() -> Self {
        Model {
            width: 1.0,
            z: DVector::zeros(0),
            w: DMatrix::zeros(0, 0),
        }
    }
}

impl Cost for Model {
    fn info(&self) -> CostInfo {
        CostInfo {
            name: "{{name}}".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            description: "1 - exp(-|diag(1/(width scale)) (x - target)|^2 / 2)".into(),
            state_dim: self.z.len() as u32,
            range: (0.0, 1.0),
            settings: vec![settings::number("width", 1.0, "", "width in units of the task's scales, > 0")],
        }
    }

    fn set(&mut self, key: &str, v: &SettingValue) -> Result<(), String> {
        match key {
            "width" => self.width = v.positive()?,
            other => return Err(format!("setting `{other}` is declared but not handled")),
        }
        Ok(())
    }

    fn bind(&mut self, ctx: &CostContext) -> Result<(), PluginError> {
        // the context's state is the plant's augmented state (angles as sin, cos): its entries,
        // target and scales all have state-dim entries
        self.z = DVector::from_column_slice(&ctx.target);
        self.w = DMatrix::from_diagonal(&DVector::from_iterator(
            ctx.scales.len(),
            ctx.scales.iter().map(|s| 1.0 / (self.width * s).powi(2)),
        ));
        Ok(())
    }

    fn eval(&self, x: &[f64]) -> Result<f64, PluginError> {
        Ok(cost_sat(&DVector::from_column_slice(x), &self.z, &self.w))
    }

    fn expected(&self, m: &DVector<f64>, s: &DMatrix<f64>, want: bool) -> Result<Moments, PluginError> {
        Ok(loss_sat(m, s, &self.z, &self.w, want))
    }
}

pilco_sdk::export_cost!(Model);

#[cfg(test)]
mod tests {
    use super::*;
    use pilco_sdk::testing;

    #[test]
    fn jacobians_and_moments_check() {
        let mut c = Model::default();
        c.bind(&testing::cost_context(&[1.0, 0.0], &[0.5, 0.5])).unwrap();
        let (m, s) = testing::gaussian(&[0.8, 0.1], &[0.04, 0.01]);
        testing::check_cost(&c, &m, &s).unwrap();
    }
}
