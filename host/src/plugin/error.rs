//! Errors from loading and calling plugins. A guest's own `plugin-error` ([`Cause::Guest`]) is
//! kept apart from everything the sandbox catches (traps, timeouts, the memory cap, invalid
//! outputs), and every error names the plugin, its role and the function.

use crate::bindings::types::PluginError as WitError;
use std::fmt;
use std::path::PathBuf;
use std::time::Duration;

/// The role a plugin plays; one WIT interface each.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    Plant,
    Policy,
    Cost,
    Profile,
}

impl Role {
    pub const ALL: [Role; 4] = [Role::Plant, Role::Policy, Role::Cost, Role::Profile];

    /// The WIT interface name, e.g. `plant`.
    pub fn interface(self) -> &'static str {
        match self {
            Role::Plant => "plant",
            Role::Policy => "policy",
            Role::Cost => "cost",
            Role::Profile => "profile",
        }
    }

    /// The fully qualified export name, e.g. `pilco:plugin/plant@0.3.0`.
    pub fn export_name(self) -> String {
        format!(
            "{}/{}@{}",
            crate::bindings::PACKAGE,
            self.interface(),
            crate::bindings::VERSION
        )
    }

    /// The world a plugin of this role is built against.
    pub fn world(self) -> String {
        format!("{}-plugin", self.interface())
    }
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.interface())
    }
}

/// Why a component could not be loaded as a plugin.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("cannot read plugin {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} is not a WebAssembly component: {detail}")]
    NotAComponent { path: PathBuf, detail: String },
    #[error(
        "{path} exports no pilco plugin interface (expected one of {expected}); it exports: {found}"
    )]
    NoRole {
        path: PathBuf,
        expected: String,
        found: String,
    },
    #[error("{path} was built against {found}, but this host speaks pilco:plugin@{host}")]
    WrongVersion {
        path: PathBuf,
        found: String,
        host: String,
    },
    #[error("{path} is a {found} plugin (exports {export}), but it was given as the {wanted}")]
    WrongRole {
        path: PathBuf,
        found: String,
        export: String,
        wanted: Role,
    },
    #[error("{path} exports `{export}` but its functions do not match the WIT contract: {detail}")]
    BadSignature {
        path: PathBuf,
        export: String,
        detail: String,
    },
    #[error("{path} imports something this host does not provide: {detail}")]
    Link { path: PathBuf, detail: String },
    #[error("{path} could not be instantiated: {detail}")]
    Instantiate { path: PathBuf, detail: String },
    #[error(
        "not enough resources to instantiate {path}: {detail} (the process may be under an address-space limit, `ulimit -v`; lower `memory-mib` or raise the limit)"
    )]
    Resource { path: PathBuf, detail: String },
    #[error("{path} is not a regular file ({kind}); give the path of a .wasm component")]
    NotAFile { path: PathBuf, kind: String },
    #[error("{path} is {size} bytes, more than the {max} bytes a plugin may have")]
    TooLarge { path: PathBuf, size: u64, max: u64 },
    #[error("{path} failed in `describe`: {source}")]
    Describe { path: PathBuf, source: CallError },
    #[error("{path}: {detail}")]
    BadDescription { path: PathBuf, detail: String },
}

/// True when an error text says the system refused memory or address space (mmap failures,
/// ENOMEM), as opposed to a fault of the plugin.
pub fn is_resource_failure(text: &str) -> bool {
    let t = text.to_ascii_lowercase();
    t.contains("mmap failed")
        || t.contains("failed to reserve")
        || t.contains("cannot allocate memory")
        || t.contains("out of memory")
        || t.contains("failed to allocate")
}

