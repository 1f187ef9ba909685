//! Shared helpers of the conformance and end-to-end tests: where the plugins and the binary
//! are, one shared runtime, and the list of shipped plugins and fixtures.

use pilco_host::plugin::Runtime;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Arc, OnceLock};

pub mod car;

include!(concat!(env!("OUT_DIR"), "/paths.rs"));

/// Shipped plugins (one per role at least) and the SDK's third-party example.
pub const SHIPPED: [&str; 8] = [
    "double_integrator",
    "pendulum",
    "cart_pole",
    "mass_spring_damper",
    "rbf_policy",
    "saturating_cost",
    "trapezoid_rescaler",
    "first_order_lag",
];

/// Path of a built plugin; panics with the command to run if it has not been built.
pub fn plugin(name: &str) -> PathBuf {
    let p = Path::new(PLUGIN_DIR).join(format!("{name}.wasm"));
    assert!(
        p.exists(),
        "plugin {name} is not built at {}: run `cargo plugins` (or `cargo xtask test`)",
        p.display()
    );
    p
}

/// One runtime per test binary (compiling components is the slow part).
pub fn runtime() -> Arc<Runtime> {
    static RT: OnceLock<Arc<Runtime>> = OnceLock::new();
    RT.get_or_init(|| Arc::new(Runtime::new(None).expect("runtime")))
        .clone()
}

/// `cargo build` of one binary in this profile.
fn build_bin(package: &str, bin: &str) {
    let mut cmd = Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()));
    cmd.current_dir(ROOT)
        .args(["build", "-q", "-p", package, "--bin", bin]);
    if PROFILE == "release" {
        cmd.arg("--release");
    }
    let status = cmd
        .status()
        .unwrap_or_else(|e| panic!("running cargo build for {bin}: {e}"));
    assert!(status.success(), "building {bin} failed");
}

/// The pilco-host binary, (re)built once per test binary so it is never stale.
pub fn host_bin() -> PathBuf {
    static BUILT: OnceLock<()> = OnceLock::new();
    BUILT.get_or_init(|| build_bin("pilco-host", "pilco-host"));
    PathBuf::from(HOST_BIN)
}

/// The alphabot-daemon binary, (re)built once per test binary.
pub fn daemon_bin() -> PathBuf {
    static BUILT: OnceLock<()> = OnceLock::new();
    BUILT.get_or_init(|| build_bin("alphabot-daemon", "alphabot-daemon"));
    PathBuf::from(DAEMON_BIN)
}

/// Run the binary with `args`; returns (exit code, stdout, stderr).
pub fn run_host(args: &[&str]) -> (i32, String, String) {
    run_host_env(args, &[])
}

/// [`run_host`] with extra environment variables.
pub fn run_host_env(args: &[&str], env: &[(&str, &str)]) -> (i32, String, String) {
    let out = Command::new(host_bin())
        .args(args)
        .env("PILCO_CACHE_DIR", scratch_dir("cache"))
        .envs(env.iter().copied())
        .output()
        .expect("running pilco-host");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A per-test-binary scratch folder under the target dir.
pub fn scratch_dir(name: &str) -> PathBuf {
    let d = Path::new(PLUGIN_DIR)
        .parent()
        .unwrap()
        .join("test-scratch")
        .join(format!("{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}
