//! The squashed RBF controller of the study, `u = u_max (9 sin v + sin 3v)/8` with
//! `v(x) = Σ_i w_i exp(−½ (x−c_i)ᵀ Λ⁻¹ (x−c_i))` — pilco's `conCat(@congp, @gSat)` — in two
//! parametrisations:
//!
//! * [`Parametrization::Weights`] (the study's form): the weights w are parameters.
//!   `p = [vec(log l) (D x E); vec(centres) (n_b x D); vec(weights) (n_b x E)]`.
//! * [`Parametrization::PseudoTargets`] (pilco's congp): v is the posterior mean of a GP with
//!   unit signal variance and noise std 0.01 (forced) on pseudo-inputs (the centres) and
//!   pseudo-targets t, so w = (K + 0.01² I)⁻¹ t. pilco's `unwrap(policy.p)`:
//!   `p = [vec(hyp) ((D+2) x E); vec(inputs) (n_b x D); vec(targets) (n_b x E)]`, hyp column a
//!   = [log l_1..log l_D; log sf; log sn]; the log sf and log sn entries are ignored and their
//!   Jacobian columns are 0.
//!
//! With pseudo-targets the map t → w is ill-conditioned (w reaches 1e3–1e4 for random
//! targets), which makes the objective rough in p; the weights form is smooth and is the
//! default of the shipped policy.

use crate::concat::concat_squash;
use crate::error::{GaussError, check_len};
use crate::gp::GpSet;
use crate::gp_moments::{MomentOptions, gp_moments};
use crate::moments::Moments;
use crate::squash::sat;
use nalgebra::{DMatrix, DVector};
use std::sync::OnceLock;

/// How the parameter vector describes the network.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Parametrization {
    Weights,
    PseudoTargets,
}

/// Shape of an RBF controller: state dimension D, control dimension E, n_b basis functions,
/// the squash amplitudes (length E) and the parametrisation.
#[derive(Clone, Debug, PartialEq)]
pub struct RbfController {
    pub d: usize,
    pub e: usize,
    pub nb: usize,
    pub umax: Vec<f64>,
    pub param: Parametrization,
}

/// log(0.01): the noise std congp forces.
pub const LOG_SN: f64 = -4.605_170_185_988_091;

impl RbfController {
    /// pilco's congp layout.
    pub fn pilco(d: usize, e: usize, nb: usize, umax: Vec<f64>) -> Self {
        RbfController {
            d,
            e,
            nb,
            umax,
            param: Parametrization::PseudoTargets,
        }
    }

    /// The study's weights layout.
    pub fn weights(d: usize, e: usize, nb: usize, umax: Vec<f64>) -> Self {
        RbfController {
            d,
            e,
            nb,
            umax,
            param: Parametrization::Weights,
        }
    }

    /// Rows of the length-scale block: D+2 (pilco's hyp) or D.
    fn hyp_rows(&self) -> usize {
        match self.param {
            Parametrization::PseudoTargets => self.d + 2,
            Parametrization::Weights => self.d,
        }
    }

    /// Number of parameters P.
    pub fn n_params(&self) -> usize {
        self.hyp_rows() * self.e + self.nb * self.d + self.nb * self.e
    }

    /// Offsets of the three blocks (length-scales, centres, targets or weights) in p.
    pub fn offsets(&self) -> [usize; 3] {
        let h = self.hyp_rows() * self.e;
        [0, h, h + self.nb * self.d]
    }

    /// Offset in p of log l_k of output a.
    pub fn lengthscale_index(&self, k: usize, a: usize) -> usize {
        a * self.hyp_rows() + k
    }

    /// Split p into (hyp (D+2) x E, centres, targets-or-weights); log sf = 0 and log sn = log 0.01.
    pub fn unpack(
        &self,
        p: &[f64],
    ) -> Result<(DMatrix<f64>, DMatrix<f64>, DMatrix<f64>), GaussError> {
        check_len("policy parameters", p, self.n_params())?;
        crate::error::check_finite("policy parameters", p)?;
        let [_, oi, ot] = self.offsets();
        let mut hyp = DMatrix::zeros(self.d + 2, self.e);
        for a in 0..self.e {
            for k in 0..self.d {
                hyp[(k, a)] = p[self.lengthscale_index(k, a)];
            }
            hyp[(self.d, a)] = 0.0;
            hyp[(self.d + 1, a)] = LOG_SN;
        }
        let inputs = DMatrix::from_column_slice(self.nb, self.d, &p[oi..ot]);
        let last = DMatrix::from_column_slice(self.nb, self.e, &p[ot..]);
        Ok((hyp, inputs, last))
    }

