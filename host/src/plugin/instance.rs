//! One sandboxed instance of a plugin (a [`Slot`]) with guarded calls: deadline and memory
//! cap reset before each call, traps and timeouts turned into [`CallError`]s, and a fresh
//! instance made on the next call after a trap (a trapped instance cannot be entered again).

use super::error::{CallError, Cause, LoadError};
use super::file::PluginFile;
use super::guest::RoleGuest;
use super::pipe::{MAX_MESSAGE, sanitize};
use super::runtime::{HostState, Runtime, Sandbox};
use crate::bindings::types::PluginError as WitError;
use std::sync::Arc;
use wasmtime::Store;

/// One sandboxed instance of a plugin in one role.
pub struct Slot<G: RoleGuest> {
    pub(crate) runtime: Arc<Runtime>,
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
    /// How errors name the plugin: its declared name once it has described itself (the file
    /// stem before), and the file when the two differ.
    label: (String, Option<String>),
}

fn instantiate<G: RoleGuest>(
    runtime: &Runtime,
    file: &PluginFile,
    sandbox: &Sandbox,
    ix: &G::Indices,
) -> wasmtime::Result<(Store<HostState>, G)> {
    let mut store = runtime.store(sandbox);
    let limit = sandbox.limit("instantiate");
    let inst = runtime
        .block_on(async {
            tokio::time::timeout(limit, file.pre.instantiate_async(&mut store)).await
        })
        .map_err(|_| {
            wasmtime::format_err!(
                "instantiation did not finish within {:.3} s",
                limit.as_secs_f64()
            )
        })??;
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
        let (store, guest) = instantiate::<G>(runtime, file, &sandbox, &ix).map_err(|e| {
            let detail = sanitize(&format!("{e:#}"), MAX_MESSAGE);
            if super::error::is_resource_failure(&detail) {
                LoadError::Resource {
                    path: file.path.clone(),
                    detail,
                }
            } else {
                LoadError::Instantiate {
                    path: file.path.clone(),
                    detail,
                }
            }
        })?;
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
            label: (file.name.clone(), None),
        })
    }

    /// Calls of the host's n² kernels by the current instance (`pilco:plugin/kernels`).
    pub fn kernel_calls(&self) -> u64 {
        self.store.data().kernel_calls
    }

    /// Calls of the host's RBF moments by the current instance (`rbf-moments`).
    pub fn rbf_calls(&self) -> u64 {
        self.store.data().rbf_calls
    }

    /// The plugin's name: the one it declares once it has described itself.
    pub fn name(&self) -> &str {
        &self.label.0
    }

    /// Name the plugin by its declared `name` from now on (the file named beside it when the
    /// file's stem differs).
    pub(crate) fn set_declared_name(&mut self, name: &str) {
        let name = sanitize(name, 120);
        if name.is_empty() {
            return;
        }
        let file = (name != self.file.name).then(|| {
            self.file
                .path
                .file_name()
                .map(|f| sanitize(&f.to_string_lossy(), 120))
                .unwrap_or_else(|| self.file.name.clone())
        });
        self.label = (name, file);
    }

    /// An error of this plugin in `func`.
    pub fn error(&self, func: &'static str, cause: Cause) -> CallError {
        CallError {
            plugin: self.label.0.clone(),
            file: self.label.1.clone(),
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

    /// Discard the instance: the next call makes a fresh one.
    pub fn poison(&mut self) {
        self.poisoned = true;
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
                    detail: sanitize(&format!("{e:#}"), MAX_MESSAGE),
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

    /// Call `f` on the guest under the sandbox: within the call's time limit whatever the guest
    /// does (busy guests are interrupted by the epoch deadline, guests blocked in a WASI wait by
    /// a host-side timer). Guest errors come back as [`Cause::Guest`]; traps and timeouts
    /// poison the instance (the next call makes a new one) and are classified.
    pub fn call<R>(
        &mut self,
        func: &'static str,
        f: impl AsyncFnOnce(&G, &mut Store<HostState>) -> wasmtime::Result<Result<R, WitError>>,
    ) -> Result<R, CallError> {
        self.recover(func)?;
        let limit = self.sandbox.limit(func);
        self.store
            .set_epoch_deadline(Sandbox::deadline_ticks(limit));
        self.store.data_mut().limiter.hit = false;
        let t0 = std::time::Instant::now();
        let runtime = self.runtime.clone();
        let (guest, store) = (&self.guest, &mut self.store);
        // the epoch deadline fires first for a busy guest (a trap, so the classification says
        // so); the timer one tick later catches a guest that waits in the host
        let result = runtime.block_on(async {
            tokio::time::timeout(limit + super::runtime::TICK, f(guest, store)).await
        });
        self.call_seconds += t0.elapsed().as_secs_f64();
        self.calls += 1;
        match result {
            Ok(Ok(Ok(r))) => Ok(r),
            Ok(Ok(Err(e))) => Err(self.error(func, Cause::Guest(sanitize_guest(e)))),
            Ok(Err(err)) => {
                self.poisoned = true;
                self.traps += 1;
                let cause = self.classify(err, limit);
                Err(self.error(func, cause))
            }
            Err(_elapsed) => {
                // the guest was blocked in a host call (sleep, socket): the call is dropped
                self.poisoned = true;
                self.traps += 1;
                Err(self.error(
                    func,
                    Cause::Timeout {
                        limit,
                        blocked: true,
                    },
                ))
            }
        }
    }

    /// Like [`Slot::call`] for functions without an error result.
    pub fn call_plain<R>(
        &mut self,
        func: &'static str,
        f: impl AsyncFnOnce(&G, &mut Store<HostState>) -> wasmtime::Result<R>,
    ) -> Result<R, CallError> {
        self.call(func, async |g, s| f(g, s).await.map(Ok))
    }

    /// The tail of the guest's stderr, sanitised, one line per ` | `, at most `lines` lines.
    fn stderr_tail(&self, lines: usize) -> String {
        let (text, _) = self.store.data().stderr.tail();
        let text = sanitize(&text, 64 * 1024);
        let mut last: Vec<&str> = text.lines().rev().take(lines).collect();
        last.reverse();
        sanitize(&last.join(" | "), MAX_MESSAGE)
    }

    fn classify(&self, err: wasmtime::Error, limit: std::time::Duration) -> Cause {
        let state = self.store.data();
        if state.limiter.hit {
            return Cause::MemoryCap {
                cap_bytes: state.limiter.cap,
            };
        }
        let (stderr, _) = state.stderr.tail();
        let depth = err.downcast_ref::<wasmtime::WasmBacktrace>().map(recursion);
        match err.downcast_ref::<wasmtime::Trap>() {
            Some(wasmtime::Trap::Interrupt) | Some(wasmtime::Trap::OutOfFuel) => Cause::Timeout {
                limit,
                blocked: false,
            },
            Some(wasmtime::Trap::StackOverflow) => Cause::StackOverflow {
                detail: depth
                    .flatten()
                    .unwrap_or_else(|| "the call stack is exhausted".into()),
            },
            Some(trap) => {
                if let Some(msg) = panic_message(&stderr) {
                    Cause::Panic {
                        message: sanitize(&msg, MAX_MESSAGE),
                    }
                } else if stderr.contains("memory allocation of") {
                    Cause::MemoryCap {
                        cap_bytes: state.limiter.cap,
                    }
                } else if let (wasmtime::Trap::MemoryOutOfBounds, Some(Some(deep))) = (trap, &depth)
                {
                    // Rust guests keep their stack in linear memory: running off its end is an
                    // out-of-bounds access, deep in a recursion
                    Cause::StackOverflow {
                        detail: format!("{deep} (reported by wasm as {trap})"),
                    }
                } else {
                    let tail = self.stderr_tail(5);
                    Cause::Trap {
                        detail: if tail.is_empty() {
                            trap.to_string()
                        } else {
                            format!("{trap} (stderr: {tail})")
                        },
                    }
                }
            }
            None => {
                let text = sanitize(&format!("{err:#}"), MAX_MESSAGE);
                if super::error::is_resource_failure(&text) {
                    Cause::Resource { detail: text }
                } else {
                    Cause::Trap { detail: text }
                }
            }
        }
    }
}

/// A deep recursion in a trap's backtrace: "recursion N frames deep in `f`" when the stack holds
/// at least 1000 frames, most of them of one function.
fn recursion(bt: &wasmtime::WasmBacktrace) -> Option<String> {
    let frames = bt.frames();
    if frames.len() < 1000 {
        return None;
    }
    let mut counts: std::collections::HashMap<u32, usize> = std::collections::HashMap::new();
    for f in frames {
        *counts.entry(f.func_index()).or_default() += 1;
    }
    let (&top, &n) = counts.iter().max_by_key(|(_, n)| **n)?;
    let name = frames
        .iter()
        .find(|f| f.func_index() == top)
        .and_then(|f| f.func_name().map(|s| s.to_string()))
        .unwrap_or_else(|| format!("function #{top}"));
    Some(format!(
        "recursion {}{} frames deep ({n} in `{}`)",
        if frames.len() >= super::runtime::BACKTRACE_FRAMES {
            "at least "
        } else {
            ""
        },
        frames.len(),
        sanitize(&name, 200)
    ))
}

/// A guest's error value with its text made safe to print (no terminal control characters,
/// at most [`MAX_MESSAGE`] bytes).
fn sanitize_guest(e: WitError) -> WitError {
    let s = |t: String| sanitize(&t, MAX_MESSAGE);
    match e {
        WitError::UnknownSetting(k) => WitError::UnknownSetting(s(k)),
        WitError::InvalidSetting(mut p) => {
            p.key = s(p.key);
            p.reason = s(p.reason);
            WitError::InvalidSetting(p)
        }
        WitError::WrongLength(mut p) => {
            p.what = s(p.what);
            WitError::WrongLength(p)
        }
        WitError::NonFinite(w) => WitError::NonFinite(s(w)),
        WitError::BadState(w) => WitError::BadState(s(w)),
        WitError::Infeasible(mut i) => {
            i.reason = s(i.reason);
            i.limit = s(i.limit);
            WitError::Infeasible(i)
        }
        WitError::Io(w) => WitError::Io(s(w)),
        WitError::Other(w) => WitError::Other(s(w)),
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
