//! Emits the plugin folder and the pilco-host binary path as constants, so tests never spell
//! out `target/...` themselves.
use std::path::PathBuf;

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let root = manifest.parent().unwrap().to_path_buf();
    let target = match std::env::var_os("CARGO_TARGET_DIR") {
        Some(d) => {
            let d = PathBuf::from(d);
            if d.is_absolute() { d } else { root.join(d) }
        }
        None => root.join("target"),
    };
    let profile = std::env::var("PROFILE").unwrap();
    let out = PathBuf::from(std::env::var("OUT_DIR").unwrap()).join("paths.rs");
    std::fs::write(
        &out,
        format!(
            "/// Folder `cargo plugins` fills.\npub const PLUGIN_DIR: &str = {:?};\n/// The pilco-host binary of this profile.\npub const HOST_BIN: &str = {:?};\n/// The alphabot-daemon binary of this profile.\npub const DAEMON_BIN: &str = {:?};\n/// Cargo profile of this build.\npub const PROFILE: &str = {:?};\n/// Workspace root.\npub const ROOT: &str = {:?};\n",
            target.join("plugins").display().to_string(),
            target.join(&profile).join("pilco-host").display().to_string(),
            target.join(&profile).join("alphabot-daemon").display().to_string(),
            profile,
            root.display().to_string(),
        ),
    )
    .unwrap();
    println!("cargo:rerun-if-env-changed=CARGO_TARGET_DIR");
    println!("cargo:rerun-if-changed=build.rs");
}
