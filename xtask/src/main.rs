//! Developer tasks, run as `cargo xtask <task>` (aliases in `.cargo/config.toml`):
//!
//! * `plugins` — build every plugin component (profile `plugin`: release with LTO, for
//!   wasm32-wasip2, installing the target if it is missing) and copy them to
//!   `<target-dir>/plugins/`, the one folder the host and the tests look in.
//! * `test [ARGS]` — `plugins`, then `cargo test --release [ARGS]` on the native crates; without
//!   ARGS also `cargo check` of the car daemon's `gpio` backend for the Pi
//!   (aarch64-unknown-linux-gnu, installing that target if it is missing) and the plugins' unit tests.
//!   Python plugins (`plugins/python/*/app.py`) are built too where componentize-py is found
//!   (`python.rs`), and `test` then runs the Python SDK's unit tests.
//! * `study [ARGS]` — `plugins`, then build the host and run
//!   `pilco-host run --plant <target-dir>/plugins/double_integrator.wasm [ARGS]`.
//! * `alphabot [--address HOST:PORT] [--token-file F] [--calibration F] [--params F]
//!   [--sim-runs K] [--refit] [--no-prior] [--uncalibrated] [--scratch] [--realtime] [--seed N]` — the sim-to-real flow, see
//!   `alphabot.rs`. Run folders: `runs/alphabot-<time>/{calibration.toml,sim-<k>,car}`.

mod alphabot;
mod alphabot_refit;
mod python;

use alphabot::alphabot;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

const TARGET: &str = "wasm32-wasip2";

pub(crate) fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives in the workspace")
        .to_path_buf()
}

pub(crate) fn target_dir(root: &Path) -> PathBuf {
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(d) => {
            let d = PathBuf::from(d);
            if d.is_absolute() { d } else { root.join(d) }
        }
        None => root.join("target"),
    }
}

fn cargo() -> Command {
    Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()))
}

pub(crate) fn run(cmd: &mut Command) -> Result<(), String> {
    eprintln!("xtask: running {cmd:?}");
    let status = cmd
        .status()
        .map_err(|e| format!("could not start {cmd:?}: {e}"))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("{cmd:?} failed with {status}"))
    }
}

/// Workspace members whose manifest declares a `cdylib`: the plugin components.
fn plugin_crates(root: &Path) -> Result<Vec<(String, PathBuf)>, String> {
    let manifest = std::fs::read_to_string(root.join("Cargo.toml"))
        .map_err(|e| format!("reading Cargo.toml: {e}"))?;
    let start = manifest
        .find("members")
        .ok_or("no [workspace] members in Cargo.toml")?;
    let list = &manifest[start..];
    let list = &list[list.find('[').ok_or("malformed members")? + 1
        ..list.find(']').ok_or("malformed members")?];
    let mut dirs = Vec::new();
    for line in list.lines() {
        let line = line.split('#').next().unwrap_or("");
        for entry in line
            .split(',')
            .map(|s| s.trim().trim_matches('"'))
            .filter(|s| !s.is_empty())
        {
            if let Some(prefix) = entry.strip_suffix("/*") {
                let mut found: Vec<PathBuf> = std::fs::read_dir(root.join(prefix))
                    .map_err(|e| format!("listing {prefix}: {e}"))?
                    .filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.join("Cargo.toml").exists())
                    .collect();
                found.sort();
                dirs.extend(found);
            } else {
                dirs.push(root.join(entry));
            }
        }
    }
    let mut out = Vec::new();
    for d in dirs {
        let text = std::fs::read_to_string(d.join("Cargo.toml"))
            .map_err(|e| format!("reading {}: {e}", d.display()))?;
        if !text.contains("\"cdylib\"") {
            continue;
        }
        let name = text
            .lines()
            .find_map(|l| {
                l.trim()
                    .strip_prefix("name = ")
                    .map(|v| v.trim_matches('"').to_string())
            })
            .ok_or_else(|| format!("{} has no package name", d.display()))?;
        out.push((name, d));
    }
    Ok(out)
}

fn ensure_target() -> Result<(), String> {
    ensure(TARGET)
}

/// The Raspberry Pi's target, for checking the car daemon's `gpio` backend.
const PI_TARGET: &str = "aarch64-unknown-linux-gnu";

/// Install `target` with rustup unless it is there (without rustup: assume it is).
fn ensure(target: &str) -> Result<(), String> {
    let out = Command::new("rustup")
        .args(["target", "list", "--installed"])
        .output();
    match out {
        Ok(o)
            if String::from_utf8_lossy(&o.stdout)
                .lines()
                .any(|l| l.trim() == target) =>
        {
            Ok(())
        }
        Ok(_) => run(Command::new("rustup").args(["target", "add", target])),
        Err(e) => {
            eprintln!("xtask: rustup not found ({e}); assuming the {target} target is installed");
            Ok(())
        }
    }
}

