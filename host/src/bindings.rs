//! The one place the host's WIT bindings are generated.
wasmtime::component::bindgen!({
    path: "../wit",
    world: "host",
});
