//! The one place the sandbox is set: the wasmtime engine (epoch interruption for busy guests,
//! async calls so that a guest blocked in WASI — a clock wait, a silent socket — is cut off by
//! a host-side timer), the WASI context (no capability unless granted), the memory cap, the
//! captured output, and the compiled-component cache (in memory, and optionally on disk).

use super::error::LoadError;
use super::pipe::TailPipe;
use anyhow::{Context, Result};
use sha2::{Digest, Sha256};
use std::collections::HashMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use wasmtime::component::{Component, Linker, ResourceTable};
use wasmtime::{Config, Engine, ResourceLimiter, Store};
use wasmtime_wasi::sockets::SocketAddrUse;
use wasmtime_wasi::{WasiCtx, WasiCtxBuilder, WasiCtxView, WasiView};

/// Interval of the epoch ticker; deadlines are whole ticks.
pub const TICK: Duration = Duration::from_millis(5);
/// Frames kept in a trap's backtrace.
pub const BACKTRACE_FRAMES: usize = 5000;
/// Longest per-call limit the host accepts (an hour).
pub const MAX_TIMEOUT: Duration = Duration::from_secs(3600);
/// Smallest and largest memory cap the host accepts (bytes).
pub const MIN_MEMORY: usize = 16 << 20;
pub const MAX_MEMORY: usize = 4 << 30;

/// Per-plugin sandbox limits and grants (from the run configuration's `[sandbox.<role>]`).
#[derive(Clone, Debug, PartialEq)]
pub struct Sandbox {
    /// Wall-clock limit of one call.
    pub timeout: Duration,
    /// Per-function limits that replace `timeout` (e.g. `reset` of a car that drives back to
    /// its start), by WIT function name.
    pub call_limits: Vec<(String, Duration)>,
    /// Cap on the guest's linear memory, bytes.
    pub memory_bytes: usize,
    /// TCP addresses the guest may connect to; empty = no network at all.
    pub network: Vec<SocketAddr>,
    /// Pass the guest's stderr through to ours (for plugin authors debugging).
    pub inherit_stderr: bool,
    /// Serve the host's native kernels (`pilco:plugin/kernels`); off, the plugin computes them
    /// in the sandbox (the same bits, slower).
    pub host_kernels: bool,
}

impl Default for Sandbox {
    fn default() -> Self {
        Sandbox {
            timeout: Duration::from_secs(10),
            call_limits: Vec::new(),
            memory_bytes: 512 * 1024 * 1024,
            network: Vec::new(),
            inherit_stderr: false,
            host_kernels: true,
        }
    }
}

impl Sandbox {
    /// The wall-clock limit of a call of `func`.
    pub fn limit(&self, func: &str) -> Duration {
        self.call_limits
            .iter()
            .find(|(f, _)| f == func)
            .map(|(_, d)| *d)
            .unwrap_or(self.timeout)
    }

    /// Set (or replace) the limit of `func`.
    pub fn set_limit(&mut self, func: &str, limit: Duration) {
        self.call_limits.retain(|(f, _)| f != func);
        self.call_limits.push((func.to_string(), limit));
    }

    /// A sandbox with a per-call limit of `timeout_ms` and a memory cap of `memory_mib`, both
    /// checked against the host's ranges; `prefix` names the settings in errors (e.g.
    /// `sandbox.plant.` or `--`).
    pub fn with_limits(prefix: &str, timeout_ms: u64, memory_mib: u64) -> Result<Self, String> {
        let timeout = check_timeout(&format!("{prefix}timeout-ms"), timeout_ms)?;
        let (lo, hi) = ((MIN_MEMORY >> 20) as u64, (MAX_MEMORY >> 20) as u64);
        if !(lo..=hi).contains(&memory_mib) {
            return Err(format!(
                "{prefix}memory-mib must be in {lo}..={hi}, got {memory_mib}"
            ));
        }
        Ok(Sandbox {
            timeout,
            memory_bytes: (memory_mib as usize) << 20,
            ..Sandbox::default()
        })
    }

    /// Epoch ticks for a deadline of `limit`.
    pub fn deadline_ticks(limit: Duration) -> u64 {
        (limit.as_nanos() / TICK.as_nanos()).max(1) as u64 + 1
    }
}

/// A time limit in milliseconds, checked to lie in 1 ..= [`MAX_TIMEOUT`]; `what` names it.
pub fn check_timeout(what: &str, ms: u64) -> Result<Duration, String> {
    let max = MAX_TIMEOUT.as_millis() as u64;
    if !(1..=max).contains(&ms) {
        return Err(format!("{what} must be in 1..={max} (ms), got {ms}"));
    }
    Ok(Duration::from_millis(ms))
}

/// Memory cap enforcement; remembers that the cap was hit so the error can say so.
pub struct Limiter {
    pub cap: usize,
    pub hit: bool,
}

