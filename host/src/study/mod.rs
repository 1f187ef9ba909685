//! The seed study end to end: configuration, the learning loop, the run folder, the summary,
//! the time optimum it is compared with, and the figures.

pub mod config;
pub mod episode;
pub mod figures;
pub mod learn;
mod open;
pub mod optimum;
pub mod profile;
pub mod runfolder;
mod search;
pub mod stabilizer;
pub mod summary;
pub mod transfer;

pub use config::StudyConfig;
pub use learn::{PluginPaths, Study};
