//! The learning loop end to end, for any plant: configuration, episodes, the run folder, the
//! summary and the figures. What depends on the plant comes from what it declares (its task,
//! limits and linear model); nothing here calls `scenario`.

mod bang_bang;
pub mod config;
mod constrained;
pub mod episode;
pub mod episode_check;
pub mod figures;
pub mod limits;
mod model_check;
mod open;
mod optimise;
pub mod prior;
mod progress;
pub mod reference;
pub mod reset_limit;
pub mod run;
pub mod runfolder;
mod search;
pub mod shield;
pub mod stabilizer;
mod start_split;
pub mod summary;
pub mod transfer;
mod twin;
mod warmup;

pub use config::StudyConfig;
pub use run::{PluginPaths, Study};
