//! The study's policy: a Gaussian RBF network `v(x) = Σ_i w_i exp(−½ (x−c_i)ᵀ Λ⁻¹ (x−c_i))`
//! squashed into the control bounds, `u = u_mid + u_half (9 sin v + sin 3v)/8` — pilco's
//! `conCat(@congp, @gSat)` with exact moments and Jacobians from the shared blocks.
//!
//! Parameters in pilco's layout (see `pilco_gauss::rbf`): `[hyp ((D+2) x U); centres (n_b x D);
//! pseudo-targets (n_b x U)]`, all column-major; the signal and noise entries of hyp are fixed.

use pilco_sdk::gauss::rbf::{Parametrization, Prepared, RbfController};
use pilco_sdk::gauss::rng::Rng;
use pilco_sdk::prelude::*;
use std::cell::RefCell;

#[derive(Clone)]
struct RbfPolicy {
    basis: u32,
    param: Parametrization,
    init_low: Vec<f64>,
    init_high: Vec<f64>,
    init_lengthscales: Vec<f64>,
    init_target_std: f64,
    // bound
    ctrl: Option<RbfController>,
    mid: Vec<f64>,
    box_lo: Vec<f64>,
    box_hi: Vec<f64>,
    /// The network factorised for the last parameter vector (the host calls act and moments
    /// many times with the same parameters).
    cache: RefCell<Option<(Vec<f64>, Prepared)>>,
}

impl Default for RbfPolicy {
    fn default() -> Self {
        RbfPolicy {
            basis: 100,
            param: Parametrization::Weights,
            init_low: Vec::new(),
            init_high: Vec::new(),
            init_lengthscales: Vec::new(),
            init_target_std: 0.1,
            ctrl: None,
            mid: Vec::new(),
            box_lo: Vec::new(),
            box_hi: Vec::new(),
            cache: RefCell::new(None),
        }
    }
}

impl RbfPolicy {
    fn ctrl(&self) -> Result<&RbfController, PluginError> {
        self.ctrl
            .as_ref()
            .ok_or_else(|| PluginError::BadState("configure the policy first".into()))
    }
    /// Run `f` on the network prepared for `params` (factorised once per parameter vector).
    fn with_prepared<T>(
        &self,
        params: &[f64],
        f: impl FnOnce(&Prepared) -> Result<T, PluginError>,
    ) -> Result<T, PluginError> {
        let mut cache = self.cache.borrow_mut();
        if !matches!(&*cache, Some((p, _)) if p.as_slice() == params) {
            let prepared = self.ctrl()?.prepare(params).map_err(gauss_error)?;
            *cache = Some((params.to_vec(), prepared));
        }
        f(&cache.as_ref().expect("just filled").1)
    }
    /// Shift so the squash is symmetric about the middle of the control bounds.
    fn shift_moments(&self, mut mo: Moments) -> Moments {
        for (a, mid) in self.mid.iter().enumerate() {
            mo.m[a] += mid;
        }
        mo
    }
}

impl Policy for RbfPolicy {
    fn info(&self) -> PolicyInfo {
        let (d, e, nb) =
            self.ctrl
                .as_ref()
                .map(|c| (c.d, c.e, c.nb))
                .unwrap_or((0, 0, self.basis as usize));
        let hr = if self.param == Parametrization::Weights {
            d
        } else {
            d + 2
        };
        let h = hr * e;
        let block = |name: &str, offset: usize, rows: usize, cols: usize, doc: &str| Block {
            name: name.into(),
            offset: offset as u32,
            rows: rows as u32,
            cols: cols as u32,
            doc: doc.into(),
        };
        let (hyp_doc, last_name, last_doc) = match self.param {
            Parametrization::Weights => (
                "per control: log length-scales (state units)",
                "weights",
                "weights w_i of the basis functions (unsquashed control units)",
            ),
            Parametrization::PseudoTargets => (
                "per control: log length-scales (D, state units), log sf = 0 and log sn = log 0.01 (fixed)",
                "targets",
                "pseudo-targets of the network (pilco congp; unsquashed control units)",
            ),
        };
        PolicyInfo {
            name: "rbf-policy".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            description: "Gaussian RBF network u(x) = sat(sum_i w_i exp(-(x-c_i)' L^-1 (x-c_i)/2)), squashed into the control bounds \
                          by (9 sin v + sin 3v)/8; exact moments and Jacobians (pilco conCat(congp, gSat)). Parameters: weights (or \
                          pilco's pseudo-targets), centres, shared length-scales per control."
                .into(),
            state_dim: d as u32,
            control_dim: e as u32,
            param_count: (h + nb * d + nb * e) as u32,
            params: vec![
                block("log-lengthscales", 0, hr, e, hyp_doc),
                block("centres", h, nb, d, "basis-function centres (state units)"),
                block(last_name, h + nb * d, nb, e, last_doc),
            ],
            settings: vec![
                settings::integer("basis", 100, "number of basis functions n_b, >= 1"),
                settings::text("parametrization", "weights", "weights (the study's form, smooth in the parameters) or pseudo-targets (pilco's congp)"),
                settings::numbers("init-low", &[], "state units", "lower corner of the box the initial centres are drawn from (default: from start and target)"),
                settings::numbers("init-high", &[], "state units", "upper corner of that box"),
                settings::numbers("init-lengthscales", &[], "state units", "initial length-scales (default: twice the mean centre spacing, side / n_b^(1/D))"),
                settings::number("init-std", 0.1, "", "std of the initial weights (or pseudo-targets), >= 0"),
            ],
        }
    }

