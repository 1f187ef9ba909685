//! The saturating cost `c(z) = 1 − exp(−(z − t)ᵀ W (z − t) / (2 σ_c²))`, in [0, 1), with its exact
//! Gaussian moments (pilco `lossSat`), over the plant's augmented state z (the state, then the
//! sine and cosine of each angle).
//!
//! W defaults to the task's scales: diag(1/scale²) over the entries that are not angles and over
//! the sine and cosine of each angle (the angle itself gets 0: its sine and cosine carry it, and
//! they do not wrap). The host widens the scales in its warm-up stage. `weights` replaces W with
//! an explicit matrix (then the scales are not used): pilco's `loss_cp` — the cart-pole tip's
//! distance to the upright tip — is `weights` = CᵀC with C = [[1, 0, 0, 0, ℓ, 0], [0, 0, 0, 0,
//! 0, ℓ]] over (x, x', θ', θ, sin θ, cos θ) and `width` = 0.25.

use pilco_sdk::gauss::loss_sat::{cost_sat, loss_sat};
use pilco_sdk::prelude::*;

#[derive(Clone)]
struct Saturating {
    width: f64,
    weights: Vec<f64>,
    target_override: Vec<f64>,
    d: usize,
    z: DVector<f64>,
    w: DMatrix<f64>,
}

impl Default for Saturating {
    fn default() -> Self {
        Saturating {
            width: 1.0,
            weights: Vec::new(),
            target_override: Vec::new(),
            d: 0,
            z: DVector::zeros(0),
            w: DMatrix::zeros(0, 0),
        }
    }
}

fn invalid(key: &str, reason: String) -> PluginError {
    PluginError::InvalidSetting(pilco_sdk::types::SettingProblem {
        key: key.into(),
        reason,
    })
}

/// An explicit weight matrix over `d` entries: a diagonal (d entries, each >= 0) or a full
/// symmetric positive semi-definite matrix (d·d entries, column-major).
fn explicit_weights(w: &[f64], d: usize) -> Result<DMatrix<f64>, PluginError> {
    if w.len() == d {
        if let Some(x) = w.iter().find(|x| **x < 0.0) {
            return Err(invalid(
                "weights",
                format!("diagonal weights must be >= 0, got {x}"),
            ));
        }
        return Ok(DMatrix::from_diagonal(&DVector::from_column_slice(w)));
    }
    if w.len() != d * d {
        return Err(invalid(
            "weights",
            format!(
                "expected {d} diagonal entries or a {d}x{d} matrix ({} entries) over the augmented state, got {}",
                d * d,
                w.len()
            ),
        ));
    }
    let m = DMatrix::from_column_slice(d, d, w);
    let scale = w.iter().fold(1.0f64, |a, x| a.max(x.abs()));
    if (&m - m.transpose()).iter().any(|x| x.abs() > 1e-12 * scale) {
        return Err(invalid("weights", "the matrix must be symmetric".into()));
    }
    if m.clone()
        .symmetric_eigen()
        .eigenvalues
        .iter()
        .any(|l| *l < -1e-10 * scale)
    {
        return Err(invalid(
            "weights",
            "the matrix must be positive semi-definite".into(),
        ));
    }
    Ok(m)
}

impl Cost for Saturating {
    fn info(&self) -> CostInfo {
        CostInfo {
            name: "saturating-cost".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            description: "1 - exp(-(z - t)' W (z - t) / (2 width^2)) over the augmented state, W = diag(1/scale^2) by default; exact moments under a Gaussian state (pilco lossSat)"
                .into(),
            state_dim: self.d as u32,
            range: (0.0, 1.0),
            settings: vec![
                settings::number("width", 1.0, "", "sigma_c in units of the task's scales (of W), > 0"),
                settings::numbers("weights", &[], "1/unit^2", "W over the augmented state: D diagonal entries or a DxD symmetric PSD matrix, column-major (default: diag(1/scale^2), angles by their sine and cosine)"),
                settings::numbers("target", &[], "augmented-state units", "the target in the augmented state's coordinates (default: the task's)"),
            ],
        }
    }

    fn set(&mut self, key: &str, v: &SettingValue) -> Result<(), String> {
        match key {
            "width" => self.width = v.positive()?,
            "weights" => self.weights = v.numbers()?,
            "target" => self.target_override = v.numbers()?,
            _ => return Err("not a setting of this cost".into()),
        }
        Ok(())
    }

    fn bind(&mut self, ctx: &CostContext) -> Result<(), PluginError> {
        let d = ctx.state_dim as usize;
        let target = if self.target_override.is_empty() {
            ctx.target.clone()
        } else {
            self.target_override.clone()
        };
        if target.len() != d {
            return Err(invalid(
                "target",
                format!(
                    "expected {d} entries (the augmented state), got {}",
                    target.len()
                ),
            ));
        }
        let w = if self.weights.is_empty() {
            DMatrix::from_fn(d, d, |i, j| {
                let e = &ctx.entries[i];
                // an angle itself gets no weight: its sine and cosine carry it
                let angle_value = e.kind == EntryKind::Value
                    && ctx
                        .entries
                        .iter()
                        .any(|o| o.source == e.source && o.kind != EntryKind::Value);
                if i == j && !angle_value {
                    1.0 / ctx.scales[i].powi(2)
                } else {
                    0.0
                }
            })
        } else {
            explicit_weights(&self.weights, d)?
        };
        self.d = d;
        self.z = DVector::from_vec(target);
        self.w = w / self.width.powi(2);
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
