//! The cost's moments for a predicted state x ~ N(m, s) (pilco's loss functions through
//! `value.m`): on the augmented state when the layout has angles, with the Jacobians chained
//! through the augmentation back to the state.

use super::layout::Layout;
use super::models::CostModel;
use anyhow::Result;
use pilco_gauss::{DMatrix, DVector};

/// The expected cost of x ~ N(m, s), its variance, dE/dm (1 x D), dE/ds (1 x D²), and
/// dVar/dm, dVar/ds (same shapes).
pub struct CostAt {
    pub mean: f64,
    pub var: f64,
    pub grad: Option<(DMatrix<f64>, DMatrix<f64>)>,
    pub var_grad: Option<(DMatrix<f64>, DMatrix<f64>)>,
}

/// The cost's moments for the state x ~ N(m, s): on the augmented state when the layout has
/// angles (Jacobians chained through the augmentation), on x itself otherwise.
pub fn cost_at(
    cost: &mut dyn CostModel,
    layout: &Layout,
    m: &DVector<f64>,
    s: &DMatrix<f64>,
    want_jac: bool,
) -> Result<CostAt> {
    if layout.angles.is_empty() {
        let c = cost.expected(m, s, want_jac)?;
        let (grad, var_grad) = match c.jac {
            Some(j) => (Some((j.dm_dm, j.dm_ds)), Some((j.ds_dm, j.ds_ds))),
            None => (None, None),
        };
        return Ok(CostAt {
            mean: c.m[0],
            var: c.s[(0, 0)],
            grad,
            var_grad,
        });
    }
    let aug = layout.augment_gaussian(m, s, want_jac);
    let c = cost.expected(&aug.m, &aug.s, want_jac)?;
    let (grad, var_grad) = match (c.jac, aug.jac) {
        (Some(cj), Some([mdm, mds, sdm, sds])) => (
            Some((
                &cj.dm_dm * &mdm + &cj.dm_ds * &sdm,
                &cj.dm_dm * &mds + &cj.dm_ds * &sds,
            )),
            Some((
                &cj.ds_dm * &mdm + &cj.ds_ds * &sdm,
                &cj.ds_dm * &mds + &cj.ds_ds * &sds,
            )),
        ),
        _ => (None, None),
    };
    Ok(CostAt {
        mean: c.m[0],
        var: c.s[(0, 0)],
        grad,
        var_grad,
    })
}
