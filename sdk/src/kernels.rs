//! The host's native numerics (`pilco:plugin/kernels`, `wit/kernels.wit`) behind the Gaussian
//! blocks: [`install`] hands the blocks' n² kernel calls, and a whole RBF network's moments,
//! to the host when the plugin runs in the sandbox (wasm32), where it would compute with two
//! f64 lanes. The host computes them as the plugin would (one block of rows per pair; the
//! plugin's rounding, `pilco_gauss::bits::portable`), so the results have the same bits either way;
//! when the host declines (above its size limit) or answers out of shape, the work runs here.
//! Natively (a plugin's own `cargo test`) nothing is installed.

/// Install the host's numerics for this instance's Gaussian blocks (once; cheap to call again).
pub fn install() {
    #[cfg(target_arch = "wasm32")]
    {
        pilco_gauss::kernel::offload::set_offload(guest::offload);
        pilco_gauss::rbf::set_rbf_offload(guest::rbf_offload);
    }
}

#[cfg(target_arch = "wasm32")]
mod guest {
    use crate::bindings::policy_world::pilco::plugin::kernels::{
        PairInput, PairOutput, RbfNetwork, RbfOutput, pair_kernels, rbf_moments,
    };
    use pilco_gauss::kernel::{KernelInput, KernelOutput};
    use pilco_gauss::rbf::{Parametrization, Prepared};
    use pilco_gauss::{DMatrix, DVector, Jacobians, Moments};

    pub(super) fn rbf_offload(
        p: &Prepared,
        m: &DVector<f64>,
        s: &DMatrix<f64>,
        want: bool,
    ) -> Option<Moments> {
        let (ctrl, gp) = (&p.ctrl, &p.gp);
        let pseudo = ctrl.param == Parametrization::PseudoTargets;
        // (K + sn² I)⁻¹ and K enter the parameter Jacobians of pseudo-targets only
        fn slices(ms: &[DMatrix<f64>], send: bool) -> Vec<&[f64]> {
            if send {
                ms.iter().map(|k| k.as_slice()).collect()
            } else {
                Vec::new()
            }
        }
        let send = pseudo && want;
        let (ik, k) = (slices(&gp.ik, send), slices(&gp.k, send));
        let net = RbfNetwork {
            d: ctrl.d as u32,
            e: ctrl.e as u32,
            pseudo_targets: pseudo,
            umax: &ctrl.umax,
            hyp: gp.hyp.as_slice(),
            inputs: gp.inputs.as_slice(),
            beta: gp.beta.as_slice(),
            ik: &ik,
            k: &k,
        };
        let out = rbf_moments(net, m.as_slice(), s.as_slice(), want).ok()?;
        rbf_output(out, ctrl.d, ctrl.e, ctrl.n_params(), want)
    }

    /// The host's moments, if they have the shapes asked for.
    fn rbf_output(o: RbfOutput, d: usize, e: usize, np: usize, want: bool) -> Option<Moments> {
        let mat = |v: Vec<f64>, rows: usize, cols: usize| {
            (v.len() == rows * cols).then(|| DMatrix::from_vec(rows, cols, v))
        };
        let jac = match (o.jacobians, want) {
            (None, false) => None,
            (Some(j), true) => Some(Jacobians {
                dm_dm: mat(j.dm_dm, e, d)?,
                ds_dm: mat(j.ds_dm, e * e, d)?,
                dc_dm: mat(j.dc_dm, d * e, d)?,
                dm_ds: mat(j.dm_ds, e, d * d)?,
                ds_ds: mat(j.ds_ds, e * e, d * d)?,
                dc_ds: mat(j.dc_ds, d * e, d * d)?,
                dm_dp: mat(j.dm_dp, e, np)?,
                ds_dp: mat(j.ds_dp, e * e, np)?,
                dc_dp: mat(j.dc_dp, d * e, np)?,
            }),
            _ => return None,
        };
        Some(Moments {
            m: (o.m.len() == e).then(|| DVector::from_vec(o.m))?,
            s: mat(o.s, e, e)?,
            c: mat(o.c, d, e)?,
            jac,
        })
    }

    pub(super) fn offload(inps: &[KernelInput<'_>]) -> Option<Vec<KernelOutput>> {
        let pairs: Vec<PairInput<'_>> = inps
            .iter()
            .map(|p| PairInput {
                d: p.u.ncols() as u32,
                alpha: p.alpha,
                gamma: p.gamma,
                u: p.u.as_slice(),
                xi: p.xi.as_slice(),
                nu: p.nu.as_slice(),
                wa: p.wa,
                wb: p.wb,
                ik: p.ik.map(|m| m.as_slice()),
                symmetric: p.symmetric,
                reductions: p.reductions,
                qb: p.qb,
            })
            .collect();
        let outs = pair_kernels(&pairs).ok()?;
        if outs.len() != inps.len() {
            return None;
        }
        outs.into_iter()
            .zip(inps)
            .map(|(o, p)| output(o, p))
            .collect()
    }

    /// The host's answer for one pair, if it has the shape asked for.
    fn output(o: PairOutput, p: &KernelInput<'_>) -> Option<KernelOutput> {
        let (n, d) = (p.alpha.len(), p.u.ncols());
        let qn = if p.qb { n } else { 0 };
        let shaped = o.r.len() == n
            && o.cc.len() == n
            && o.gnu.len() == n * d
            && o.gtnu.len() == n * d
            && o.qb.len() == qn
            && o.qtb.len() == qn;
        shaped.then(|| KernelOutput {
            sum: o.sum,
            r: DVector::from_vec(o.r),
            cc: DVector::from_vec(o.cc),
            gnu: DMatrix::from_vec(n, d, o.gnu),
            gtnu: DMatrix::from_vec(n, d, o.gtnu),
            qb: p
                .qb
                .then(|| (DVector::from_vec(o.qb), DVector::from_vec(o.qtb))),
            ikq: o.ikq,
        })
    }
}
