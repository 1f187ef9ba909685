//! Loading a component file, detecting its role, and one sandboxed instance of it (a
//! [`Slot`]) with guarded calls: deadline and memory cap reset before each call, traps turned
//! into [`CallError`]s, and a fresh instance made on the next call after a trap (a trapped
//! instance cannot be entered again).

use super::error::{CallError, Cause, LoadError, Role};
use super::runtime::{HostState, Runtime, Sandbox, sha256_hex};
use crate::bindings::{cost, plant, policy, profile, types::PluginError as WitError};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use wasmtime::Store;
use wasmtime::component::{Component, Instance, InstancePre};

/// A component file, compiled and linked, with the roles it exports.
pub struct PluginFile {
    pub path: PathBuf,
    /// File stem, used to name the plugin in messages.
    pub name: String,
    /// Hex SHA-256 of the file.
    pub hash: String,
    pub roles: Vec<Role>,
    pub pre: InstancePre<HostState>,
    pub component: Component,
}

impl Runtime {
    /// Read, compile (cached) and link a component, and find which roles it exports.
    pub fn load(&self, path: &Path) -> Result<Arc<PluginFile>, LoadError> {
        let bytes = std::fs::read(path).map_err(|source| LoadError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        if bytes.len() < 8 || &bytes[0..4] != b"\0asm" {
            return Err(LoadError::NotAComponent {
                path: path.to_path_buf(),
                detail: "the file does not start with the wasm magic number".into(),
            });
        }
        if bytes[4..8] == [1, 0, 0, 0] {
            return Err(LoadError::NotAComponent {
                path: path.to_path_buf(),
                detail: "it is a core wasm module; build the plugin for wasm32-wasip2 to get a component".into(),
            });
        }
        let hash = sha256_hex(&bytes);
        let component = self.compile(path, &bytes, &hash)?;
        let ty = component.component_type();
        let exports: Vec<String> = ty
            .exports(self.engine())
            .map(|(n, _)| n.to_string())
            .collect();
        let mut roles = Vec::new();
        for r in Role::ALL {
            if exports.iter().any(|e| *e == r.export_name()) {
                roles.push(r);
            }
        }
        if roles.is_empty() {
            let prefix = format!("{}/", crate::bindings::PACKAGE);
            if let Some(other) = exports.iter().find(|e| e.starts_with(&prefix)) {
                return Err(LoadError::WrongVersion {
                    path: path.to_path_buf(),
                    found: other.clone(),
                    host: crate::bindings::VERSION.into(),
                });
            }
            return Err(LoadError::NoRole {
                path: path.to_path_buf(),
                expected: Role::ALL
                    .iter()
                    .map(|r| r.export_name())
                    .collect::<Vec<_>>()
                    .join(", "),
                found: if exports.is_empty() {
                    "nothing".into()
                } else {
                    exports.join(", ")
                },
            });
        }
        let pre = self
            .linker()
            .instantiate_pre(&component)
            .map_err(|e| LoadError::Link {
                path: path.to_path_buf(),
                detail: format!("{e:#}"),
            })?;
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "plugin".into());
        Ok(Arc::new(PluginFile {
            path: path.to_path_buf(),
            name,
            hash,
            roles,
            pre,
            component,
        }))
    }
}

impl PluginFile {
    /// Check that this file exports `role`; the error names what it is instead.
    pub fn expect_role(&self, role: Role) -> Result<(), LoadError> {
        if self.roles.contains(&role) {
            return Ok(());
        }
        Err(LoadError::WrongRole {
            path: self.path.clone(),
            found: self
                .roles
                .iter()
                .map(|r| r.to_string())
                .collect::<Vec<_>>()
                .join("+"),
            export: self
                .roles
                .iter()
                .map(|r| r.export_name())
                .collect::<Vec<_>>()
                .join(", "),
            wanted: role,
        })
    }
}

/// A role's generated guest bindings.
pub trait RoleGuest: Sized {
    const ROLE: Role;
    type Indices: Clone;
    fn indices(pre: &InstancePre<HostState>) -> wasmtime::Result<Self::Indices>;
    fn load(
        ix: &Self::Indices,
        store: &mut Store<HostState>,
        inst: &Instance,
    ) -> wasmtime::Result<Self>;
}

macro_rules! role_guest {
    ($m:ident, $role:expr) => {
        impl RoleGuest for $m::Guest {
            const ROLE: Role = $role;
            type Indices = $m::GuestIndices;
            fn indices(pre: &InstancePre<HostState>) -> wasmtime::Result<Self::Indices> {
                $m::GuestIndices::new(pre)
            }
            fn load(
                ix: &Self::Indices,
                store: &mut Store<HostState>,
                inst: &Instance,
            ) -> wasmtime::Result<Self> {
                ix.load(store, inst)
            }
        }
    };
}
role_guest!(plant, Role::Plant);
role_guest!(policy, Role::Policy);
role_guest!(cost, Role::Cost);
role_guest!(profile, Role::Profile);

/// One sandboxed instance of a plugin in one role.
pub struct Slot<G: RoleGuest> {
    runtime: Arc<Runtime>,
    pub file: Arc<PluginFile>,
    pub sandbox: Sandbox,
    ix: G::Indices,
    store: Store<HostState>,
    guest: G,
    poisoned: bool,
    replay: bool,
    /// Number of instances made so far (1 + re-instantiations after traps).
    pub instances: u64,
    /// Number of calls that trapped.
    pub traps: u64,
    /// Wall time spent inside calls of this plugin (s).
    pub call_seconds: f64,
    /// Number of calls made.
    pub calls: u64,
}