/// The SDK packages the contract with it (`sdk/wit`): keep that copy equal to `wit/`.
fn sync_sdk_wit(root: &Path) -> Result<(), String> {
    let (src, dst) = (root.join("wit"), root.join("sdk").join("wit"));
    std::fs::create_dir_all(&dst).map_err(|e| format!("creating {}: {e}", dst.display()))?;
    for entry in std::fs::read_dir(&src).map_err(|e| format!("listing {}: {e}", src.display()))? {
        let p = entry.map_err(|e| e.to_string())?.path();
        if p.extension().is_some_and(|x| x == "wit") {
            let to = dst.join(p.file_name().expect("a file name"));
            let text = std::fs::read(&p).map_err(|e| format!("reading {}: {e}", p.display()))?;
            if std::fs::read(&to).ok().as_deref() != Some(&text[..]) {
                std::fs::write(&to, &text).map_err(|e| format!("writing {}: {e}", to.display()))?;
                eprintln!("xtask: updated {} from wit/", to.display());
            }
        }
    }
    Ok(())
}

fn build_plugins() -> Result<PathBuf, String> {
    let root = root();
    ensure_target()?;
    sync_sdk_wit(&root)?;
    let crates = plugin_crates(&root)?;
    let mut cmd = cargo();
    cmd.current_dir(&root)
        .args(["build", "--profile", "plugin", "--target", TARGET]);
    for (name, _) in &crates {
        cmd.args(["-p", name]);
    }
    run(&mut cmd)?;
    let target = target_dir(&root);
    let out = target.join("plugins");
    std::fs::create_dir_all(&out).map_err(|e| format!("creating {}: {e}", out.display()))?;
    for (name, _) in &crates {
        let file = format!("{name}.wasm");
        let src = target.join(TARGET).join("plugin").join(&file);
        std::fs::copy(&src, out.join(&file))
            .map_err(|e| format!("copying {}: {e}", src.display()))?;
    }
    let py = python::build(&root, &out)?;
    eprintln!(
        "xtask: {} plugins in {} ({py} of them Python)",
        crates.len() + py,
        out.display()
    );
    Ok(out)
}

/// Stops the daemon it holds when dropped.
fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("plugins") => build_plugins().map(|_| ()),
        Some("test") => build_plugins().and_then(|_| {
            run(cargo()
                .current_dir(root())
                .args(["test", "--release"])
                .args(&args[1..]))?;
            if args.len() > 1 {
                return Ok(());
            }
            // The car daemon's Raspberry Pi backend (rppal, no target-specific code of its own)
            // cannot run here, but it must compile for the Pi (a check needs no cross linker).
            ensure(PI_TARGET)?;
            run(cargo().current_dir(root()).args([
                "check",
                "-q",
                "--target",
                PI_TARGET,
                "-p",
                "alphabot-daemon",
                "--features",
                "gpio",
            ]))?;
            // The shipped plugins' own unit tests, natively (fixtures have none).
            let mut cmd = cargo();
            cmd.current_dir(root()).args(["test", "--release"]);
            for (name, dir) in plugin_crates(&root())? {
                if dir.starts_with(root().join("plugins"))
                    && !dir.starts_with(root().join("plugins/fixtures"))
                {
                    cmd.args(["-p", &name]);
                }
            }
            run(&mut cmd)?;
            // The Python SDK's unit tests, under CPython (skipped without componentize-py).
            python::test_sdk(&root(), &target_dir(&root()))
        }),
        Some("study") => build_plugins().and_then(|dir| {
            run(cargo()
                .current_dir(root())
                .args(["build", "--release", "-p", "pilco-host"]))?;
            let exe = target_dir(&root()).join("release").join("pilco-host");
            run(Command::new(exe)
                .arg("run")
                .arg("--plant")
                .arg(dir.join("double_integrator.wasm"))
                .args(&args[1..]))
        }),
        Some("alphabot") => build_plugins().and_then(|dir| alphabot(&dir, &args[1..])),
        _ => Err(
            "usage: cargo xtask <plugins | test [cargo test args] | study [pilco-host run args] | alphabot [--address HOST:PORT] [--token-file F] [--calibration F] [--params F] [--sim-runs K] [--refit] [--no-prior] [--uncalibrated] [--scratch] [--realtime] [--seed N]>"
                .into(),
        ),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask: {e}");
            ExitCode::FAILURE
        }
    }
}
