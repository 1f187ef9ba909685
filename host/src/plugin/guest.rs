//! [`RoleGuest`]: what the one plugin wrapper ([`super::Plugin`]) and the instance
//! ([`super::instance::Slot`]) need of a role's generated bindings — its indices, loading,
//! `describe` and `configure` and the checks of its description. Each role file implements it
//! for its bindings, with [`role_glue`] for the parts every role writes alike.

use super::error::Role;
use super::runtime::HostState;
use crate::bindings::types::{PluginError as WitError, Setting, SettingSpec};
use std::future::Future;
use wasmtime::Store;
use wasmtime::component::{Instance, InstancePre};

/// A role's generated guest bindings and the shape of its `describe` / `configure`.
pub trait RoleGuest: Sized {
    const ROLE: Role;
    type Indices: Clone;
    /// The role's description record (`plant-info`, `policy-info`, ...).
    type Info: Clone;
    /// What `configure` takes besides the settings (the policy's and the cost's context; `()`
    /// for plants and profile transforms).
    type Context: Clone;

    fn indices(pre: &InstancePre<HostState>) -> wasmtime::Result<Self::Indices>;
    fn load(
        ix: &Self::Indices,
        store: &mut Store<HostState>,
        inst: &Instance,
    ) -> wasmtime::Result<Self>;
    fn describe(
        &self,
        store: &mut Store<HostState>,
    ) -> impl Future<Output = wasmtime::Result<Self::Info>>;
    fn configure(
        &self,
        store: &mut Store<HostState>,
        ctx: &Self::Context,
        settings: &[Setting],
    ) -> impl Future<Output = wasmtime::Result<Result<Self::Info, WitError>>>;
    /// The settings a description documents.
    fn settings(info: &Self::Info) -> &[SettingSpec];
    /// The description's name, version and description, with their field names.
    fn identity(info: &Self::Info) -> [(&'static str, &str); 3];
    /// What the checks parse out of a description and the wrapper keeps beside it (a plant's
    /// [`crate::plugin::task::Task`]; `()` for the other roles).
    type Parsed: Clone;
    /// Checks of a description on its own, and against the context it was configured for;
    /// returns what they parsed.
    fn check(info: &Self::Info, ctx: Option<&Self::Context>) -> Result<Self::Parsed, String>;
}

/// The parts of a [`RoleGuest`] implementation every role writes alike: `role_glue!(module,
/// Info)` inside the `impl`, for the bindings module `crate::bindings::module`.
macro_rules! role_glue {
    ($m:ident, $info:ty) => {
        fn indices(
            pre: &::wasmtime::component::InstancePre<crate::plugin::runtime::HostState>,
        ) -> ::wasmtime::Result<Self::Indices> {
            $m::GuestIndices::new(pre)
        }
        fn load(
            ix: &Self::Indices,
            store: &mut ::wasmtime::Store<crate::plugin::runtime::HostState>,
            inst: &::wasmtime::component::Instance,
        ) -> ::wasmtime::Result<Self> {
            ix.load(store, inst)
        }
        fn describe(
            &self,
            store: &mut ::wasmtime::Store<crate::plugin::runtime::HostState>,
        ) -> impl ::std::future::Future<Output = ::wasmtime::Result<$info>> {
            self.call_describe(store)
        }
        fn settings(info: &$info) -> &[crate::bindings::types::SettingSpec] {
            &info.settings
        }
        fn identity(info: &$info) -> [(&'static str, &str); 3] {
            [
                ("name", &info.name),
                ("version", &info.version),
                ("description", &info.description),
            ]
        }
    };
}
pub(crate) use role_glue;