/// What went wrong in a call.
#[derive(Debug, Clone, PartialEq)]
pub enum Cause {
    /// The plugin returned its own error.
    Guest(WitError),
    /// The call ran past its time limit: busy (epoch deadline) or `blocked` in a host call
    /// (a clock wait, a socket) and cut off by the host's timer.
    Timeout { limit: Duration, blocked: bool },
    /// The guest's stack overflowed (deep recursion).
    StackOverflow { detail: String },
    /// The system refused memory or address space.
    Resource { detail: String },
    /// The plugin tried to grow its memory past the cap.
    MemoryCap { cap_bytes: usize },
    /// The guest panicked; the message is from its stderr.
    Panic { message: String },
    /// Any other trap.
    Trap { detail: String },
    /// The call returned, but its output breaks the contract (wrong length, NaN, ...).
    InvalidOutput { detail: String },
    /// A fresh instance could not be made after an earlier trap.
    Instantiate { detail: String },
}

/// An error from one plugin call.
#[derive(Debug, Clone, PartialEq)]
pub struct CallError {
    /// Plugin name: the name it declares (the component's file stem before it has described
    /// itself).
    pub plugin: String,
    /// The component's file name, when it differs from the declared name.
    pub file: Option<String>,
    pub role: Role,
    /// The WIT function that failed.
    pub func: &'static str,
    pub cause: Cause,
    /// Extra help for the reader (e.g. the settings the plugin knows).
    pub hint: Option<String>,
}

impl CallError {
    /// True for failures of the sandbox rather than the plugin's own error value.
    pub fn is_trap(&self) -> bool {
        !matches!(self.cause, Cause::Guest(_) | Cause::InvalidOutput { .. })
    }
}

/// Render a guest's error value for people.
pub fn describe_guest_error(e: &WitError) -> String {
    match e {
        WitError::UnknownSetting(k) => format!("unknown setting `{k}`"),
        WitError::InvalidSetting(p) => format!("invalid setting `{}`: {}", p.key, p.reason),
        WitError::WrongLength(p) => {
            format!("`{}` has length {}, expected {}", p.what, p.got, p.expected)
        }
        WitError::NonFinite(w) => format!("non-finite input: {w}"),
        WitError::BadState(w) => format!("called out of order: {w}"),
        WitError::Infeasible(i) => {
            format!(
                "infeasible: {} (limit `{}`: requested {}, bound {})",
                i.reason, i.limit, i.value, i.bound
            )
        }
        WitError::Io(w) => format!("I/O failure: {w}"),
        WitError::Other(w) => w.clone(),
    }
}

impl fmt::Display for CallError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.file {
            Some(file) => write!(
                f,
                "plugin `{}` ({}, {file}) failed in `{}`: ",
                self.plugin, self.role, self.func
            ),
            None => write!(
                f,
                "plugin `{}` ({}) failed in `{}`: ",
                self.plugin, self.role, self.func
            ),
        }?;
        match &self.cause {
            Cause::Guest(e) => write!(f, "{}", describe_guest_error(e)),
            Cause::Timeout { limit, blocked } => {
                let knob = if self.role == Role::Plant && self.func == "reset" {
                    "the plant's reset limit; set `[sandbox.plant] reset-timeout-ms`"
                } else {
                    "the sandbox's per-call limit; raise `timeout-ms` for this plugin"
                };
                write!(
                    f,
                    "timed out after {:.3} s{} ({knob})",
                    limit.as_secs_f64(),
                    if *blocked {
                        " while waiting in a host call (a sleep or a socket)"
                    } else {
                        ""
                    }
                )
            }
            Cause::StackOverflow { detail } => write!(f, "stack overflow: {detail}"),
            Cause::Resource { detail } => write!(
                f,
                "the system refused resources: {detail} (an address-space limit, `ulimit -v`?)"
            ),
            Cause::MemoryCap { cap_bytes } => write!(
                f,
                "exceeded the memory cap of {} MiB (raise `memory-mib` for this plugin)",
                cap_bytes / (1024 * 1024)
            ),
            Cause::Panic { message } => write!(f, "the plugin panicked: {message}"),
            Cause::Trap { detail } => write!(f, "trapped: {detail}"),
            Cause::InvalidOutput { detail } => write!(f, "returned invalid output: {detail}"),
            Cause::Instantiate { detail } => write!(f, "could not be re-instantiated: {detail}"),
        }?;
        if let Some(h) = &self.hint {
            write!(f, " ({h})")?;
        }
        Ok(())
    }
}

impl std::error::Error for CallError {}
