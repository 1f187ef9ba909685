//! Which components have passed `pilco-host conform` on this machine: an empty file
//! `conformed/<sha256>-<role>` in the cache folder per component and role that conformed. A
//! study that sees its policy search fail to lower J names `conform` when its policy or cost
//! has never passed it (a wrong-sign Jacobian looks exactly like that).

use crate::plugin::Role;
use std::path::PathBuf;

fn mark_path(hash: &str, role: Role) -> Option<PathBuf> {
    // a hash is hex: nothing else may name a file here
    if hash.is_empty() || !hash.chars().all(|c| c.is_ascii_hexdigit()) {
        return None;
    }
    crate::plugin::runtime::default_cache_dir().map(|d| {
        d.join("conformed")
            .join(format!("{hash}-{}", role.interface()))
    })
}

/// Record that the component with `hash` conformed in `role` (best effort).
pub fn mark(hash: &str, role: Role) {
    if let Some(p) = mark_path(hash, role) {
        if let Some(d) = p.parent() {
            let _ = std::fs::create_dir_all(d);
        }
        let _ = pilco_files::write_atomic(&p, b"");
    }
}

/// Whether the component with `hash` has conformed in `role` on this machine.
pub fn conformed(hash: &str, role: Role) -> bool {
    mark_path(hash, role).is_some_and(|p| p.is_file())
}
