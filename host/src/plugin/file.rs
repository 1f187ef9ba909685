//! Loading a component file: checks that it is a regular file of bounded size holding a
//! component (not a core module), compiles it (cached), links it, and finds the roles it exports.

use super::error::{LoadError, Role};
use super::runtime::{HostState, Runtime, sha256_hex};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use wasmtime::component::{Component, InstancePre};

/// Largest component file the host reads (bytes).
pub const MAX_FILE: u64 = 256 << 20;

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
        let read_err = |source| LoadError::Read {
            path: path.to_path_buf(),
            source,
        };
        // a FIFO, a device or a folder would block or make no sense: only regular files
        let meta = std::fs::metadata(path).map_err(read_err)?;
        if !meta.is_file() {
            let ft = meta.file_type();
            use std::os::unix::fs::FileTypeExt;
            let kind = if ft.is_dir() {
                "a folder"
            } else if ft.is_fifo() {
                "a FIFO"
            } else if ft.is_socket() {
                "a socket"
            } else if ft.is_block_device() || ft.is_char_device() {
                "a device"
            } else {
                "not a regular file"
            };
            return Err(LoadError::NotAFile {
                path: path.to_path_buf(),
                kind: kind.into(),
            });
        }
        if meta.len() > MAX_FILE {
            return Err(LoadError::TooLarge {
                path: path.to_path_buf(),
                size: meta.len(),
                max: MAX_FILE,
            });
        }
        let bytes = std::fs::read(path).map_err(read_err)?;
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
