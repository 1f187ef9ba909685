//! The one place the host's WIT bindings are generated (world `host` in `wit/worlds.wit`,
//! which exports every role). The host loads each role's exports on their own through the
//! generated `GuestIndices`, so a component needs to export only its own role.

wasmtime::component::bindgen!({
    path: "../wit",
    world: "host",
    additional_derives: [PartialEq],
    // async calls: a host-side timer can then cut off a guest blocked in WASI (see `Slot::call`)
    exports: { default: async },
});

pub use exports::pilco::plugin::{cost, plant, policy, profile};
pub use pilco::plugin::{kernels, types};

/// WIT package version this host speaks.
pub const PACKAGE: &str = "pilco:plugin";
/// WIT package version this host speaks.
pub const VERSION: &str = "0.4.0";