fn instantiate<G: RoleGuest>(
    runtime: &Runtime,
    file: &PluginFile,
    sandbox: &Sandbox,
    ix: &G::Indices,
) -> wasmtime::Result<(Store<HostState>, G)> {
    let mut store = runtime.store(sandbox);
    let inst = file.pre.instantiate(&mut store)?;
    let guest = G::load(ix, &mut store, &inst)?;
    Ok((store, guest))
}

impl<G: RoleGuest> Slot<G> {
    /// Instantiate `file` in role `G::ROLE` under `sandbox`.
    pub fn new(
        runtime: &Arc<Runtime>,
        file: &Arc<PluginFile>,
        sandbox: Sandbox,
    ) -> Result<Self, LoadError> {
        file.expect_role(G::ROLE)?;
        let bad = |e: wasmtime::Error| LoadError::BadSignature {
            path: file.path.clone(),
            export: G::ROLE.export_name(),
            detail: format!("{e:#}"),
        };
        let ix = G::indices(&file.pre).map_err(bad)?;
        let (store, guest) = instantiate::<G>(runtime, file, &sandbox, &ix).map_err(bad)?;
        Ok(Slot {
            runtime: runtime.clone(),
            file: file.clone(),
            sandbox,
            ix,
            store,
            guest,
            poisoned: false,
            replay: false,
            instances: 1,
            traps: 0,
            call_seconds: 0.0,
            calls: 0,
        })
    }

    /// The plugin's name.
    pub fn name(&self) -> &str {
        &self.file.name
    }

    /// An error of this plugin in `func`.
    pub fn error(&self, func: &'static str, cause: Cause) -> CallError {
        CallError {
            plugin: self.file.name.clone(),
            role: G::ROLE,
            func,
            cause,
            hint: None,
        }
    }

    /// True once after a re-instantiation: the role wrapper must replay its configuration.
    pub fn take_replay(&mut self) -> bool {
        std::mem::take(&mut self.replay)
    }

    /// Make a fresh instance if the last one trapped.
    pub fn recover(&mut self, func: &'static str) -> Result<(), CallError> {
        if !self.poisoned {
            return Ok(());
        }
        let (store, guest) = instantiate::<G>(&self.runtime, &self.file, &self.sandbox, &self.ix)
            .map_err(|e| {
            self.error(
                func,
                Cause::Instantiate {
                    detail: format!("{e:#}"),
                },
            )
        })?;
        self.store = store;
        self.guest = guest;
        self.poisoned = false;
        self.replay = true;
        self.instances += 1;
        Ok(())
    }

    /// Call `f` on the guest under the sandbox. Guest errors come back as [`Cause::Guest`];
    /// traps poison the instance (the next call makes a new one) and are classified.
    pub fn call<R>(
        &mut self,
        func: &'static str,
        f: impl FnOnce(&G, &mut Store<HostState>) -> wasmtime::Result<Result<R, WitError>>,
    ) -> Result<R, CallError> {
        self.recover(func)?;
        self.store.set_epoch_deadline(self.sandbox.deadline_ticks());
        self.store.data_mut().limiter.hit = false;
        let t0 = std::time::Instant::now();
        let result = f(&self.guest, &mut self.store);
        self.call_seconds += t0.elapsed().as_secs_f64();
        self.calls += 1;
        match result {
            Ok(Ok(r)) => Ok(r),
            Ok(Err(e)) => Err(self.error(func, Cause::Guest(e))),
            Err(err) => {
                self.poisoned = true;
                self.traps += 1;
                let cause = self.classify(err);
                Err(self.error(func, cause))
            }
        }
    }

    /// Like [`Slot::call`] for functions without an error result.
    pub fn call_plain<R>(
        &mut self,
        func: &'static str,
        f: impl FnOnce(&G, &mut Store<HostState>) -> wasmtime::Result<R>,
    ) -> Result<R, CallError> {
        self.call(func, |g, s| f(g, s).map(Ok))
    }

    fn classify(&self, err: wasmtime::Error) -> Cause {
        let state = self.store.data();
        if state.limiter.hit {
            return Cause::MemoryCap {
                cap_bytes: state.limiter.cap,
            };
        }
        let stderr = String::from_utf8_lossy(&state.stderr.contents()).into_owned();
        match err.downcast_ref::<wasmtime::Trap>() {
            Some(wasmtime::Trap::Interrupt) | Some(wasmtime::Trap::OutOfFuel) => Cause::Timeout {
                limit: self.sandbox.timeout,
            },
            Some(trap) => {
                if let Some(msg) = panic_message(&stderr) {
                    Cause::Panic { message: msg }
                } else if stderr.contains("memory allocation of") {
                    Cause::MemoryCap {
                        cap_bytes: state.limiter.cap,
                    }
                } else {
                    let tail: String = stderr
                        .lines()
                        .rev()
                        .take(5)
                        .collect::<Vec<_>>()
                        .into_iter()
                        .rev()
                        .collect::<Vec<_>>()
                        .join(" | ");
                    Cause::Trap {
                        detail: if tail.is_empty() {
                            trap.to_string()
                        } else {
                            format!("{trap} (stderr: {tail})")
                        },
                    }
                }
            }
            None => Cause::Trap {
                detail: format!("{err:#}"),
            },
        }
    }
}

/// The message of a Rust panic from a guest's stderr ("panicked at FILE:LINE:COL:\nMSG").
pub fn panic_message(stderr: &str) -> Option<String> {
    let at = stderr.find("panicked at ")?;
    let rest = &stderr[at + "panicked at ".len()..];
    let (location, msg) = match rest.find(":\n") {
        Some(i) => (&rest[..i], &rest[i + 2..]),
        None => (rest, ""),
    };
    let msg = msg.split("\nnote:").next().unwrap_or("").trim();
    Some(if msg.is_empty() {
        format!("at {}", location.trim())
    } else {
        format!("{msg} (at {})", location.trim())
    })
}
