//! The study's saturating cost `c(x) = 1 − exp(−Σ_d ((x_d − z_d)/(σ_c s_d))² / 2)`, in [0, 1),
//! with its exact Gaussian moments (pilco lossSat). The target z defaults to the plant's.

use pilco_sdk::gauss::loss_sat::{cost_sat, loss_sat};
use pilco_sdk::prelude::*;

#[derive(Clone)]
struct Saturating {
    width: f64,
    scale: Vec<f64>,
    target_override: Vec<f64>,
    d: usize,
    z: DVector<f64>,
    w: DMatrix<f64>,
}

impl Default for Saturating {
    fn default() -> Self {
        Saturating {
            width: 1.0,
            scale: Vec::new(),
            target_override: Vec::new(),
            d: 0,
            z: DVector::zeros(0),
            w: DMatrix::zeros(0, 0),
        }
    }
}

impl Cost for Saturating {
    fn info(&self) -> CostInfo {
        CostInfo {
            name: "saturating-cost".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            description: "1 - exp(-|diag(1/(width*scale)) (x - target)|^2 / 2), exact moments under a Gaussian state (pilco lossSat)"
                .into(),
            state_dim: self.d as u32,
            range: (0.0, 1.0),
            settings: vec![
                settings::number("width", 1.0, "state units", "sigma_c, the width of the cost, > 0"),
                settings::numbers("scale", &[], "", "per-dimension factor on the width (default all 1), each > 0"),
                settings::numbers("target", &[], "state units", "target state (default: the plant's target)"),
            ],
        }
    }

    fn set(&mut self, key: &str, v: &SettingValue) -> Result<(), String> {
        match key {
            "width" => self.width = v.positive()?,
            "scale" => {
                let s = v.numbers()?;
                if let Some(x) = s.iter().find(|x| **x <= 0.0) {
                    return Err(format!("every scale must be > 0, got {x}"));
                }
                self.scale = s;
            }
            "target" => self.target_override = v.numbers()?,
            _ => return Err("not a setting of this cost".into()),
        }
        Ok(())
    }

    fn bind(&mut self, ctx: &CostContext) -> Result<(), PluginError> {
        let d = ctx.state_dim as usize;
        let target = if !self.target_override.is_empty() {
            self.target_override.clone()
        } else {
            ctx.target.clone().ok_or_else(|| {
                PluginError::InvalidSetting(pilco_sdk::types::SettingProblem {
                    key: "target".into(),
                    reason: "the plant defines no target, so the cost needs one".into(),
                })
            })?
        };
        let bad_len = |key: &str, got: usize| {
            PluginError::InvalidSetting(pilco_sdk::types::SettingProblem {
                key: key.into(),
                reason: format!("expected {d} entries (the state dimension), got {got}"),
            })
        };
        if target.len() != d {
            return Err(bad_len("target", target.len()));
        }
        let scale = if self.scale.is_empty() {
            vec![1.0; d]
        } else {
            self.scale.clone()
        };
        if scale.len() != d {
            return Err(bad_len("scale", scale.len()));
        }
        self.d = d;
        self.z = DVector::from_vec(target);
        self.w = DMatrix::from_fn(d, d, |i, j| {
            if i == j {
                1.0 / (self.width * scale[i]).powi(2)
            } else {
                0.0
            }
        });
        Ok(())
    }

    fn eval(&self, x: &[f64]) -> Result<f64, PluginError> {
        Ok(cost_sat(&DVector::from_column_slice(x), &self.z, &self.w))
    }

    fn expected(
        &self,
        m: &DVector<f64>,
        s: &DMatrix<f64>,
        want: bool,
    ) -> Result<Moments, PluginError> {
        Ok(loss_sat(m, s, &self.z, &self.w, want))
    }
}

pilco_sdk::export_cost!(Saturating);
