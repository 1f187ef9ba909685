//! The seed study end to end: configuration, the learning loop, the run folder, the summary,
//! the time optimum it is compared with, and the figures.

pub mod config;
pub mod episode;
pub mod figures;
pub mod learn;
pub mod optimum;
pub mod profile;
pub mod runfolder;
pub mod stabilizer;
pub mod summary;

pub use config::StudyConfig;
pub use learn::{PluginPaths, Study};
