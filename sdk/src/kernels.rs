//! The host's native n² kernel (`pilco:plugin/kernels`, `wit/kernels.wit`) behind the Gaussian
//! blocks: [`install`] hands the blocks' kernel calls to the host when the plugin runs in the
//! sandbox (wasm32), where it would compute with two f64 lanes. The host runs the kernel as the
//! plugin would (one block of rows per pair), so the results have the same bits either way;
//! when the host declines (above its size limit) or answers out of shape, the kernel runs here.
//! Natively (a plugin's own `cargo test`) nothing is installed.

/// Install the host's kernel for this instance's Gaussian blocks (once; cheap to call again).
pub fn install() {
    #[cfg(target_arch = "wasm32")]
    {
        pilco_gauss::kernel_offload::set_offload(guest::offload);
    }
}

#[cfg(target_arch = "wasm32")]
mod guest {
    use crate::bindings::policy_world::pilco::plugin::kernels::{
        PairInput, PairOutput, pair_kernels,
    };
    use pilco_gauss::kernel::{KernelInput, KernelOutput};
    use pilco_gauss::{DMatrix, DVector};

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
