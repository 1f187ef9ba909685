//! The wasmtime embedding: loading components, the sandbox, one generic plugin wrapper, and per
//! role the calls and the checks of every output against the contract.

pub mod address_space;
pub mod cost;
pub mod declared;
pub mod error;
pub mod file;
pub mod guest;
pub mod instance;
pub mod kernels;
pub mod models;
pub mod pipe;
pub mod plant;
pub mod policy;
pub mod profile;
pub mod role;
pub mod runtime;
pub mod task;
pub mod validate;

pub use cost::CostPlugin;
pub use error::{CallError, Cause, LoadError, Role};
pub use file::PluginFile;
pub use guest::RoleGuest;
pub use instance::Slot;
pub use plant::PlantPlugin;
pub use policy::PolicyPlugin;
pub use profile::ProfilePlugin;
pub use role::Plugin;
pub use runtime::{Runtime, Sandbox, default_cache_dir};
