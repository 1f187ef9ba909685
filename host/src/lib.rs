//! pilco-host: PILCO (Gaussian-process dynamics, exact moment matching, analytic policy
//! gradients) with every plant, cost, policy and profile transform a sandboxed WebAssembly
//! component. The numerics live in `pilco-core` (no wasmtime); this crate is the sandbox, the
//! learning loop, the conformance suites and the command line.
#![deny(unsafe_code)]

pub mod bindings;
pub mod cli;
pub mod conform;
pub mod linear;
pub mod plugin;
pub mod report;
pub mod scenario;
pub mod settings;
pub mod study;
pub mod sweep;
