//! PILCO's long-term prediction and policy objective: one contract (block moments with
//! Jacobians) chained by a propagate step over the horizon.

mod chain;
pub mod cost_at;
pub mod joint;
pub mod layout;
pub mod limits;
pub mod models;
pub mod objective;
pub mod propagate;
mod schedule;
pub mod start;
pub mod synthetic;
pub mod wide;

pub use layout::{Augmented, Layout};
pub use limits::{Penalty, StateLimit};
pub use models::{CostModel, Dynamics, DynamicsModel, NativeRbf, NativeSaturating, PolicyModel};
pub use objective::{Objective, Options, Prediction, value};
pub use propagate::{PolicyMismatch, Record, Step, StepJac, propagate};
pub use schedule::Threads;
