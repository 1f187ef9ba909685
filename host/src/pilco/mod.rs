//! PILCO's long-term prediction and policy objective: one contract (block moments with
//! Jacobians) chained by a propagate step over the horizon.

pub mod joint;
pub mod models;
pub mod propagate;
pub mod synthetic;
pub mod value;

pub use models::{CostModel, Dynamics, NativeRbf, NativeSaturating, PolicyModel};
pub use propagate::{Step, StepJac, propagate};
pub use value::{Prediction, value};