impl ResourceLimiter for Limiter {
    fn memory_growing(
        &mut self,
        _current: usize,
        desired: usize,
        _max: Option<usize>,
    ) -> wasmtime::Result<bool> {
        if desired > self.cap {
            self.hit = true;
            return Err(wasmtime::format_err!(
                "memory cap of {} bytes reached (wanted {desired})",
                self.cap
            ));
        }
        Ok(true)
    }
    fn table_growing(
        &mut self,
        _current: usize,
        desired: usize,
        _max: Option<usize>,
    ) -> wasmtime::Result<bool> {
        Ok(desired <= 1 << 20)
    }
}

/// What a store carries for one plugin instance.
pub struct HostState {
    wasi: WasiCtx,
    table: ResourceTable,
    pub limiter: Limiter,
    pub stdout: TailPipe,
    pub stderr: TailPipe,
    /// Calls of the host's n² kernels (`pilco:plugin/kernels` `pair-kernels`) made by this
    /// instance.
    pub kernel_calls: u64,
    /// Calls of the host's RBF moments (`rbf-moments`) made by this instance.
    pub rbf_calls: u64,
    /// Whether the host's kernels serve this instance ([`Sandbox::host_kernels`]).
    pub host_kernels: bool,
}

impl WasiView for HostState {
    fn ctx(&mut self) -> WasiCtxView<'_> {
        WasiCtxView {
            ctx: &mut self.wasi,
            table: &mut self.table,
        }
    }
}

/// Engine, linker, epoch ticker, the executor of calls and the compile cache, shared by every
/// plugin of a run.
pub struct Runtime {
    engine: Engine,
    executor: tokio::runtime::Runtime,
    linker: Linker<HostState>,
    memory_cache: Mutex<HashMap<String, Component>>,
    disk_cache: Option<PathBuf>,
    stop_ticker: Arc<AtomicBool>,
}

impl Drop for Runtime {
    fn drop(&mut self) {
        self.stop_ticker.store(true, Ordering::Relaxed);
    }
}

/// The default on-disk cache folder: `$PILCO_CACHE_DIR`, else `$XDG_CACHE_HOME/pilco-host`,
/// else `~/.cache/pilco-host`.
pub fn default_cache_dir() -> Option<PathBuf> {
    if let Some(d) = std::env::var_os("PILCO_CACHE_DIR") {
        return Some(PathBuf::from(d));
    }
    if let Some(d) = std::env::var_os("XDG_CACHE_HOME") {
        return Some(PathBuf::from(d).join("pilco-host"));
    }
    std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache").join("pilco-host"))
}

/// Hex SHA-256 of some bytes.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

impl Runtime {
    /// A runtime; `disk_cache` is where compiled components are kept between runs (None: in
    /// memory only).
    pub fn new(disk_cache: Option<PathBuf>) -> Result<Self> {
        let mut cfg = Config::new();
        cfg.epoch_interruption(true);
        cfg.wasm_component_model(true);
        cfg.cranelift_opt_level(wasmtime::OptLevel::Speed);
        // developer profiling (the `perfmap` feature): see host/Cargo.toml
        #[cfg(feature = "perfmap")]
        if let Some(v) = std::env::var_os("PILCO_PERFMAP") {
            cfg.profiler(if v == "jitdump" {
                wasmtime::ProfilingStrategy::JitDump
            } else {
                wasmtime::ProfilingStrategy::PerfMap
            });
        }
        // deep enough to recognise a runaway recursion (frame-pointer walks are cheap)
        cfg.wasm_backtrace_max_frames(std::num::NonZeroUsize::new(BACKTRACE_FRAMES));
        super::address_space::check().map_err(anyhow::Error::msg)?;
        if let Some(limit) = super::address_space::limit()
            && limit < 64 << 30
        {
            // Under an address-space limit (`ulimit -v`) the default reservation of 4 GiB + guard
            // per linear memory cannot be had: reserve what the largest memory cap needs and
            // let memories move when they grow (explicit bounds checks).
            cfg.memory_reservation(MAX_MEMORY.min(limit as usize / 16) as u64);
            cfg.memory_guard_size(0);
            cfg.memory_reservation_for_growth(16 << 20);
            cfg.memory_may_move(true);
        }
        let engine = Engine::new(&cfg)
            .map_err(|e| anyhow::anyhow!("creating the wasmtime engine: {e:#}"))?;
        let mut linker = Linker::new(&engine);
        wasmtime_wasi::p2::add_to_linker_async(&mut linker)
            .map_err(|e| anyhow::anyhow!("linking WASI: {e:#}"))?;
        crate::bindings::kernels::add_to_linker::<HostState, wasmtime::component::HasSelf<HostState>>(
            &mut linker,
            |s| s,
        )
        .map_err(|e| anyhow::anyhow!("linking the host's kernels: {e:#}"))?;
        let executor = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .context("starting the plugin call executor")?;
        let stop_ticker = Arc::new(AtomicBool::new(false));
        {
            let (engine, stop) = (engine.clone(), stop_ticker.clone());
            std::thread::Builder::new()
                .name("pilco-epoch".into())
                .spawn(move || {
                    while !stop.load(Ordering::Relaxed) {
                        std::thread::sleep(TICK);
                        engine.increment_epoch();
                    }
                })
                .context("starting the epoch ticker")?;
        }
        Ok(Runtime {
            engine,
            executor,
            linker,
            memory_cache: Mutex::new(HashMap::new()),
            disk_cache,
            stop_ticker,
        })
    }

