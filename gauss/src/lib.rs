//! Gaussian moment-matching blocks shared by the pilco host and its plugins.
//!
//! Every block follows one contract, the one of pilco-matlab's `gp*`, `con*`, `gSat` and
//! `lossSat` functions: given parameters p and a Gaussian input x ~ N(m, s) (D mean, D x D
//! covariance), return the output's mean M (E), covariance S (E x E), `C = inv(s) cov[x, y]`
//! (D x E) and, behind a flag, their Jacobians with respect to m, s and p ([`Moments`]).
//!
//! Layouts (as in pilco-matlab, see `tests/golden/README.md`):
//! * matrices are column-major (`nalgebra` stores them that way): A(i,j) at `i + j*rows`;
//! * a Jacobian dX/dY has one row per entry of vec(X), one column per entry of vec(Y);
//! * derivatives with respect to a covariance are *symmetric-split*: dX/ds_ab = dX/ds_ba.
//!
//! Blocks: [`gp_moments`] (a GP at a Gaussian input, with or without model uncertainty —
//! pilco's gp0d and gp2d), [`gp_params`] (its Jacobians w.r.t. training inputs, targets and
//! hyper-parameters, for RBF policies), [`squash`] (gSin/gSat), [`linear`] (conlin),
//! [`concat`] (conCat: controller then squash), [`loss_sat`] (lossSat), [`rbf`] (the squashed RBF
//! controller in pilco's parameter layout), and [`fd`], a finite-difference checker used by the
//! tests of every block and by plugin authors. [`portable::as_plugin`] runs the blocks natively
//! with the bits they have inside a plugin (wasm32), for the host's `pilco:plugin/kernels`.

// The only unsafe code is the run-time CPU dispatch on x86-64: the n² kernel's SIMD (the
// intrinsics of `lanes`, the dispatch in `kernel_pass`, the chunk's loads in `kernel_tile`
// after its checks) and `fused`'s FMA (each allowed there, with its safety argument).
#![deny(unsafe_code)]

pub mod concat;
pub mod error;
pub mod fastexp;
pub mod fd;
#[allow(unsafe_code)]
pub mod fused;
pub mod gp;
pub mod gp_moments;
mod gp_pairs;
pub mod gp_params;
pub mod kernel;
mod kernel_loops;
pub mod kernel_offload;
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod kernel_pass;
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod kernel_tile;
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod lanes;
pub mod layout;
pub mod linear;
pub mod loss_sat;
pub mod math;
pub mod moments;
mod ordered;
pub mod portable;
pub mod rbf;
pub mod rng;
pub mod select;
pub mod small;
pub mod squash;
pub mod trig;

pub use error::GaussError;
pub use moments::{Jacobians, Moments};
pub use nalgebra::{DMatrix, DVector};
