//! PILCO's long-term prediction and policy objective: one contract (block moments with
//! Jacobians) chained by a propagate step over the horizon.

mod chain;
pub mod joint;
pub mod layout;
pub mod limits;
pub mod models;
pub mod propagate;
mod served;
pub mod synthetic;
pub mod value;
pub mod wide;

pub use layout::{Augmented, Layout};
pub use limits::{Penalty, StateLimit};
pub use models::{CostModel, Dynamics, DynamicsModel, NativeRbf, NativeSaturating, PolicyModel};
pub use propagate::{PolicyMismatch, Record, Step, StepJac, propagate};
pub use value::{Options, Prediction, Threads, value, value_risk, value_risk_with, value_with};
