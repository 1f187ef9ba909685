//! The wasmtime embedding: loading components, the sandbox, and one typed wrapper per role
//! that checks every output against the contract.

pub mod cost;
pub mod error;
pub mod instance;
pub mod plant;
pub mod policy;
pub mod profile;
pub mod runtime;
pub mod validate;

pub use cost::CostPlugin;
pub use error::{CallError, Cause, LoadError, Role};
pub use instance::{PluginFile, Slot};
pub use plant::PlantPlugin;
pub use policy::PolicyPlugin;
pub use profile::ProfilePlugin;
pub use runtime::{Runtime, Sandbox, default_cache_dir};
