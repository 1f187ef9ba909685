//! What the propagation needs from a policy, a cost and the dynamics: moments in the block
//! contract. `pilco-host` implements the policy and cost traits for its sandboxed plugins; the
//! GP model implements the dynamics trait (full or FITC, one moment-matching code); native
//! versions of the shipped policy and cost serve tests and benchmarks.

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

/// A learned dynamics model: the moments of its outputs (one per state entry: the change or the
/// next value, see [`super::Layout`]) for a Gaussian input (the model inputs, then the
/// controls), including the model's own uncertainty, with Jacobians w.r.t. the input's m and s.
pub trait DynamicsModel {
    /// Number of inputs (model inputs + controls).
    fn n_inputs(&self) -> usize;
    /// Number of outputs (the state dimension).
    fn n_outputs(&self) -> usize;
    fn moments(&self, m: &DVector<f64>, s: &DMatrix<f64>, want_jac: bool) -> Result<Moments>;
}

/// The learned dynamics: E GPs (full or FITC) over the model inputs and the controls.
pub struct Dynamics {
    pub gp: GpSet,
}

impl DynamicsModel for Dynamics {
    fn n_inputs(&self) -> usize {
        self.gp.d()
    }
    fn n_outputs(&self) -> usize {
        self.gp.e()
    }
    /// Moments of the outputs with the GP's model uncertainty (pilco gp0d).
    fn moments(&self, m: &DVector<f64>, s: &DMatrix<f64>, want_jac: bool) -> Result<Moments> {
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
