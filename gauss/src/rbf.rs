//! The squashed RBF controller of the study: pilco's `conCat(@congp, @gSat)`.
//!
//! `v(x) = Σ_i β_i exp(−½ (x−c_i)ᵀ Λ⁻¹ (x−c_i))` is the posterior mean of a GP with unit signal
//! variance and noise std 0.01 (both fixed, as congp forces them) trained on pseudo-inputs
//! (the centres c_i) and pseudo-targets; `u = u_max (9 sin v + sin 3v)/8`.
//!
//! Parameter vector (pilco's `unwrap(policy.p)`, fields alphabetical, each column-major):
//! `p = [vec(hyp) ((D+2) x E); vec(inputs) (n_b x D); vec(targets) (n_b x E)]`, hyp column a =
//! [log l_1..log l_D; log sf; log sn]. The log sf and log sn entries are ignored (forced to 0
//! and log 0.01) and their Jacobian columns are 0.

use crate::concat::concat_squash;
use crate::error::{GaussError, check_len};
use crate::gp::GpSet;
use crate::gp_moments::{MomentOptions, gp_moments};
use crate::moments::{Jacobians, Moments};
use crate::squash::sat;
use nalgebra::{DMatrix, DVector};

/// Shape of an RBF controller: state dimension D, control dimension E, n_b basis functions,
/// and the squash amplitudes (length E).
#[derive(Clone, Debug, PartialEq)]
pub struct RbfController {
    pub d: usize,
    pub e: usize,
    pub nb: usize,
    pub umax: Vec<f64>,
}

/// log(0.01): the noise std congp forces.
pub const LOG_SN: f64 = -4.605_170_185_988_091;

impl RbfController {
    /// Number of parameters P = (D+2)E + n_b D + n_b E.
    pub fn n_params(&self) -> usize {
        (self.d + 2) * self.e + self.nb * self.d + self.nb * self.e
    }

    /// Offsets of the three blocks (hyp, inputs, targets) in p.
    pub fn offsets(&self) -> [usize; 3] {
        let h = (self.d + 2) * self.e;
        [0, h, h + self.nb * self.d]
    }

    /// Split p into (hyp, inputs, targets), forcing log sf = 0 and log sn = log 0.01.
    pub fn unpack(
        &self,
        p: &[f64],
    ) -> Result<(DMatrix<f64>, DMatrix<f64>, DMatrix<f64>), GaussError> {
        check_len("policy parameters", p, self.n_params())?;
        crate::error::check_finite("policy parameters", p)?;
        let [_, oi, ot] = self.offsets();
        let mut hyp = DMatrix::from_column_slice(self.d + 2, self.e, &p[..oi]);
        for a in 0..self.e {
            hyp[(self.d, a)] = 0.0;
            hyp[(self.d + 1, a)] = LOG_SN;
        }
        let inputs = DMatrix::from_column_slice(self.nb, self.d, &p[oi..ot]);
        let targets = DMatrix::from_column_slice(self.nb, self.e, &p[ot..]);
        Ok((hyp, inputs, targets))
    }

    /// The GP whose mean is the unsquashed controller.
    pub fn gp(&self, p: &[f64], inverse: bool) -> Result<GpSet, GaussError> {
        let (hyp, inputs, targets) = self.unpack(p)?;
        GpSet::new(inputs, targets, hyp, inverse)
    }

    /// Factorise the network for parameters `p` once, for many calls with the same p.
    pub fn prepare(&self, p: &[f64]) -> Result<Prepared, GaussError> {
        Ok(Prepared {
            ctrl: self.clone(),
            gp: self.gp(p, true)?,
        })
    }

    /// Unsquashed controller moments (pilco congp), Jacobians w.r.t. m, s and p when asked.
    pub fn congp(
        &self,
        p: &[f64],
        m: &DVector<f64>,
        s: &DMatrix<f64>,
        want_jac: bool,
    ) -> Result<Moments, GaussError> {
        self.prepare(p)?.congp(m, s, want_jac)
    }

