//! The result type every block returns.

use nalgebra::{DMatrix, DVector};

/// Output moments of a block for x ~ N(m, s), input dimension D, output dimension E.
#[derive(Clone, Debug, PartialEq)]
pub struct Moments {
    /// Output mean M, length E.
    pub m: DVector<f64>,
    /// Output covariance S, E x E (symmetric).
    pub s: DMatrix<f64>,
    /// `inv(s) * cov[x, y]`, D x E (pilco's C or V).
    pub c: DMatrix<f64>,
    /// Jacobians, when asked for.
    pub jac: Option<Jacobians>,
}

/// Jacobians of a block's (M, S, C) with respect to input mean m, input covariance s and the
/// block's parameters p (P of them; P = 0 for blocks without parameters).
///
/// Shapes: `dm_dm` E x D, `ds_dm` E² x D, `dc_dm` DE x D, `dm_ds` E x D², `ds_ds` E² x D²,
/// `dc_ds` DE x D², `dm_dp` E x P, `ds_dp` E² x P, `dc_dp` DE x P. Rows index vec(output), columns
/// vec(input), both column-major; s-columns are symmetric-split.
#[derive(Clone, Debug, PartialEq)]
pub struct Jacobians {
    pub dm_dm: DMatrix<f64>,
    pub ds_dm: DMatrix<f64>,
    pub dc_dm: DMatrix<f64>,
    pub dm_ds: DMatrix<f64>,
    pub ds_ds: DMatrix<f64>,
    pub dc_ds: DMatrix<f64>,
    pub dm_dp: DMatrix<f64>,
    pub ds_dp: DMatrix<f64>,
    pub dc_dp: DMatrix<f64>,
}

impl Jacobians {
    /// The nine blocks by name, in the order of `policy-jacobians` (`wit/policy.wit`).
    pub fn named(&self) -> [(&'static str, &DMatrix<f64>); 9] {
        [
            ("dm_dm", &self.dm_dm),
            ("ds_dm", &self.ds_dm),
            ("dc_dm", &self.dc_dm),
            ("dm_ds", &self.dm_ds),
            ("ds_ds", &self.ds_ds),
            ("dc_ds", &self.dc_ds),
            ("dm_dp", &self.dm_dp),
            ("ds_dp", &self.ds_dp),
            ("dc_dp", &self.dc_dp),
        ]
    }

    /// All-zero Jacobians for input dimension `d`, output dimension `e`, `p` parameters.
    pub fn zeros(d: usize, e: usize, p: usize) -> Self {
        Jacobians {
            dm_dm: DMatrix::zeros(e, d),
            ds_dm: DMatrix::zeros(e * e, d),
            dc_dm: DMatrix::zeros(d * e, d),
            dm_ds: DMatrix::zeros(e, d * d),
            ds_ds: DMatrix::zeros(e * e, d * d),
            dc_ds: DMatrix::zeros(d * e, d * d),
            dm_dp: DMatrix::zeros(e, p),
            ds_dp: DMatrix::zeros(e * e, p),
            dc_dp: DMatrix::zeros(d * e, p),
        }
    }
}

impl Moments {
    /// Input dimension D.
    pub fn input_dim(&self) -> usize {
        self.c.nrows()
    }
    /// Output dimension E.
    pub fn output_dim(&self) -> usize {
        self.m.len()
    }
}
