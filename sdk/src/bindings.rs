//! Guest bindings generated from `wit/`, one world per role. The shared `types` interface is
//! generated once (in the plant world) and reused by the others, so every role sees the same
//! Rust types.
#![allow(unsafe_code, missing_docs, clippy::all)]

/// Bindings of the `plant-plugin` world.
pub mod plant_world {
    wit_bindgen::generate!({
        path: "wit",
        world: "plant-plugin",
        pub_export_macro: true,
        export_macro_name: "__export_plant_world",
        default_bindings_module: "pilco_sdk::bindings::plant_world",
        runtime_path: "pilco_sdk::__private::wit_bindgen::rt",
        additional_derives: [PartialEq],
    });
}

/// Bindings of the `policy-plugin` world.
pub mod policy_world {
    wit_bindgen::generate!({
        path: "wit",
        world: "policy-plugin",
        pub_export_macro: true,
        export_macro_name: "__export_policy_world",
        // the host's kernels take the blocks' slices as they are (no copies)
        ownership: Borrowing { duplicate_if_necessary: false },
        default_bindings_module: "pilco_sdk::bindings::policy_world",
        runtime_path: "pilco_sdk::__private::wit_bindgen::rt",
        additional_derives: [PartialEq],
        with: { "pilco:plugin/types@0.4.0": crate::bindings::plant_world::pilco::plugin::types },
    });
}

/// Bindings of the `cost-plugin` world.
pub mod cost_world {
    wit_bindgen::generate!({
        path: "wit",
        world: "cost-plugin",
        pub_export_macro: true,
        export_macro_name: "__export_cost_world",
        default_bindings_module: "pilco_sdk::bindings::cost_world",
        runtime_path: "pilco_sdk::__private::wit_bindgen::rt",
        additional_derives: [PartialEq],
        with: { "pilco:plugin/types@0.4.0": crate::bindings::plant_world::pilco::plugin::types },
    });
}

/// Bindings of the `profile-plugin` world.
pub mod profile_world {
    wit_bindgen::generate!({
        path: "wit",
        world: "profile-plugin",
        pub_export_macro: true,
        export_macro_name: "__export_profile_world",
        default_bindings_module: "pilco_sdk::bindings::profile_world",
        runtime_path: "pilco_sdk::__private::wit_bindgen::rt",
        additional_derives: [PartialEq],
        with: { "pilco:plugin/types@0.4.0": crate::bindings::plant_world::pilco::plugin::types },
    });
}
