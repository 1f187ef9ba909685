//! The GP dynamics model: training (marginal likelihood with pilco's curbs), the full and the
//! sparse (FITC) model, and the dense linear algebra behind them.

pub mod curb;
pub mod inducing;
pub mod likelihood;
pub mod linalg;
pub mod model;
pub mod train;

pub use model::{FitReport, GpConfig, Sourced, check_data, fit, fit_sourced};
pub use train::TrainConfig;
