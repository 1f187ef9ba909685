//! The sandboxed policy and cost plugins as the core's [`PolicyModel`] and [`CostModel`].

use super::{CostPlugin, PolicyPlugin};
use anyhow::Result;
use pilco_core::predict::{CostModel, PolicyModel};
use pilco_gauss::{DMatrix, DVector, Moments};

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