    fn set(&mut self, key: &str, v: &SettingValue) -> Result<(), String> {
        match key {
            "basis" => {
                self.basis = v.count()?;
                if self.basis == 0 {
                    return Err("must be >= 1".into());
                }
            }
            "init-low" => self.init_low = v.numbers()?,
            "init-high" => self.init_high = v.numbers()?,
            "init-lengthscales" => {
                let l = v.numbers()?;
                if let Some(x) = l.iter().find(|x| **x <= 0.0) {
                    return Err(format!("length-scales must be > 0, got {x}"));
                }
                self.init_lengthscales = l;
            }
            "init-std" => self.init_target_std = v.non_negative()?,
            "parametrization" => {
                self.param = match v.text()?.as_str() {
                    "weights" => Parametrization::Weights,
                    "pseudo-targets" => Parametrization::PseudoTargets,
                    other => {
                        return Err(format!(
                            "expected \"weights\" or \"pseudo-targets\", got {other:?}"
                        ));
                    }
                }
            }
            _ => return Err("not a setting of this policy".into()),
        }
        Ok(())
    }

    fn bind(&mut self, ctx: &PolicyContext) -> Result<(), PluginError> {
        let d = ctx.state_dim as usize;
        let e = ctx.control_min.len();
        let invalid = |key: &str, reason: String| {
            PluginError::InvalidSetting(pilco_sdk::types::SettingProblem {
                key: key.into(),
                reason,
            })
        };
        for (a, (lo, hi)) in ctx.control_min.iter().zip(&ctx.control_max).enumerate() {
            if !(hi > lo) {
                return Err(invalid(
                    "context.control-max",
                    format!("control {a}: max {hi} must exceed min {lo}"),
                ));
            }
        }
        let m0 = &ctx.initial_state.mean;
        let target = ctx.target.clone();
        let span = (0..d)
            .map(|k| (target[k] - m0[k]).abs())
            .fold(0.0, f64::max)
            .max(1.0);
        let (mut lo, mut hi) = (Vec::new(), Vec::new());
        for k in 0..d {
            let sd = ctx.initial_state.cov[k + k * d].sqrt();
            let (a, b) = (m0[k].min(target[k]), m0[k].max(target[k]));
            // Dimensions that do not move between start and target (e.g. velocity) still span
            // half the overall displacement either way.
            let pad = if b - a < 1e-9 {
                span / 2.0
            } else {
                0.1 * (b - a)
            } + 3.0 * sd;
            lo.push(a - pad);
            hi.push(b + pad);
        }
        for (key, given, default) in [
            ("init-low", &self.init_low, &mut lo),
            ("init-high", &self.init_high, &mut hi),
        ] {
            if !given.is_empty() {
                if given.len() != d {
                    return Err(invalid(
                        key,
                        format!(
                            "expected {d} entries (the state dimension), got {}",
                            given.len()
                        ),
                    ));
                }
                *default = given.clone();
            }
        }
        if let Some(k) = (0..d).find(|&k| hi[k] <= lo[k]) {
            return Err(invalid(
                "init-high",
                format!("entry {k} ({}) must exceed init-low ({})", hi[k], lo[k]),
            ));
        }
        if !self.init_lengthscales.is_empty() && self.init_lengthscales.len() != d {
            return Err(invalid(
                "init-lengthscales",
                format!("expected {d} entries, got {}", self.init_lengthscales.len()),
            ));
        }
        let umax: Vec<f64> = (0..e)
            .map(|a| (ctx.control_max[a] - ctx.control_min[a]) / 2.0)
            .collect();
        self.mid = (0..e)
            .map(|a| (ctx.control_max[a] + ctx.control_min[a]) / 2.0)
            .collect();
        self.box_lo = lo;
        self.box_hi = hi;
        self.ctrl = Some(RbfController {
            d,
            e,
            nb: self.basis as usize,
            umax,
            param: self.param,
        });
        *self.cache.borrow_mut() = None;
        Ok(())
    }

    fn init_params(&self, seed: u64) -> Result<Vec<f64>, PluginError> {
        let c = self.ctrl()?;
        let mut rng = Rng::new(seed);
        let mut p = vec![0.0; c.n_params()];
        let [_, oi, ot] = c.offsets();
        for a in 0..c.e {
            for k in 0..c.d {
                // Default: twice the mean spacing of n_b centres spread over the box side.
                let side = self.box_hi[k] - self.box_lo[k];
                let l = self
                    .init_lengthscales
                    .get(k)
                    .copied()
                    .unwrap_or(2.0 * side / (c.nb as f64).powf(1.0 / c.d as f64));
                p[c.lengthscale_index(k, a)] = l.ln();
            }
            if c.param == Parametrization::PseudoTargets {
                p[a * (c.d + 2) + c.d] = 0.0;
                p[a * (c.d + 2) + c.d + 1] = pilco_sdk::gauss::rbf::LOG_SN;
            }
        }
        for k in 0..c.d {
            for i in 0..c.nb {
                p[oi + i + k * c.nb] = rng.range(self.box_lo[k], self.box_hi[k]);
            }
        }
        for v in p[ot..].iter_mut() {
            *v = self.init_target_std * rng.normal();
        }
        Ok(p)
    }

    fn act(&self, params: &[f64], state: &[f64]) -> Result<Vec<f64>, PluginError> {
        let u = self.with_prepared(params, |p| p.act(state).map_err(gauss_error))?;
        Ok(u.iter().zip(&self.mid).map(|(u, m)| u + m).collect())
    }

    fn moments(
        &self,
        params: &[f64],
        m: &DVector<f64>,
        s: &DMatrix<f64>,
        want: bool,
    ) -> Result<Moments, PluginError> {
        let mo = self.with_prepared(params, |p| p.moments(m, s, want).map_err(gauss_error))?;
        Ok(self.shift_moments(mo))
    }
}

pilco_sdk::export_policy!(RbfPolicy);
