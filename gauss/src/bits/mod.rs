//! What keeps the blocks' results the same bits on every CPU and in every plugin: sums formed in
//! a fixed order (`ordered`), the chain rule's small products by their non-zeros (`small`),
//! detecting whether nalgebra's large products fuse multiply and add here ([`fused`]) and
//! running the blocks natively with a plugin's bits ([`portable`]).
//!
//! **The process-wide switches that change results** (there are no others):
//! * [`portable::as_plugin`] — a thread-local flag: inside it, on a CPU where nalgebra's large
//!   products use FMA, the blocks form those products unfused, as wasm does, and the n² kernel
//!   runs one block of rows per pair (the host's `rbf-moments` for a plugin);
//! * [`crate::kernel::offload::set_offload`] and `set_rbf_offload` — installed once per process
//!   (a plugin's SDK does it): the kernel's pairs, or a whole RBF network's moments, are handed to
//!   the host, which computes the same bits natively;
//! * `PILCO_LANES=avx2|plain` — the environment variable that narrows the kernel's SIMD lanes on
//!   x86-64 (read once; every choice gives the same bits, it is for tests and benchmarks).

#[allow(unsafe_code)]
pub mod fused;
pub(crate) mod ordered;
pub mod portable;
pub mod small;