    /// The network as a GP set (β = the weights).
    pub fn gp(&self, p: &[f64], inverse: bool) -> Result<GpSet, GaussError> {
        let (hyp, inputs, last) = self.unpack(p)?;
        match self.param {
            Parametrization::PseudoTargets => GpSet::new(inputs, last, hyp, inverse),
            Parametrization::Weights => Ok(GpSet {
                targets: DMatrix::zeros(self.nb, self.e),
                inputs,
                hyp,
                beta: last,
                ik: Vec::new(),
                k: Vec::new(),
                jitter: vec![0.0; self.e],
            }),
        }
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
        let beta_free = ctrl.param == Parametrization::Weights;
        let opt = MomentOptions {
            model_variance: false,
            jacobians: want_jac,
            param_jacobians: want_jac,
            jitter: 1e-6,
            beta_free,
        };
        let (mut mo, pj) = gp_moments(&self.gp, m, s, &opt)?;
        if let (Some(j), Some(pj)) = (mo.jac.as_mut(), pj) {
            let (d, e, np) = (ctrl.d, ctrl.e, ctrl.n_params());
            let [_, oi, ot] = ctrl.offsets();
            // the parameter Jacobians only (the fixed log sf and log sn columns stay 0)
            let (mut dm_dp, mut ds_dp, mut dc_dp) = (
                DMatrix::zeros(e, np),
                DMatrix::zeros(e * e, np),
                DMatrix::zeros(d * e, np),
            );
            for (dst, h, i, t) in [
                (&mut dm_dp, &pj.dm_dh, &pj.dm_di, &pj.dm_dt),
                (&mut ds_dp, &pj.ds_dh, &pj.ds_di, &pj.ds_dt),
                (&mut dc_dp, &pj.dc_dh, &pj.dc_di, &pj.dc_dt),
            ] {
                // Length-scales: column a(D+2)+k of the GP's hyp Jacobian.
                for a in 0..e {
                    for k in 0..d {
                        dst.column_mut(ctrl.lengthscale_index(k, a))
                            .copy_from(&h.column(a * (d + 2) + k));
                    }
                }
                dst.columns_mut(oi, ot - oi).copy_from(i);
                dst.columns_mut(ot, np - ot).copy_from(t);
            }
            j.dm_dp = dm_dp;
            j.ds_dp = ds_dp;
            j.dc_dp = dc_dp;
        }
        Ok(mo)
    }

    /// Squashed controller moments (pilco `conCat(@congp, @gSat)`). An installed offload
    /// ([`set_rbf_offload`]: a plugin's host) is tried first.
    pub fn moments(
        &self,
        m: &DVector<f64>,
        s: &DMatrix<f64>,
        want_jac: bool,
    ) -> Result<Moments, GaussError> {
        if let Some(mo) = rbf_offload().and_then(|f| f(self, m, s, want_jac)) {
            return Ok(mo);
        }
        let con = self.congp(m, s, want_jac)?;
        Ok(concat_squash(&con, m, s, &self.ctrl.umax, want_jac))
    }
}
/// The moments of a whole network computed elsewhere (a plugin's SDK installs it: the host
/// computes them inside [`crate::bits::portable::as_plugin`], so with the bits they get here),
/// tried first by [`Prepared::moments`].
/// Computes a prepared network's moments at N(m, s) (with Jacobians when asked) elsewhere, or
/// returns `None` to have them computed here.
pub type RbfOffload = fn(&Prepared, &DVector<f64>, &DMatrix<f64>, bool) -> Option<Moments>;

static RBF_OFFLOAD: OnceLock<RbfOffload> = OnceLock::new();

/// Install `f` for the rest of the process (the first call wins; returns whether this one did).
pub fn set_rbf_offload(f: RbfOffload) -> bool {
    RBF_OFFLOAD.set(f).is_ok()
}

/// The installed RBF offload, if any.
pub(crate) fn rbf_offload() -> Option<RbfOffload> {
    RBF_OFFLOAD.get().copied()
}
