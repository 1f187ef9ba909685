//! The n² kernel run somewhere else: a plugin (wasm32, two f64 lanes) may hand its pairs to the
//! host, which runs the same kernel natively (`pilco:plugin/kernels` in `wit/kernels.wit`).
//!
//! * [`pair_kernels_serial`] is the kernel as a build without the `parallel` feature runs it:
//!   one block of rows per pair, so the bits are those the plugin would get by itself (every
//!   version of the block — AVX-512, AVX2, plain arrays, the separate loops — gives the same
//!   bits; `kernel::tests`).
//! * [`set_offload`] installs a function that [`crate::kernel::pair_kernels`] tries first; when
//!   it returns `None` (the host refused, e.g. above its size limit) the kernel runs here.
//! * [`crate::rbf::set_rbf_offload`] does the same for a whole RBF network's moments.

use crate::kernel::{KernelInput, KernelOutput};
use std::sync::OnceLock;

/// Runs the pairs elsewhere, or returns `None` to have them run here.
pub type Offload = fn(&[KernelInput<'_>]) -> Option<Vec<KernelOutput>>;

static OFFLOAD: OnceLock<Offload> = OnceLock::new();

/// Install `f` for the rest of the process (the first call wins; returns whether this one did).
pub fn set_offload(f: Offload) -> bool {
    OFFLOAD.set(f).is_ok()
}

/// The installed offload, if any.
pub(crate) fn offload() -> Option<Offload> {
    OFFLOAD.get().copied()
}

/// The kernels of several pairs, each in one block of rows on the calling thread: the bits a
/// build without the `parallel` feature (a plugin) gets from [`crate::kernel::pair_kernels`].
pub fn pair_kernels_serial(inps: &[KernelInput<'_>]) -> Vec<KernelOutput> {
    inps.iter()
        .map(|inp| {
            let n = inp.alpha.len();
            let mut acc = crate::kernel::Acc::new(inp);
            crate::kernel::block(inp, 0..n, &mut acc);
            crate::kernel::output(inp, acc)
        })
        .collect()
}