    pub fn engine(&self) -> &Engine {
        &self.engine
    }

    pub fn linker(&self) -> &Linker<HostState> {
        &self.linker
    }

    /// Drive a call's future to completion (plugin calls are async so that a host-side timer
    /// can cut off a guest blocked in WASI).
    pub fn block_on<F: std::future::Future>(&self, f: F) -> F::Output {
        self.executor.block_on(f)
    }

    fn cache_file(&self, hash: &str) -> Option<PathBuf> {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        self.engine.precompile_compatibility_hash().hash(&mut h);
        self.disk_cache
            .as_ref()
            .map(|d| d.join(format!("{hash}-{:016x}.cwasm", h.finish())))
    }

    /// Compile (or fetch from the caches) the component in `bytes`, whose SHA-256 is `hash`.
    pub fn compile(&self, path: &Path, bytes: &[u8], hash: &str) -> Result<Component, LoadError> {
        if let Some(c) = self.memory_cache.lock().expect("cache lock").get(hash) {
            return Ok(c.clone());
        }
        let file = self.cache_file(hash);
        if let Some(f) = file.as_ref().filter(|f| f.exists()) {
            // SAFETY: the file was written by `Component::serialize` of this very engine
            // configuration (the name carries the wasm hash and the engine's compatibility hash)
            // into the user's own cache folder; wasmtime additionally checks the header.
            #[allow(unsafe_code)]
            if let Ok(c) = unsafe { Component::deserialize_file(&self.engine, f) } {
                self.memory_cache
                    .lock()
                    .expect("cache lock")
                    .insert(hash.to_string(), c.clone());
                return Ok(c);
            }
        }
        let c = Component::new(&self.engine, bytes).map_err(|e| LoadError::NotAComponent {
            path: path.to_path_buf(),
            detail: format!("{e:#}"),
        })?;
        if let Some(f) = file
            && let Ok(data) = c.serialize()
        {
            // Best effort: a cache that cannot be written only costs compile time.
            let _ = write_atomic(&f, &data);
        }
        self.memory_cache
            .lock()
            .expect("cache lock")
            .insert(hash.to_string(), c.clone());
        Ok(c)
    }

    /// A fresh store for one plugin instance under `sandbox`.
    pub fn store(&self, sandbox: &Sandbox) -> Store<HostState> {
        let stdout = TailPipe::new();
        let stderr = TailPipe::new();
        let mut b = WasiCtxBuilder::new();
        b.stdout(stdout.clone());
        if sandbox.inherit_stderr {
            b.inherit_stderr();
        } else {
            b.stderr(stderr.clone());
        }
        if !sandbox.network.is_empty() {
            let allowed = sandbox.network.clone();
            b.allow_tcp(true);
            b.allow_udp(false);
            b.allow_ip_name_lookup(false);
            b.socket_addr_check(move |addr, use_| {
                let ok = match use_ {
                    // std's TcpStream binds 0.0.0.0:0 (or [::]:0) before connecting.
                    SocketAddrUse::TcpBind => addr.port() == 0 && addr.ip().is_unspecified(),
                    SocketAddrUse::TcpConnect => allowed.contains(&addr),
                    _ => false,
                };
                Box::pin(async move { ok })
            });
        }
        let state = HostState {
            wasi: b.build(),
            table: ResourceTable::new(),
            limiter: Limiter {
                cap: sandbox.memory_bytes,
                hit: false,
            },
            stdout,
            stderr,
            kernel_calls: 0,
            rbf_calls: 0,
            host_kernels: sandbox.host_kernels,
        };
        let mut store = Store::new(&self.engine, state);
        store.limiter(|s| &mut s.limiter);
        store.epoch_deadline_trap();
        store.set_epoch_deadline(Sandbox::deadline_ticks(sandbox.timeout));
        store
    }
}

fn write_atomic(path: &Path, data: &[u8]) -> std::io::Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    // compiled code the host loads again: only its owner may change it
    pilco_files::write_atomic_private(path, data).map_err(std::io::Error::other)
}
