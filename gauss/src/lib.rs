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
//! pilco's gp0d and gp2d), [`gp_moments::params`] (its Jacobians w.r.t. training inputs, targets and
//! hyper-parameters, for RBF policies), [`squash`] (gSin/gSat), [`linear`] (conlin),
//! [`concat`] (conCat: controller then squash), [`loss_sat`] (lossSat), [`rbf`] (the squashed RBF
//! controller in pilco's parameter layout), and [`fd`], a finite-difference checker used by the
//! tests of every block and by plugin authors.
//!
//! Beneath the blocks: [`kernel`] (the n² kernel of moment matching: its pass, tiles, SIMD lanes,
//! exp, loops and offload to the host) and [`bits`] (what keeps the same bits everywhere — the
//! ordered sums, the small products, FMA detection and [`bits::portable::as_plugin`], which runs
//! the blocks natively with the bits they have inside a plugin, for the host's
//! `pilco:plugin/kernels`). The process-wide switches that change results are listed once, in
//! [`bits`].

// The only unsafe code is the run-time CPU dispatch on x86-64: the n² kernel's SIMD (the
// intrinsics of `kernel::lanes`, the dispatch in `kernel::pass`, the chunk's loads in
// `kernel::tile` after its checks) and `bits::fused`'s FMA (each allowed there, with its safety
// argument).
#![deny(unsafe_code)]

pub mod bits;
pub mod concat;
pub mod error;
pub mod fd;
pub mod gp;
pub mod gp_moments;
pub mod kernel;
pub mod layout;
pub mod linear;
pub mod loss_sat;
pub mod math;
pub mod moments;
pub mod rbf;
pub mod rng;
pub mod select;
pub mod squash;
pub mod trig;

pub use error::GaussError;
pub use moments::{Jacobians, Moments};
pub use nalgebra::{DMatrix, DVector};
