//! pilco-core: PILCO's numerics with no WebAssembly in sight — the GP dynamics model and its
//! training (full and FITC, pilco's curbs), L-BFGS with a Moré–Thuente line search, the
//! long-term prediction by exact moment matching (angles augmented by their sine and cosine,
//! pilco's `angi`/`poli`/`dyni`/`difi` index sets), and the policy objective J with its analytic
//! gradient. The policy, the cost and the dynamics enter through traits ([`predict::PolicyModel`],
//! [`predict::CostModel`], [`predict::DynamicsModel`]); `pilco-host` implements the first two for
//! its sandboxed plugins, and native implementations of the shipped blocks serve tests and
//! benchmarks.
#![deny(unsafe_code)]

pub mod gp;
pub mod optim;
pub mod predict;
