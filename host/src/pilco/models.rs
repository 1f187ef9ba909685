//! What the propagation needs from a policy, a cost and the dynamics: moments in the block
//! contract. The plugins implement these traits; so do native versions of the shipped
//! policy and cost, for tests and benchmarks.

use crate::plugin::{CostPlugin, PolicyPlugin};
use anyhow::Result;
use pilco_gauss::gp::GpSet;
use pilco_gauss::gp_moments::{MomentOptions, gp_moments};
use pilco_gauss::rbf::{Prepared, RbfController};
use pilco_gauss::{DMatrix, DVector, Moments, loss_sat};

/// A policy's control moments for a Gaussian state, with Jacobians w.r.t. m, s and p.
pub trait PolicyModel {
    fn n_params(&self) -> usize;
    fn moments(
        &mut self,
        p: &[f64],
        m: &DVector<f64>,
        s: &DMatrix<f64>,
        want_jac: bool,
    ) -> Result<Moments>;
}

/// A cost's moments: `m[0]` = E[c], `s[0]` = Var[c], Jacobians `dm_dm`, `dm_ds` (and `ds_*`).
pub trait CostModel {
    fn expected(&mut self, m: &DVector<f64>, s: &DMatrix<f64>, want_jac: bool) -> Result<Moments>;
}

impl PolicyModel for PolicyPlugin {
    fn n_params(&self) -> usize {
        self.param_count()
    }
    fn moments(
        &mut self,
        p: &[f64],
        m: &DVector<f64>,
        s: &DMatrix<f64>,
        want_jac: bool,
    ) -> Result<Moments> {
        Ok(PolicyPlugin::moments(
            self,
            p,
            m.as_slice(),
            s.as_slice(),
            want_jac,
        )?)
    }
}

impl CostModel for CostPlugin {
    fn expected(&mut self, m: &DVector<f64>, s: &DMatrix<f64>, want_jac: bool) -> Result<Moments> {
        Ok(CostPlugin::expected(
            self,
            m.as_slice(),
            s.as_slice(),
            want_jac,
        )?)
    }
}

/// The RBF policy computed natively (the same blocks the plugin uses).
pub struct NativeRbf {
    pub ctrl: RbfController,
    cache: Option<(Vec<f64>, Prepared)>,
}

impl NativeRbf {
    pub fn new(ctrl: RbfController) -> Self {
        NativeRbf { ctrl, cache: None }
    }
    fn prepared(&mut self, p: &[f64]) -> Result<&Prepared> {
        if !matches!(&self.cache, Some((q, _)) if q.as_slice() == p) {
            self.cache = Some((p.to_vec(), self.ctrl.prepare(p)?));
        }
        Ok(&self.cache.as_ref().expect("filled").1)
    }
    /// The control for a known state.
    pub fn act(&mut self, p: &[f64], x: &[f64]) -> Result<Vec<f64>> {
        Ok(self.prepared(p)?.act(x)?)
    }
}

impl PolicyModel for NativeRbf {
    fn n_params(&self) -> usize {
        self.ctrl.n_params()
    }
    fn moments(
        &mut self,
        p: &[f64],
        m: &DVector<f64>,
        s: &DMatrix<f64>,
        want_jac: bool,
    ) -> Result<Moments> {
        Ok(self.prepared(p)?.moments(m, s, want_jac)?)
    }
}

/// The saturating cost computed natively: target z, weight W.
pub struct NativeSaturating {
    pub z: DVector<f64>,
    pub w: DMatrix<f64>,
}

impl CostModel for NativeSaturating {
    fn expected(&mut self, m: &DVector<f64>, s: &DMatrix<f64>, want_jac: bool) -> Result<Moments> {
        Ok(loss_sat::loss_sat(m, s, &self.z, &self.w, want_jac))
    }
}

/// The learned dynamics: E GPs over [x, u] predicting the state change Δx.
pub struct Dynamics {
    pub gp: GpSet,
}

impl Dynamics {
    /// Moments of Δx for [x; u] ~ N(m, s), with the GP's model uncertainty (pilco gp0d).
    pub fn moments(&self, m: &DVector<f64>, s: &DMatrix<f64>, want_jac: bool) -> Result<Moments> {
        let opt = MomentOptions {
            model_variance: true,
            jacobians: want_jac,
            param_jacobians: false,
            jitter: 0.0,
            beta_free: false,
        };
        Ok(gp_moments(&self.gp, m, s, &opt)?.0)
    }
}
