//! Shared helpers of the conformance and end-to-end tests: where the plugins and the binary
//! are, one shared runtime, and the list of shipped plugins and fixtures.

use pilco_host::plugin::Runtime;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Arc, OnceLock};

pub mod car;

include!(concat!(env!("OUT_DIR"), "/paths.rs"));

/// Shipped plugins (one per role at least) and the SDK's third-party example.
pub const SHIPPED: [&str; 10] = [
    "double_integrator",
    "pendulum",
    "cart_pole",
    "mass_spring_damper",
    "double_pendulum",
    "cart_double_pendulum",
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

/// A policy context for the double integrator's task (target x = 5, controls in [-4, 4], a
/// narrow start at the origin), for tests and benches that bind a policy without a plant.
pub fn policy_context() -> pilco_host::bindings::policy::PolicyContext {
    pilco_host::plugin::task::Task::plain(vec![5.0, 0.0], vec![0.1, 0.3], 1).plain_policy_context(
        vec![-4.0],
        vec![4.0],
        pilco_host::bindings::types::Gaussian {
            mean: vec![0.0, 0.0],
            cov: vec![1e-4, 0.0, 0.0, 1e-4],
        },
    )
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

/// The newest modification time of the files under `paths` (folders walked).
fn newest(paths: &[PathBuf]) -> Option<std::time::SystemTime> {
    let mut best = None;
    let mut stack: Vec<PathBuf> = paths.to_vec();
    while let Some(p) = stack.pop() {
        let Ok(meta) = std::fs::metadata(&p) else {
            continue;
        };
        if meta.is_dir() {
            if let Ok(rd) = std::fs::read_dir(&p) {
                stack.extend(rd.flatten().map(|e| e.path()));
            }
        } else if let Ok(t) = meta.modified() {
            best = best.max(Some(t));
        }
    }
    best
}

/// Whether `exe` exists and is newer than every file it is built from (`crates`: folders under
/// the workspace root, with the workspace manifest, lock file and cargo config).
fn fresh(exe: &str, crates: &[&str]) -> bool {
    fresh_in(Path::new(ROOT), Path::new(exe), crates)
}

fn fresh_in(root: &Path, exe: &Path, crates: &[&str]) -> bool {
    let Ok(built) = std::fs::metadata(exe).and_then(|m| m.modified()) else {
        return false;
    };
    let mut paths: Vec<PathBuf> = crates.iter().map(|c| root.join(c)).collect();
    paths.extend(
        ["Cargo.toml", "Cargo.lock", ".cargo/config.toml"]
            .iter()
            .map(|f| root.join(f)),
    );
    newest(&paths).is_some_and(|t| t <= built)
}

/// Build `bin` of `package` once per test binary, unless it is newer than its sources.
///
/// A workspace-wide `cargo test` (`cargo xtask test`, CI) builds both binaries itself, with the
/// features of the whole workspace; a `cargo build -p` of one package resolves the features of
/// that package alone, and would compile wasmtime and the host a second time (about 7 minutes on
/// a clean 2-core machine) for nothing. After an edit, or under `cargo test -p pilco-tests`
/// (which does not build the binaries), the binary is rebuilt.
fn ensure_bin(package: &str, bin: &str, exe: &str, crates: &[&str]) {
    if !fresh(exe, crates) {
        build_bin(package, bin);
    }
}

/// The pilco-host binary, (re)built once per test binary if it is older than its sources.
pub fn host_bin() -> PathBuf {
    static BUILT: OnceLock<()> = OnceLock::new();
    BUILT.get_or_init(|| {
        ensure_bin(
            "pilco-host",
            "pilco-host",
            HOST_BIN,
            &["host", "core", "gauss", "wit"],
        )
    });
    PathBuf::from(HOST_BIN)
}

/// The alphabot-daemon binary, (re)built once per test binary if it is older than its sources.
pub fn daemon_bin() -> PathBuf {
    static BUILT: OnceLock<()> = OnceLock::new();
    BUILT.get_or_init(|| {
        ensure_bin(
            "alphabot-daemon",
            "alphabot-daemon",
            DAEMON_BIN,
            &["alphabot/daemon", "alphabot/protocol", "gauss"],
        )
    });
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

/// A child process, killed and waited for when dropped.
pub struct Killed(pub std::process::Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Run `cmd` to its end within `limit` (its output read as it comes); past the limit it is
/// killed and the test fails saying so, with what it printed.
pub fn output_within(cmd: &mut Command, limit: std::time::Duration) -> std::process::Output {
    use std::io::Read;
    use std::process::Stdio;
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("starting {cmd:?}: {e}"));
    let read = |mut r: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut b = Vec::new();
            let _ = r.read_to_end(&mut b);
            b
        })
    };
    let out = read(Box::new(child.stdout.take().expect("piped")));
    let err = read(Box::new(child.stderr.take().expect("piped")));
    let t0 = std::time::Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().expect("waiting for the child") {
            break s;
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            let (o, e) = (
                out.join().unwrap_or_default(),
                err.join().unwrap_or_default(),
            );
            panic!(
                "{cmd:?} did not finish within {limit:?}; it printed:\n{}{}",
                String::from_utf8_lossy(&o),
                String::from_utf8_lossy(&e)
            );
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    std::process::Output {
        status,
        stdout: out.join().unwrap_or_default(),
        stderr: err.join().unwrap_or_default(),
    }
}

/// A TCP port on loopback that was free a moment ago.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A run folder's episode files in order, without the fields that hold times (wall, rollout,
/// GP, search and plugin-call seconds): what two runs of the same seed must share bit for bit.
pub fn episodes_without_timing(dir: &Path) -> Vec<serde_json::Value> {
    let mut out = Vec::new();
    for i in 0.. {
        let p = dir.join(format!("episodes/ep-{i:03}.json"));
        if !p.exists() {
            break;
        }
        let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        let mut v: serde_json::Value =
            serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        for k in ["wall_seconds", "rollout_seconds"] {
            v.as_object_mut().expect("an episode object").remove(k);
        }
        if let Some(l) = v.get_mut("learned").and_then(|l| l.as_object_mut()) {
            for k in [
                "gp_seconds",
                "opt_seconds",
                "policy_call_seconds",
                "cost_call_seconds",
            ] {
                l.remove(k);
            }
        }
        out.push(v);
    }
    out
}

/// Whether a run's summary has a learned episode that reached the target region.
pub fn a_learned_episode_reached(summary: &serde_json::Value) -> bool {
    summary["episodes"].as_array().is_some_and(|eps| {
        eps.iter()
            .any(|e| e["controller"] == "policy" && e["steps_to_target"].is_u64())
    })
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

#[cfg(test)]
mod tests {
    use super::fresh_in;
    use std::time::{Duration, SystemTime};

    fn touch(p: &std::path::Path, t: SystemTime) {
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, b"x").unwrap();
        std::fs::File::options()
            .write(true)
            .open(p)
            .unwrap()
            .set_modified(t)
            .unwrap();
    }

    #[test]
    fn a_binary_older_than_any_source_is_stale() {
        let root = super::scratch_dir("fresh");
        let t0 = SystemTime::now() - Duration::from_secs(3600);
        let exe = root.join("target/release/app");
        touch(&root.join("host/src/lib.rs"), t0);
        touch(&root.join("Cargo.lock"), t0);
        assert!(!fresh_in(&root, &exe, &["host"]), "missing binary");
        touch(&exe, t0 + Duration::from_secs(10));
        assert!(fresh_in(&root, &exe, &["host"]));
        // an edit deep in a crate, or to the lock file, makes it stale
        touch(&root.join("host/src/a/b.rs"), t0 + Duration::from_secs(20));
        assert!(!fresh_in(&root, &exe, &["host"]));
        touch(&exe, t0 + Duration::from_secs(30));
        assert!(fresh_in(&root, &exe, &["host"]));
        touch(&root.join("Cargo.lock"), t0 + Duration::from_secs(40));
        assert!(!fresh_in(&root, &exe, &["host"]));
        // files of crates it is not built from do not count
        touch(&exe, t0 + Duration::from_secs(50));
        touch(&root.join("sdk/src/lib.rs"), t0 + Duration::from_secs(60));
        assert!(fresh_in(&root, &exe, &["host"]));
    }
}
