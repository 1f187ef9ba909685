//! Quasi-Newton optimisation: L-BFGS with a Moré–Thuente line search.

mod known;
pub mod lbfgs;
pub mod line_search;

pub use lbfgs::{Failed, LbfgsParams, Observer, Outcome, Stop, minimize, quiet};