    /// Squashed controller moments (pilco `conCat(@congp, @gSat)`).
    pub fn moments(
        &self,
        p: &[f64],
        m: &DVector<f64>,
        s: &DMatrix<f64>,
        want_jac: bool,
    ) -> Result<Moments, GaussError> {
        self.prepare(p)?.moments(m, s, want_jac)
    }

    /// The control for a known state x (length D).
    pub fn act(&self, p: &[f64], x: &[f64]) -> Result<Vec<f64>, GaussError> {
        Prepared {
            ctrl: self.clone(),
            gp: self.gp(p, false)?,
        }
        .act(x)
    }
}

/// An RBF controller with its network factorised for one parameter vector.
#[derive(Clone, Debug)]
pub struct Prepared {
    pub ctrl: RbfController,
    pub gp: GpSet,
}

impl Prepared {
    /// The control for a known state x (length D).
    pub fn act(&self, x: &[f64]) -> Result<Vec<f64>, GaussError> {
        let (ctrl, gp) = (&self.ctrl, &self.gp);
        check_len("policy state", x, ctrl.d)?;
        crate::error::check_finite("policy state", x)?;
        let xm = DMatrix::from_row_slice(1, ctrl.d, x);
        Ok((0..ctrl.e)
            .map(|a| {
                let k = crate::gp::kernel_matrix(&xm, &gp.inputs, &gp.hyp, a);
                let v: f64 = (0..ctrl.nb).map(|i| k[(0, i)] * gp.beta[(i, a)]).sum();
                sat(v, ctrl.umax[a])
            })
            .collect())
    }

    /// Unsquashed controller moments (pilco congp).
    pub fn congp(
        &self,
        m: &DVector<f64>,
        s: &DMatrix<f64>,
        want_jac: bool,
    ) -> Result<Moments, GaussError> {
        let ctrl = &self.ctrl;
        let opt = MomentOptions {
            model_variance: false,
            jacobians: want_jac,
            param_jacobians: want_jac,
            jitter: 1e-6,
        };
        let (mut mo, pj) = gp_moments(&self.gp, m, s, &opt)?;
        if let (Some(j), Some(pj)) = (mo.jac.as_mut(), pj) {
            let (d, e, np) = (ctrl.d, ctrl.e, ctrl.n_params());
            let [_, oi, ot] = ctrl.offsets();
            let mut full = Jacobians::zeros(d, e, np);
            for (dst, h, i, t) in [
                (&mut full.dm_dp, &pj.dm_dh, &pj.dm_di, &pj.dm_dt),
                (&mut full.ds_dp, &pj.ds_dh, &pj.ds_di, &pj.ds_dt),
                (&mut full.dc_dp, &pj.dc_dh, &pj.dc_di, &pj.dc_dt),
            ] {
                dst.columns_mut(0, oi).copy_from(h);
                dst.columns_mut(oi, ot - oi).copy_from(i);
                dst.columns_mut(ot, np - ot).copy_from(t);
                for a in 0..e {
                    let base = a * (d + 2);
                    dst.column_mut(base + d).fill(0.0);
                    dst.column_mut(base + d + 1).fill(0.0);
                }
            }
            j.dm_dp = full.dm_dp;
            j.ds_dp = full.ds_dp;
            j.dc_dp = full.dc_dp;
        }
        Ok(mo)
    }

    /// Squashed controller moments (pilco `conCat(@congp, @gSat)`).
    pub fn moments(
        &self,
        m: &DVector<f64>,
        s: &DMatrix<f64>,
        want_jac: bool,
    ) -> Result<Moments, GaussError> {
        let con = self.congp(m, s, want_jac)?;
        Ok(concat_squash(&con, m, s, &self.ctrl.umax, want_jac))
    }
}
