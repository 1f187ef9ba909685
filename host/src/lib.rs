//! pilco-host: PILCO (Gaussian-process dynamics, exact moment matching, analytic policy
//! gradients) with every plant, cost, policy and profile transform a sandboxed WebAssembly
//! component.
#![deny(unsafe_code)]

pub mod bindings;
pub mod cli;
pub mod conform;
pub mod gp;
pub mod optim;
pub mod pilco;
pub mod plugin;
pub mod settings;
pub mod study;
